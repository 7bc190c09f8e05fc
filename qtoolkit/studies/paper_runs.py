"""Section IV's simulations rerun: three initial states, 30 s, both angle treatments, Table I.

For each (initial state, angle treatment) the closed loop is simulated in Drake
(:func:`qtoolkit.sim.closed_loop.simulate_closed_loop`), integrated again independently
(:func:`qtoolkit.sim.reference.integrate_reference`) and the two compared. Each run is
summarised (:func:`qtoolkit.sim.metrics.summarize_run`), its wrap crossings located precisely (where
x1 or x2 passes an odd multiple of π, the ``wrapped`` law jumps) with the size of the jump in u,
and the three observations of Section IV are turned into computed verdicts, each with the
criterion it uses. :func:`plot_treatment` draws Figs. 2 and 3's panels plus u(t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from qtoolkit.method.backward import ANGLE_TREATMENTS, AngleTreatment
from qtoolkit.sim.closed_loop import ClosedLoopRun, PlantSpec, plant_from_params, simulate_closed_loop
from qtoolkit.core.files import atomic_output_path
from qtoolkit.core.conventions import wrap_angle
from qtoolkit.control.quotient import QuotientControllerSpec
from qtoolkit.core.errors import InputError
from qtoolkit.sim.metrics import RunSummary, summarize_run, wrap_sheet_index
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED, INITIAL_STATES_AS_PRINTED, OBSERVATIONS_AS_PRINTED, SIMULATION_DURATION
from qtoolkit.sim.reference import CrossValidation, cross_validate, reference_for, scalar_xdot

#: Offset [rad] from the crossing angle at which the law's one-sided limits are evaluated: the
#: law's slope in an angle is at most ~1e5 N·m/rad on these runs, so the limits are good to ~1e-4 N·m.
LIMIT_OFFSET = 1e-9
#: Observation 1: two runs count as "together" when their distance (at the same time, or from
#: one to the other's path) is at most this fraction of their distance from the upright ...
TOGETHER_RATIO = 0.1
#: ... while every run is still at least this far from the upright (10× the convergence ball) ...
TOGETHER_MIN_DISTANCE = 1.0
#: ... for at least this long [s].
TOGETHER_MIN_SECONDS = 1.0
#: Observation 2: rates count as "very large" above this multiple of the passive scale.
LARGE_RATE_FACTOR = 3.0
#: Observation 3: torques count as "large" above this multiple of the static scale g·c5.
LARGE_TORQUE_FACTOR = 10.0


@dataclass(frozen=True)
class WrapCrossing:
    """One passage of x1 or x2 through an odd multiple of π, located by event detection.

    ``u_before``/``u_after`` are the law's one-sided limits at the crossing state in the direction
    of motion (angle at level ∓ :data:`LIMIT_OFFSET`); ``jump = u_after − u_before`` [N·m].
    """

    time: float
    angle: str
    level: float
    direction: int
    state: NDArray[np.float64]
    u_before: float
    u_after: float

    @property
    def jump(self) -> float:
        return self.u_after - self.u_before

    def as_dict(self) -> dict:
        return {
            "time": self.time, "angle": self.angle, "level": self.level, "direction": self.direction,
            "state": [float(v) for v in self.state], "u_before": self.u_before, "u_after": self.u_after,
            "jump": self.jump,
        }


@dataclass(frozen=True)
class PaperRun:
    """One reproduced run with its summary, cross-validation and wrap crossings."""

    label: str
    x0: tuple[float, float, float, float]
    angles: AngleTreatment
    run: ClosedLoopRun
    reference: ClosedLoopRun
    summary: RunSummary
    cross_validation: CrossValidation
    crossings: tuple[WrapCrossing, ...]

    @property
    def largest_jump(self) -> float:
        """max |Δu| over the crossings [N·m] (0 when there are none)."""
        return max((abs(crossing.jump) for crossing in self.crossings), default=0.0)

    def as_dict(self) -> dict:
        return {
            "label": self.label,
            "x0": list(self.x0),
            "angles": self.angles,
            "status": self.run.status,
            "message": self.run.message,
            "integrator": self.run.integrator,
            "summary": self.summary.as_dict(),
            "cross_validation": self.cross_validation.as_dict(),
            "wrap_crossings": [crossing.as_dict() for crossing in self.crossings],
            "largest_jump": self.largest_jump,
            "wall_time_s": self.run.extras.get("wall_time_s"),
            "reference_wall_time_s": self.reference.extras.get("wall_time_s"),
        }


@dataclass(frozen=True)
class ObservationVerdict:
    """A Section IV observation as printed, the criterion used, the verdict and its numbers."""

    key: str
    printed: str
    criterion: str
    holds: bool
    detail: str
    values: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "key": self.key, "printed": self.printed, "criterion": self.criterion, "holds": self.holds,
            "detail": self.detail, "values": self.values,
        }


@dataclass(frozen=True)
class PaperSimulations:
    """All reproduced runs, and the observations judged per angle treatment."""

    params: AcrobotParams
    gains: tuple[float, float, float, float]
    duration: float
    runs: tuple[PaperRun, ...]
    observations: dict[str, tuple[ObservationVerdict, ...]]

    def runs_for(self, angles: str) -> list[PaperRun]:
        return [run for run in self.runs if run.angles == angles]

    def as_dict(self) -> dict:
        return {
            "params": self.params.as_dict(),
            "gains": list(self.gains),
            "duration": self.duration,
            "runs": [run.as_dict() for run in self.runs],
            "observations": {angles: [verdict.as_dict() for verdict in verdicts] for angles, verdicts in self.observations.items()},
        }


# -- wrap crossings -------------------------------------------------------------------------------------


def locate_wrap_crossings(
    run: ClosedLoopRun, *, params: AcrobotParams, controller: QuotientControllerSpec
) -> tuple[WrapCrossing, ...]:
    """Every crossing of an odd multiple of π by x1 or x2, refined by event detection.

    Between the two logged samples that bracket a crossing, the closed loop is integrated again
    from the earlier sample (scipy DOP853, rtol = atol = 1e-12) with a terminal event at the
    crossing level, which gives the crossing time and state to integration accuracy.
    """
    x = np.asarray(run.x, dtype=float)
    t = np.asarray(run.t, dtype=float)
    if len(t) < 2:
        return ()
    sheets = wrap_sheet_index(x[:, :2])
    law = controller.law
    crossings = []
    for index in np.flatnonzero(np.any(np.diff(sheets, axis=0) != 0, axis=1)):
        for angle_index in (0, 1):
            start, end = sheets[index, angle_index], sheets[index + 1, angle_index]
            if start == end:
                continue
            direction = 1 if end > start else -1
            for sheet in range(start, end, direction):
                level = (2 * sheet + direction) * math.pi
                time_at, state = _refine_crossing(t[index], t[index + 1], x[index], angle_index, level, params, controller, run.torque_limit)
                before, after = state.copy(), state.copy()
                before[angle_index] = level - direction * LIMIT_OFFSET
                after[angle_index] = level + direction * LIMIT_OFFSET
                crossings.append(
                    WrapCrossing(
                        time=time_at, angle=f"x{angle_index + 1}", level=level, direction=direction, state=state,
                        u_before=float(law.torque(before)), u_after=float(law.torque(after)),
                    )
                )
    return tuple(sorted(crossings, key=lambda crossing: crossing.time))


def _refine_crossing(t0, t1, x0, angle_index, level, params, controller, torque_limit):
    from scipy.integrate import solve_ivp

    xdot = scalar_xdot(params)
    law = controller.scalar_torque_paper

    def rhs(_time, x):
        u = law(x[0], x[1], x[2], x[3])
        if torque_limit is not None:
            u = min(max(u, -torque_limit), torque_limit)
        return xdot(x[0], x[1], x[2], x[3], u)

    def reached(_time, x):
        return x[angle_index] - level

    reached.terminal = True
    # Extend past t1 by a sample: the bracketing comes from a slightly different integration.
    solution = solve_ivp(rhs, (t0, t1 + (t1 - t0)), x0, method="DOP853", rtol=1e-12, atol=1e-12, events=reached)
    if solution.t_events[0].size == 0:
        # Not found (the Drake and scipy paths differ at the 1e-6 level); keep the interpolation.
        fraction = (level - x0[angle_index]) / (solution.y[angle_index, -1] - x0[angle_index])
        state = x0 + fraction * (solution.y[:, -1] - x0)
        return float(t0 + fraction * (solution.t[-1] - t0)), state
    return float(solution.t_events[0][0]), solution.y_events[0][0].copy()


# -- the runs ---------------------------------------------------------------------------------------------


def reproduce_run(
    label: str,
    x0,
    *,
    angles: AngleTreatment,
    params: AcrobotParams,
    gains,
    duration: float,
    plant: PlantSpec | None = None,
    integrator: str = "runge_kutta3",
    accuracy: float = 1e-9,
) -> PaperRun:
    """One initial state in one treatment: Drake run, reference run, comparison, crossings."""
    plant = plant or plant_from_params(params, name="table1")
    controller = QuotientControllerSpec(params, gains, angles=angles)
    run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=duration, integrator=integrator, accuracy=accuracy)
    reference = reference_for(run, plant=plant, controller=controller)
    return PaperRun(
        label=label,
        x0=tuple(float(v) for v in x0),
        angles=angles,
        run=run,
        reference=reference,
        summary=summarize_run(run),
        cross_validation=cross_validate(run, reference),
        crossings=locate_wrap_crossings(run, params=plant.params, controller=controller),
    )


def reproduce_paper_simulations(
    *,
    params: AcrobotParams | None = None,
    gains=GAINS_AS_PRINTED,
    duration: float = SIMULATION_DURATION,
    treatments: tuple[str, ...] = ANGLE_TREATMENTS,
    initial_states: dict[str, tuple[float, ...]] | None = None,
    integrator: str = "runge_kutta3",
    accuracy: float = 1e-9,
    progress=None,
) -> PaperSimulations:
    """All runs of Section IV (three states × the treatments), with the observations judged.

    ``progress``, when given, is called with a line of text after each run.
    """
    params = params or AcrobotParams.table1()
    initial_states = initial_states or INITIAL_STATES_AS_PRINTED
    for angles in treatments:
        if angles not in ANGLE_TREATMENTS:
            raise InputError(f"unknown angle treatment {angles!r}; expected one of {', '.join(ANGLE_TREATMENTS)}")
    runs = []
    for angles in treatments:
        for label, x0 in initial_states.items():
            reproduced = reproduce_run(
                label, x0, angles=angles, params=params, gains=gains, duration=duration,
                integrator=integrator, accuracy=accuracy,
            )
            runs.append(reproduced)
            if progress is not None:
                progress(run_line(reproduced))
    observations = {angles: judge_observations([run for run in runs if run.angles == angles], params) for angles in treatments}
    return PaperSimulations(
        params=params, gains=tuple(float(k) for k in gains), duration=float(duration), runs=tuple(runs), observations=observations
    )


def run_line(run: PaperRun) -> str:
    """One readable line about a reproduced run."""
    summary = run.summary
    outcome = (
        f"converged, in the 0.1 ball from t = {summary.time_to_upright:.2f} s"
        if summary.converged
        else f"NOT converged, ends at x = ({', '.join(f'{v:.4g}' for v in summary.final_state)})"
    )
    return (
        f"[{run.angles}] {run.label} x0 = ({', '.join(f'{v:.4g}' for v in run.x0)}): {outcome}; "
        f"peak |x3| = {summary.peak_abs_x3:.4g} rad/s, |x4| = {summary.peak_abs_x4:.4g} rad/s, "
        f"|u| = {summary.peak_abs_u:.4g} N·m, ∫u² = {summary.integral_u_squared:.4g} N²·m²·s; "
        f"{summary.wrap_crossings} wrap crossings (largest |Δu| = {run.largest_jump:.4g} N·m); "
        f"cross-check: {'agree' if run.cross_validation.agree else 'DISAGREE'} "
        f"(max deviation {run.cross_validation.max_deviation:.1e})"
    )


# -- observations ---------------------------------------------------------------------------------


def passive_rate_scale(params: AcrobotParams) -> float:
    """√(2ΔV/M11(0)) [rad/s]: the shoulder rate of the straight arm falling from upright to hanging.

    ΔV = 2g(c4 + c5) is the potential drop from upright to hanging, M11(0) = c1 + c2 + 2c3.
    """
    constants = params.lumped_constants()
    drop = 2.0 * params.g * (constants.c4 + constants.c5)
    return math.sqrt(2.0 * drop / (constants.c1 + constants.c2 + 2.0 * constants.c3))


def static_torque_scale(params: AcrobotParams) -> float:
    """g·c5 [N·m]: the elbow torque that holds link 2 horizontal."""
    return params.g * params.lumped_constants().c5


def _wrapped_difference(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    difference = a - b
    difference[..., :2] = wrap_angle(difference[..., :2])
    return difference


def _pair_closeness(a: ClosedLoopRun, b: ClosedLoopRun, labels: tuple[str, str]) -> dict:
    """How close two runs come while away from the upright, at the same time and along the path.

    Same time: r(t) = ‖x_a(t) − x_b(t)‖ / min(‖x_a(t)‖, ‖x_b(t)‖). Along the path (time shifts
    allowed): p(t) = min_s ‖x_a(t) − x_b(s)‖ / ‖x_a(t)‖. Angles are compared modulo 2π, and only
    times at which the run(s) are at least :data:`TOGETHER_MIN_DISTANCE` from the upright count.
    """
    count = min(len(a.t), len(b.t))
    xa, xb, times = np.asarray(a.x[:count]), np.asarray(b.x[:count]), np.asarray(a.t[:count])
    norm_a = np.linalg.norm(_wrapped_angles(xa), axis=1)
    norm_b = np.linalg.norm(_wrapped_angles(xb), axis=1)
    nearer = np.minimum(norm_a, norm_b)
    far = nearer >= TOGETHER_MIN_DISTANCE
    same_time = np.full(count, np.inf)
    same_time[far] = np.linalg.norm(_wrapped_difference(xa[far], xb[far]), axis=1) / nearer[far]
    together = same_time <= TOGETHER_RATIO
    period = float(np.median(np.diff(times))) if count > 1 else 0.0
    path = np.full(count, np.inf)
    far_a = np.flatnonzero(norm_a >= TOGETHER_MIN_DISTANCE)
    other = np.asarray(b.x)
    for chunk in np.array_split(far_a, max(1, len(far_a) // 200)):
        if len(chunk):
            distances = np.linalg.norm(_wrapped_difference(xa[chunk][:, None, :], other[None, :, :]), axis=2)
            path[chunk] = distances.min(axis=1) / norm_a[chunk]
    on_path = path <= TOGETHER_RATIO
    return {
        "runs": list(labels),
        "same_time_together": bool(together.any()),
        "same_time_first": float(times[np.argmax(together)]) if together.any() else None,
        "same_time_seconds": float(together.sum() * period),
        "same_time_smallest_ratio": float(same_time[far].min()) if far.any() else None,
        "path_together_seconds": float(on_path.sum() * period),
        "path_first": float(times[np.argmax(on_path)]) if on_path.any() else None,
        "path_smallest_ratio": float(path[np.isfinite(path)].min()) if np.isfinite(path).any() else None,
    }


def _wrapped_angles(x: NDArray[np.float64]) -> NDArray[np.float64]:
    wrapped = np.array(x, dtype=float, copy=True)
    wrapped[..., :2] = wrap_angle(wrapped[..., :2])
    return wrapped


def judge_observations(runs: list[PaperRun], params: AcrobotParams) -> tuple[ObservationVerdict, ...]:
    """Observations 1)–3) of Section IV as computed verdicts for one treatment's runs.

    1) "come together before converging": for every pair of runs, the time spent, while away
    from the upright, within :data:`TOGETHER_RATIO` of the other run's *path* (time shifts
    allowed: once the errors vanish the motion no longer depends on the initial state, which is
    the paper's explanation); it holds when every pair spends at least
    :data:`TOGETHER_MIN_SECONDS` so. Closeness at the same instant is reported alongside.
    2) and 3) compare peaks with the physical scales of :func:`passive_rate_scale` and
    :func:`static_torque_scale`.
    """
    if not runs:
        return ()
    pairs = []
    for i in range(len(runs)):
        for j in range(i + 1, len(runs)):
            pairs.append(_pair_closeness(runs[i].run, runs[j].run, (runs[i].label, runs[j].label)))
    holds = all(pair["path_together_seconds"] >= TOGETHER_MIN_SECONDS for pair in pairs)
    converged_times = [run.summary.time_to_upright for run in runs if run.summary.converged]

    def describe(pair: dict) -> str:
        same = (
            f"together at the same time from t = {pair['same_time_first']:.2f} s for {pair['same_time_seconds']:.1f} s"
            if pair["same_time_together"]
            else f"never together at the same time (smallest ratio {pair['same_time_smallest_ratio']:.3g})"
        )
        return (
            f"{pair['runs'][0]} / {pair['runs'][1]}: on each other's path for {pair['path_together_seconds']:.1f} s "
            f"(closest ratio {pair['path_smallest_ratio']:.2g}); {same}"
        )

    observation_1 = ObservationVerdict(
        key="observation_1",
        printed=OBSERVATIONS_AS_PRINTED["observation_1"],
        criterion=(
            f"two runs are together when one is within {TOGETHER_RATIO:g} × its distance from the upright of the "
            f"other's path (angles mod 2π, time shifts allowed), while at least {TOGETHER_MIN_DISTANCE:g} from the "
            f"upright; the observation holds if every pair is together for at least {TOGETHER_MIN_SECONDS:g} s"
        ),
        holds=holds,
        detail="; ".join(describe(pair) for pair in pairs)
        + (f"; runs enter the 0.1 ball for good at t = {', '.join(f'{v:.2f}' for v in converged_times)} s" if converged_times else ""),
        values={"pairs": pairs, "times_to_upright": converged_times},
    )
    scale = passive_rate_scale(params)
    peaks = [(run.summary.peak_abs_x3, run.summary.peak_abs_x4) for run in runs]
    observation_2 = ObservationVerdict(
        key="observation_2",
        printed=OBSERVATIONS_AS_PRINTED["observation_2"],
        criterion=(
            f"'very large' = peak |x3| and |x4| above {LARGE_RATE_FACTOR:g} × the passive scale "
            f"√(2ΔV/M11(0)) = {scale:.3g} rad/s (the rate of the straight arm falling from upright) in every run"
        ),
        holds=all(min(pair) > LARGE_RATE_FACTOR * scale for pair in peaks),
        detail="; ".join(f"{run.label}: |x3| ≤ {a:.3g}, |x4| ≤ {b:.3g} rad/s" for run, (a, b) in zip(runs, peaks)),
        values={"passive_rate_scale": scale, "peaks": [list(pair) for pair in peaks]},
    )
    torque_scale = static_torque_scale(params)
    torque_peaks = [run.summary.peak_abs_u for run in runs]
    observation_3 = ObservationVerdict(
        key="observation_3",
        printed=OBSERVATIONS_AS_PRINTED["observation_3"],
        criterion=(
            f"'large torques' = peak |u| above {LARGE_TORQUE_FACTOR:g} × g·c5 = {torque_scale:.3g} N·m "
            f"(the elbow torque holding link 2 horizontal) in every run"
        ),
        holds=all(peak > LARGE_TORQUE_FACTOR * torque_scale for peak in torque_peaks),
        detail="; ".join(f"{run.label}: |u| ≤ {peak:.4g} N·m ({peak / torque_scale:.3g} × g·c5)" for run, peak in zip(runs, torque_peaks)),
        values={"static_torque_scale": torque_scale, "peaks": torque_peaks},
    )
    return observation_1, observation_2, observation_3


# -- figures ----------------------------------------------------------------------------------------


def treatment_figure(simulations: PaperSimulations, angles: str):
    """Figs. 2 and 3 in one figure for one treatment: x1, x3 / x2, x4 against time, then u(t).

    Returns a ``matplotlib.figure.Figure`` (not managed by pyplot, so nothing leaks).
    """
    from matplotlib.figure import Figure

    runs = simulations.runs_for(angles)
    if not runs:
        raise InputError(f"no runs for the angle treatment {angles!r}")
    figure = Figure(figsize=(8.5, 9.0), constrained_layout=True)
    grid = figure.add_gridspec(3, 2)
    panels = [
        (figure.add_subplot(grid[0, 0]), 0, "x1 [rad]", "Fig. 2(a): x1"),
        (figure.add_subplot(grid[0, 1]), 2, "x3 = ẋ1 [rad/s]", "Fig. 2(b): x3"),
        (figure.add_subplot(grid[1, 0]), 1, "x2 [rad]", "Fig. 3(a): x2"),
        (figure.add_subplot(grid[1, 1]), 3, "x4 = ẋ2 [rad/s]", "Fig. 3(b): x4"),
    ]
    torque_axes = figure.add_subplot(grid[2, :])
    for run in runs:
        label = f"{run.label}: x0 = ({', '.join(f'{v:.3g}' for v in run.x0)})"
        for axes, column, _, _ in panels:
            axes.plot(run.run.t, run.run.x[:, column], linewidth=0.9, label=label)
        torque_axes.plot(run.run.t, run.run.u, linewidth=0.9, label=label)
    for axes, _, ylabel, title in panels:
        axes.set_xlabel("t [s]")
        axes.set_ylabel(ylabel)
        axes.set_title(title, fontsize=9)
        axes.grid(True, linewidth=0.3)
    torque_axes.set_yscale("symlog", linthresh=10.0)
    torque_axes.set_xlabel("t [s]")
    torque_axes.set_ylabel("u [N·m] (symlog)")
    torque_axes.set_title("elbow torque u(t)", fontsize=9)
    torque_axes.grid(True, linewidth=0.3)
    torque_axes.legend(fontsize=7, loc="upper right")
    figure.suptitle(
        f"Quotient controller, k = {simulations.gains}, Table I, angles {angles} (unwrapped angles plotted)", fontsize=10
    )
    return figure


def plot_treatment(simulations: PaperSimulations, angles: str, path: str | Path) -> Path:
    """Write :func:`treatment_figure` to ``path``; the format follows the suffix (``.pdf``,
    ``.svg``: vector). Written atomically."""
    path = Path(path)
    figure = treatment_figure(simulations, angles)
    with atomic_output_path(path) as temporary:
        figure.savefig(temporary, format=path.suffix.lstrip(".") or None)
    return path


def table_rows(simulations: PaperSimulations) -> list[dict]:
    """One flat row per run (for CSV / Markdown tables)."""
    rows = []
    for run in simulations.runs:
        summary = run.summary
        rows.append(
            {
                "angles": run.angles,
                "initial state": run.label,
                "x0": "(" + ", ".join(f"{v:.4g}" for v in run.x0) + ")",
                "converged": summary.converged,
                "time to upright [s]": summary.time_to_upright,
                "final state (wrapped)": "(" + ", ".join(f"{v:.3g}" for v in summary.final_state_wrapped) + ")",
                "peak |x3| [rad/s]": summary.peak_abs_x3,
                "peak |x4| [rad/s]": summary.peak_abs_x4,
                "peak |u| [N·m]": summary.peak_abs_u,
                "∫u² dt [N²·m²·s]": summary.integral_u_squared,
                "wrap crossings": summary.wrap_crossings,
                "largest |Δu| at a crossing [N·m]": run.largest_jump,
                "Drake vs scipy": "agree" if run.cross_validation.agree else "DISAGREE",
                "max deviation": run.cross_validation.max_deviation,
            }
        )
    return rows

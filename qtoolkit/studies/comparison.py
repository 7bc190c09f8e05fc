"""The quotient controller against Drake's energy swing-up (Spong), on the same plants, from the same states.

Plants (:func:`qtoolkit.sim.closed_loop.named_plant`): the paper's Table I acrobot, Drake's default
acrobot with its damping (b1 = b2 = 0.1 N·m·s/rad) and without. Initial states, in the paper's
x: the three of Section IV (:data:`qtoolkit.paper.section4.INITIAL_STATES_AS_PRINTED`) and
Drake's own (:data:`DRAKE_TEST_STATES_THETA`, converted from θ by
:func:`qtoolkit.core.conventions.drake_theta_to_paper`). Controllers (:class:`ControllerChoice`):

``quotient``
    :class:`qtoolkit.control.quotient.QuotientControllerSpec` designed on the plant's own
    parameters (damping not modelled), k = (10, 1, 1, 1), both angle treatments, and the
    unwrapped law behind a torque limit (:data:`QUOTIENT_TORQUE_LIMITS`).
``spong``
    :class:`qtoolkit.control.spong.SpongControllerSpec`, the re-implementation, designed on the plant's
    own parameters (damping included, as Drake's does for its own default plant).
``drake_spong``
    Drake's ``AcrobotSpongController``, whose design model is always Drake's default acrobot.

Every run is simulated in a Drake diagram (:func:`qtoolkit.sim.closed_loop.simulate_closed_loop`),
summarised by :func:`qtoolkit.sim.metrics.summarize_run`, and cross-validated against an
independent ``solve_ivp`` integration (:mod:`qtoolkit.sim.reference`). Before each
run, :func:`analyse_start` asks whether the controller can leave the initial state at all
(an equilibrium of the closed loop, an invariant set, a law undefined there), by computation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import as_paper_state, drake_theta_to_paper, paper_to_drake_theta
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_figure
from qtoolkit.core.params import AcrobotParams

#: Drake's own initial states for its Spong example, in Drake's θ, with where they are written.
DRAKE_TEST_STATES_THETA: dict[str, tuple[float, float, float, float]] = {
    # examples/acrobot/run_swing_up.cc, a test (add_test_rule) that asserts the upright after 10 s.
    "Drake run_swing_up test": (0.1, -0.1, 0.0, 0.02),
    # examples/acrobot/test/example_scenario.yaml, the scenario of spong_sim.py's tests.
    "Drake spong_sim example": (1.2, 0.0, 0.0, 0.0),
}
#: Where :data:`DRAKE_TEST_STATES_THETA` were read.
DRAKE_TEST_STATES_SOURCE = "Drake v1.51.1, examples/acrobot/run_swing_up.cc and test/example_scenario.yaml"
COMPARISON_PLANTS: tuple[str, ...] = ("table1", "drake", "drake_undamped")
#: Torque limits [N·m] under which the (unwrapped) quotient controller is also run.
QUOTIENT_TORQUE_LIMITS: tuple[float, ...] = (20.0, 100.0, 1000.0)
#: Plants on which the torque-limited quotient runs are made by default: the paper's. A limited
#: run that does not swing up keeps the arm saturated and whirling (up to ~150 rad/s) for the
#: whole horizon, ~1 min of wall time each with its solve_ivp check (measured), so the other
#: plants are left to ``limited_plants=`` / ``qtoolkit compare --limited-plants``.
LIMITED_PLANTS: tuple[str, ...] = ("table1",)
#: Horizon [s]: the paper's 30 s (Figs. 2 and 3). Drake's Spong test needs 10 s from near hanging;
#: 30 s leaves room for slower swing-ups on the heavier Table I arm.
DEFAULT_DURATION = 30.0
#: ‖ẋ(x0)‖ below which x0 counts as an equilibrium of the closed loop [rad/s, rad/s²]. The terms
#: that cancel at an equilibrium are O(g c4) ≈ 10–50, so rounding leaves ~1e-14; 1e-9 is far
#: above rounding and far below any motion that a 30 s run would show.
EQUILIBRIUM_TOLERANCE = 1e-9
#: Relative size of a rounding perturbation, for the time an unstable invariant set takes to let
#: it grow to :data:`ESCAPE_SIZE`.
ROUNDING_SIZE = 1e-16
ESCAPE_SIZE = 0.1
#: The comparison's Drake integrator. At the same requested accuracy (1e-9, max step 0.01 s)
#: runge_kutta5 took 5× (quotient, 30 s from hanging: 3.0 s against 16 s) to 17× (Drake's Spong
#: on Table I, 10 s: 1.0 s against 17 s) less wall time than runge_kutta3, measured on this
#: project's 2-core machine; every run is cross-validated against solve_ivp anyway.
COMPARISON_INTEGRATOR = "runge_kutta5"
COMPARISON_ACCURACY = 1e-9

ControllerKind = Literal["quotient", "spong", "drake_spong"]
CONTROLLER_KINDS: tuple[ControllerKind, ...] = ("quotient", "spong", "drake_spong")


@dataclass(frozen=True)
class ControllerChoice:
    """One controller configuration of the comparison.

    Parameters
    ----------
    kind : {"quotient", "spong", "drake_spong"}
    angles : {"unwrapped", "wrapped"} or None
        The quotient law's angle treatment (quotient only).
    torque_limit : float or None
        An external saturation ±torque_limit [N·m] in the diagram (Drake's ``Saturation``). The
        Spong controllers saturate at ±20 N·m themselves, as Drake's does.
    """

    kind: ControllerKind
    angles: str | None = None
    torque_limit: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise InputError(f"unknown controller {self.kind!r}; expected one of {', '.join(CONTROLLER_KINDS)}")
        if self.kind == "quotient" and self.angles not in ("unwrapped", "wrapped"):
            raise InputError(f"the quotient controller needs angles='unwrapped' or 'wrapped', got {self.angles!r}")
        if self.kind != "quotient" and self.angles is not None:
            raise InputError(f"angles apply to the quotient controller only, not {self.kind!r}")
        if self.torque_limit is not None and not (math.isfinite(self.torque_limit) and self.torque_limit > 0):
            raise InputError(f"torque limit must be positive and finite, got {self.torque_limit!r} N·m")

    @property
    def label(self) -> str:
        """A short name for tables, e.g. ``"quotient unwrapped |u|≤20"``."""
        text = {"quotient": f"quotient {self.angles}", "spong": "spong (re-impl.)", "drake_spong": "Drake spong"}[
            self.kind
        ]
        if self.torque_limit is not None:
            text += f" |u|≤{self.torque_limit:g}"
        return text


def default_controllers(
    *, torque_limits: Sequence[float] = QUOTIENT_TORQUE_LIMITS, include_wrapped: bool = True
) -> tuple[ControllerChoice, ...]:
    """The comparison's controllers: quotient (unwrapped, wrapped, limited), spong, Drake's spong."""
    choices = [ControllerChoice("quotient", angles="unwrapped")]
    if include_wrapped:
        choices.append(ControllerChoice("quotient", angles="wrapped"))
    choices += [ControllerChoice("quotient", angles="unwrapped", torque_limit=float(limit)) for limit in torque_limits]
    choices += [ControllerChoice("spong"), ControllerChoice("drake_spong")]
    return tuple(choices)


def comparison_initial_states() -> dict[str, NDArray[np.float64]]:
    """Name → initial paper state: the paper's three, then Drake's (converted from θ)."""
    from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED

    states = {name: np.asarray(x, dtype=float) for name, x in INITIAL_STATES_AS_PRINTED.items()}
    for name, theta in DRAKE_TEST_STATES_THETA.items():
        states[name] = drake_theta_to_paper(theta)
    return states


def make_controller(choice: ControllerChoice, plant):
    """The ControllerSpec of ``choice`` for ``plant`` (a :class:`qtoolkit.sim.closed_loop.PlantSpec`).

    The quotient and re-implemented Spong controllers are designed on ``plant.params``; Drake's
    Spong controller always on Drake's default acrobot.
    """
    if choice.kind == "quotient":
        from qtoolkit.control.quotient import QuotientControllerSpec
        from qtoolkit.paper.section4 import GAINS_AS_PRINTED

        return QuotientControllerSpec(plant.params, GAINS_AS_PRINTED, angles=choice.angles)
    from qtoolkit.control.spong import DrakeSpongControllerSpec, SpongControllerSpec

    if choice.kind == "spong":
        return SpongControllerSpec(plant.params)
    return DrakeSpongControllerSpec()


def design_description(choice: ControllerChoice, plant_name: str) -> str:
    """Which model the controller was designed on, in words."""
    if choice.kind == "drake_spong":
        return "Drake defaults (b = 0.1)"
    if choice.kind == "quotient":
        return f"{plant_name} (c1…c5, g; damping not modelled)"
    return f"{plant_name} (incl. damping)"


# -- can a controller leave the initial state? -------------------------------------------------------


@dataclass(frozen=True)
class StartAnalysis:
    """Whether the closed loop can move away from an initial state, found by computation.

    Attributes
    ----------
    torque : float
        u(x0) as applied (after any torque limit) [N·m].
    rate_norm : float
        ‖ẋ(x0)‖ of the closed loop on the plant's model.
    equilibrium : bool
        ``rate_norm <= EQUILIBRIUM_TOLERANCE``: x0 is an equilibrium of the closed loop.
    on_elbow_rest_set : bool
        x0 has x2 = x4 = 0 (the elbow straight and at rest).
    elbow_rest_set_invariant : bool or None
        When on that set: whether the closed loop keeps ẍ2 = 0 on it around x0 (sampled), so
        that the elbow, in exact arithmetic, never moves.
    transverse_growth_rate : float or None
        When on that set: the largest real part of the eigenvalues of ∂(ẋ2, ẋ4)/∂(x2, x4) at x0
        (central differences) [1/s]; positive means rounding errors grow away from the set.
    escape_time : float or None
        ln(ESCAPE_SIZE / ROUNDING_SIZE) / growth rate [s]: how long a rounding-sized
        perturbation needs to grow to 0.1 when the set is invariant and unstable.
    can_start : bool
        False when x0 is an equilibrium, the law is undefined there, or x0 lies on an
        invariant set of the closed loop (in exact arithmetic).
    verdict : str
        The finding in one or two sentences.
    """

    torque: float
    rate_norm: float
    equilibrium: bool
    on_elbow_rest_set: bool
    elbow_rest_set_invariant: bool | None
    transverse_growth_rate: float | None
    escape_time: float | None
    can_start: bool
    verdict: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "torque": _json_float(self.torque),
            "rate_norm": _json_float(self.rate_norm),
            "equilibrium": self.equilibrium,
            "on_elbow_rest_set": self.on_elbow_rest_set,
            "elbow_rest_set_invariant": self.elbow_rest_set_invariant,
            "transverse_growth_rate": _json_float(self.transverse_growth_rate),
            "escape_time": _json_float(self.escape_time),
            "can_start": self.can_start,
            "verdict": self.verdict,
        }


def _closed_loop_rate(model, controller, torque_limit: float | None, x: NDArray[np.float64]) -> NDArray[np.float64]:
    u = np.asarray(controller.torque_paper(x), dtype=float)
    if torque_limit is not None:
        u = np.clip(u, -torque_limit, torque_limit)
    return model.xdot(x, u)


def analyse_start(
    controller,
    plant_params: AcrobotParams,
    x0_paper: ArrayLike,
    *,
    torque_limit: float | None = None,
    seed: int = 20240607,
    neighbourhood: float = 0.5,
    samples: int = 32,
    step: float = 1e-6,
) -> StartAnalysis:
    """Can ``controller`` move the plant away from ``x0_paper``? Computed on the derived model.

    1. u(x0) finite? (else the law is undefined there);
    2. ‖ẋ(x0)‖ ≤ :data:`EQUILIBRIUM_TOLERANCE`? (an equilibrium of the closed loop);
    3. if x2 = x4 = 0 at x0: is ẍ2 = 0 on the set {x2 = x4 = 0} at ``samples`` seeded points with
       x1, x3 within ±``neighbourhood`` of x0's? Then the set is invariant there (the elbow stays
       straight and at rest), and the transverse eigenvalues of ∂(ẋ2, ẋ4)/∂(x2, x4) (central
       differences with ``step``; truncation O(step²), rounding O(1e-16/step)) say how fast
       rounding errors leave it.

    Parameters
    ----------
    controller : ControllerSpec
        Its ``torque_paper`` is evaluated (with ``torque_limit`` applied).
    plant_params : AcrobotParams
        The simulated plant (its derived model, damping included).
    """
    from qtoolkit.model.dynamics import AcrobotModel

    x0 = as_paper_state(x0_paper, name="initial state")
    model = AcrobotModel(plant_params)
    torque = float(np.clip(controller.torque_paper(x0), -np.inf if torque_limit is None else -torque_limit,
                           np.inf if torque_limit is None else torque_limit))
    if not math.isfinite(torque):
        return StartAnalysis(torque, math.nan, False, False, None, None, None, False,
                             f"the law is undefined at x0 (u = {torque}): the controller cannot start")
    rate = _closed_loop_rate(model, controller, torque_limit, x0)
    rate_norm = float(np.linalg.norm(rate))
    equilibrium = rate_norm <= EQUILIBRIUM_TOLERANCE
    on_set = bool(x0[1] == 0.0 and x0[3] == 0.0)
    invariant = growth = escape = None
    if on_set:
        rng = np.random.default_rng(seed)
        points = np.zeros((samples, 4))
        points[:, 0] = x0[0] + rng.uniform(-neighbourhood, neighbourhood, samples)
        points[:, 2] = x0[2] + rng.uniform(-neighbourhood, neighbourhood, samples)
        elbow_accelerations = _closed_loop_rate(model, controller, torque_limit, np.vstack([x0, points]))[:, 3]
        invariant = bool(np.all(np.abs(elbow_accelerations) <= EQUILIBRIUM_TOLERANCE))
    if equilibrium or invariant:
        # Linearise about x0: all four directions at an equilibrium, the two transverse to
        # {x2 = x4 = 0} on that invariant set.
        components = (0, 1, 2, 3) if equilibrium else (1, 3)
        jacobian = _central_difference_jacobian(model, controller, torque_limit, x0, components, step)
        growth = float(np.max(np.linalg.eigvals(jacobian).real))
        if growth > 0:
            escape = math.log(ESCAPE_SIZE / ROUNDING_SIZE) / growth
    can_start = not equilibrium and not bool(invariant)
    verdict = _start_verdict(torque, rate_norm, equilibrium, on_set, invariant, growth, escape)
    return StartAnalysis(torque, rate_norm, equilibrium, on_set, invariant, growth, escape, can_start, verdict)


def _central_difference_jacobian(model, controller, torque_limit, x0, components, step) -> NDArray[np.float64]:
    """∂ẋ_i/∂x_j for i, j in ``components`` at x0, by central differences."""
    jacobian = np.empty((len(components), len(components)))
    for column, component in enumerate(components):
        delta = np.zeros(4)
        delta[component] = step
        difference = (_closed_loop_rate(model, controller, torque_limit, x0 + delta)
                      - _closed_loop_rate(model, controller, torque_limit, x0 - delta)) / (2 * step)
        jacobian[:, column] = difference[list(components)]
    return jacobian


def _start_verdict(torque, rate_norm, equilibrium, on_set, invariant, growth, escape) -> str:
    if equilibrium:
        parts = [
            f"x0 is an equilibrium of the closed loop (u(x0) = {torque:.1e} N·m, ‖ẋ(x0)‖ = {rate_norm:.1e}): "
            "in exact arithmetic the controller cannot start"
        ]
        where = "the equilibrium"
    elif on_set and invariant:
        parts = [
            f"u(x0) = {torque:.4g} N·m, but the set x2 = x4 = 0 is invariant around x0 (ẍ2 = 0 on it: the "
            "elbow never moves and the energy pumping ∝ x4 stays off), so in exact arithmetic the "
            "controller cannot swing up from x0"
        ]
        where = "the set (transversally)"
    else:
        text = f"u(x0) = {torque:.4g} N·m moves the arm (‖ẋ(x0)‖ = {rate_norm:.3g})"
        if on_set:
            text += "; the set x2 = x4 = 0 is not invariant (ẍ2 ≠ 0 on it)"
        return text + ": the controller can start."
    if growth is not None and growth > 0:
        parts.append(
            f"{where} is unstable (largest growth rate {growth:.4g} 1/s): rounding errors ({ROUNDING_SIZE:g}) "
            f"reach {ESCAPE_SIZE:g} in ≈ {escape:.3g} s, so in floating point the run does leave, on a path "
            "decided by rounding"
        )
    elif growth is not None:
        parts.append(f"{where} is not unstable (largest real part {growth:.3g} 1/s): the run stays")
    return "; ".join(parts) + "."


# -- the comparison ------------------------------------------------------------------------------------


@dataclass
class ComparisonRow:
    """One run of the comparison: a plant, an initial state, a controller.

    ``summary`` is the :class:`qtoolkit.sim.metrics.RunSummary` of the Drake run, ``cross_validation``
    the :class:`qtoolkit.sim.reference.CrossValidation` against ``solve_ivp``;
    ``departure_time`` (rows that cannot start in exact arithmetic) the observed time at which
    the Drake run got :data:`ESCAPE_SIZE` away from the equilibrium or the invariant set.
    """

    plant: str
    initial_state: str
    x0: NDArray[np.float64]
    controller: str
    kind: str
    angles: str | None
    design: str
    torque_limit: float | None
    status: str
    message: str
    summary: Any
    cross_validation: Any
    start: StartAnalysis
    wall_time: float
    integrator: str = ""
    departure_time: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values (one row object of ``qtoolkit compare --json``)."""
        summary = self.summary
        return {
            "plant": self.plant,
            "initial_state": self.initial_state,
            "x0": [float(value) for value in self.x0],
            "controller": self.controller,
            "kind": self.kind,
            "angles": self.angles,
            "design": self.design,
            "torque_limit": self.torque_limit,
            "status": self.status,
            "message": self.message,
            "converged": bool(summary.converged),
            "time_to_upright": _json_float(summary.time_to_upright),
            "peak_abs_u": _json_float(summary.peak_abs_u),
            "integral_u_squared": _json_float(summary.integral_u_squared),
            "peak_abs_x3": _json_float(summary.peak_abs_x3),
            "peak_abs_x4": _json_float(summary.peak_abs_x4),
            "wrap_crossings": int(summary.wrap_crossings),
            "final_state": [_json_float(value) for value in summary.final_state],
            "final_state_wrapped": [_json_float(value) for value in summary.final_state_wrapped],
            "cross_validation": self.cross_validation.as_dict() if self.cross_validation is not None else None,
            "start": self.start.as_dict(),
            "departure_time": _json_float(self.departure_time),
            "integrator": self.integrator,
            "wall_time_s": float(self.wall_time),
        }


@dataclass
class ComparisonResult:
    """The comparison: rows in run order, the logged runs, and what the table needs to say."""

    rows: list[ComparisonRow]
    runs: dict[tuple[str, str, str], Any] = field(repr=False)
    duration: float
    integrator: str
    criterion: str
    plants: tuple[str, ...]
    initial_states: dict[str, NDArray[np.float64]]
    controllers: tuple[ControllerChoice, ...]

    def table_rows(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per row."""
        return [row.as_dict() for row in self.rows]

    def cannot_start(self) -> list[ComparisonRow]:
        """Rows whose controller cannot leave the initial state in exact arithmetic."""
        return [row for row in self.rows if not row.start.can_start]

    def notes(self) -> list[str]:
        """Findings in words, computed from the rows.

        One note per (controller, initial state) that cannot start in exact arithmetic (with each
        plant's growth rate), one per Drake/solve_ivp outcome disagreement, and one per plant on
        which both Spong controllers ran: whether they followed the same path.
        """
        notes: list[str] = []
        groups: dict[tuple[str, str, bool], list[ComparisonRow]] = {}
        for row in self.cannot_start():
            groups.setdefault((row.controller, row.initial_state, row.start.equilibrium), []).append(row)
        for (controller, state, equilibrium), rows in groups.items():
            obstacle = (
                "the initial state is an equilibrium of the closed loop (u(x0) = 0 to rounding)"
                if equilibrium
                else "the set x2 = x4 = 0 (elbow straight, at rest) is invariant under the closed loop "
                "(ẍ2 = 0 on it, and the energy pumping ∝ x4 stays off)"
            )
            rates = "; ".join(
                f"{row.plant}: {row.start.transverse_growth_rate:.4g} 1/s, {row.start.escape_time:.2g} s"
                if row.start.escape_time is not None
                else f"{row.plant}: not unstable"
                for row in rows
            )
            observed = "; ".join(
                f"{row.plant}: {'never' if row.departure_time is None else f'{row.departure_time:.3g} s'}"
                for row in rows
            )
            notes.append(
                f"{controller} from {state}: {obstacle}, so in exact arithmetic it cannot start. The "
                f"{'equilibrium' if equilibrium else 'set'} repels (growth rate, and the time a "
                f"{ROUNDING_SIZE:g} rounding error needs to reach {ESCAPE_SIZE:g}: {rates}), so in floating "
                f"point the run does leave, on a path decided by rounding; the Drake runs got {ESCAPE_SIZE:g} "
                f"away after {observed} (a later departure means a smaller seed; Drake's controller "
                "on Drake's own plant evaluates the plant's own expressions)."
            )
        for row in self.rows:
            check = row.cross_validation
            if check is not None and not (check.same_outcome and check.same_status):
                notes.append(
                    f"Drake and solve_ivp reach different outcomes for {row.controller} on {row.plant} from "
                    f"{row.initial_state}: {check.explanation}"
                )
        for plant, pairs in self.spong_pairs().items():
            if pairs:
                text = "; ".join(
                    f"{state}: " + ("same path (max ‖Δx‖ = " f"{deviation:.1e})" if separation is None
                                    else f"paths separate at {separation:.3g} s")
                    for state, (deviation, separation) in pairs.items()
                )
                notes.append(f"The re-implemented and Drake's Spong controllers on {plant} ({text}).")
        return notes

    def spong_pairs(self) -> dict[str, dict[str, tuple[float, float | None]]]:
        """For Drake's default plant (where both Spong controllers have the same design model):
        state → (max ‖x_mine − x_drake‖ over the log, first time it exceeds 1e-3 or None)."""
        from qtoolkit.sim.reference import SEPARATION_THRESHOLD

        pairs: dict[str, dict[str, tuple[float, float | None]]] = {}
        for plant in self.plants:
            if plant != "drake":
                continue
            pairs[plant] = {}
            for state in self.initial_states:
                mine = self.runs.get((plant, state, ControllerChoice("spong").label))
                drakes = self.runs.get((plant, state, ControllerChoice("drake_spong").label))
                if mine is None or drakes is None:
                    continue
                count = min(len(mine.t), len(drakes.t))
                deviation = np.linalg.norm(mine.x[:count] - drakes.x[:count], axis=1)
                separated = np.flatnonzero(deviation > SEPARATION_THRESHOLD)
                separation = float(mine.t[separated[0]]) if len(separated) else None
                pairs[plant][state] = (float(np.max(deviation)), separation)
        return pairs


def _json_float(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def departure_time(run, start: StartAnalysis) -> float | None:
    """When a run that cannot start in exact arithmetic actually left, on its log (None: never,
    or the run can start). Distance from x0 (angles mod 2π) for an equilibrium; from the set
    x2 = x4 = 0 (x2 mod 2π) for the invariant set; the threshold is :data:`ESCAPE_SIZE`."""
    from qtoolkit.core.conventions import wrap_angle

    if start.can_start:
        return None
    x = np.asarray(run.x, dtype=float)
    if start.equilibrium:
        difference = x - x[0]
        difference[:, :2] = wrap_angle(difference[:, :2])
        distance = np.linalg.norm(difference, axis=1)
    else:
        distance = np.hypot(wrap_angle(x[:, 1]), x[:, 3])
    away = np.flatnonzero(distance > ESCAPE_SIZE)
    return float(run.t[away[0]]) if len(away) else None


@dataclass(frozen=True)
class _Case:
    plant: str
    state_name: str
    x0: tuple[float, float, float, float]
    choice: ControllerChoice
    duration: float
    integrator: str
    accuracy: float
    max_step: float
    cross_validate: bool


def _run_case(case: _Case) -> tuple[ComparisonRow, Any]:
    """Simulate, summarise and cross-validate one case (module level: picklable for processes)."""
    from qtoolkit.sim.closed_loop import named_plant, simulate_closed_loop
    from qtoolkit.sim.metrics import summarize_run
    from qtoolkit.sim.reference import cross_validate as compare_runs
    from qtoolkit.sim.reference import reference_for

    started = time.perf_counter()
    plant = named_plant(case.plant)
    choice = case.choice
    x0 = np.array(case.x0, dtype=float)
    controller = make_controller(choice, plant)
    start = analyse_start(controller, plant.params, x0, torque_limit=choice.torque_limit)
    run = simulate_closed_loop(
        plant=plant, controller=controller, x0_paper=x0, duration=case.duration, integrator=case.integrator,
        accuracy=case.accuracy, max_step=case.max_step, torque_limit=choice.torque_limit,
    )
    summary = summarize_run(run)
    check = None
    if case.cross_validate:
        reference = reference_for(run, plant=plant, controller=controller)
        check = compare_runs(run, reference)
    row = ComparisonRow(
        plant=plant.name, initial_state=case.state_name, x0=x0, controller=choice.label, kind=choice.kind,
        angles=choice.angles, design=design_description(choice, plant.name), torque_limit=choice.torque_limit,
        status=run.status, message=run.message, summary=summary, cross_validation=check, start=start,
        wall_time=time.perf_counter() - started, integrator=run.integrator,
        departure_time=departure_time(run, start),
    )
    return row, run


def run_comparison(
    *,
    duration: float = DEFAULT_DURATION,
    plants: Sequence[str] = COMPARISON_PLANTS,
    initial_states: dict[str, ArrayLike] | None = None,
    controllers: Sequence[ControllerChoice] | None = None,
    integrator: str = COMPARISON_INTEGRATOR,
    accuracy: float = COMPARISON_ACCURACY,
    max_step: float = 0.01,
    cross_validate: bool = True,
    limited_plants: Sequence[str] = LIMITED_PLANTS,
    workers: int = 1,
    progress: Callable[[str], None] | None = None,
) -> ComparisonResult:
    """Run every (plant, initial state, controller) of the comparison.

    Parameters
    ----------
    duration : float
        Horizon of each run [s] (:data:`DEFAULT_DURATION`).
    plants : names for :func:`qtoolkit.sim.closed_loop.named_plant`
    initial_states : dict name → paper state, optional
        Default :func:`comparison_initial_states`.
    controllers : sequence of ControllerChoice, optional
        Default :func:`default_controllers`.
    integrator, accuracy, max_step : the Drake simulator's (see ``simulate_closed_loop``)
    cross_validate : bool
        Integrate each run again with ``solve_ivp`` and compare (the studies always do).
    limited_plants : names
        The plants on which controllers with a ``torque_limit`` are run (:data:`LIMITED_PLANTS`).
    workers : int
        Processes to spread the runs over (1: in this process). The rows come back in the same
        order and with the same numbers whatever the count.
    progress : callable, optional
        Called with one line after each run.
    """
    from qtoolkit.sim.closed_loop import named_plant
    from qtoolkit.sim.metrics import convergence_criterion

    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be positive and finite, got {duration!r} s")
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    plant_specs = [named_plant(name) for name in plants]
    if not plant_specs:
        raise InputError("no plants to compare")
    states = comparison_initial_states() if initial_states is None else {
        name: as_paper_state(x, name=f"initial state {name!r}") for name, x in initial_states.items()
    }
    if not states:
        raise InputError("no initial states to compare")
    choices = tuple(default_controllers() if controllers is None else controllers)
    if not choices:
        raise InputError("no controllers to compare")

    cases = [
        _Case(plant=plant.name, state_name=state_name, x0=tuple(float(value) for value in x0), choice=choice,
              duration=float(duration), integrator=integrator, accuracy=float(accuracy), max_step=float(max_step),
              cross_validate=cross_validate)
        for plant in plant_specs for state_name, x0 in states.items() for choice in choices
        if choice.torque_limit is None or plant.name in limited_plants
    ]
    if not cases:
        raise InputError("nothing to compare: every chosen controller is torque-limited and no chosen plant is "
                         f"among the limited plants {tuple(limited_plants)}")
    results: list[tuple[ComparisonRow, Any] | None] = [None] * len(cases)
    done = 0

    def record(index: int, outcome: tuple[ComparisonRow, Any]) -> None:
        nonlocal done
        results[index] = outcome
        done += 1
        if progress is not None:
            progress(_progress_line(done, len(cases), outcome[0]))

    if workers == 1:
        for index, case in enumerate(cases):
            record(index, _run_case(case))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn, not fork: the parent holds Drake and compiled-law state that a fork would copy
        # half-initialised into the children.
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_run_case, case): index for index, case in enumerate(cases)}
            for future in as_completed(futures):
                record(futures[future], future.result())
    rows = [outcome[0] for outcome in results]
    runs = {(row.plant, row.initial_state, row.controller): outcome[1] for row, outcome in zip(rows, results)}
    return ComparisonResult(
        rows=rows, runs=runs, duration=float(duration), integrator=results[0][1].integrator,
        criterion=convergence_criterion(ball=0.1, hold=2.0), plants=tuple(plant.name for plant in plant_specs),
        initial_states={name: np.array(x, dtype=float) for name, x in states.items()}, controllers=choices,
    )


def _progress_line(index: int, total: int, row: ComparisonRow) -> str:
    outcome = _outcome_text(row)
    check = "" if row.cross_validation is None else f", solve_ivp: {cross_validation_text(row.cross_validation)}"
    return f"[{index}/{total}] {row.plant} | {row.initial_state} | {row.controller}: {outcome}{check} ({row.wall_time:.1f} s)"


def _outcome_text(row: ComparisonRow) -> str:
    if row.summary.converged:
        return f"upright at {row.summary.time_to_upright:.2f} s"
    if row.status != "ok":
        return row.status
    return "not upright"


# -- the table in text ---------------------------------------------------------------------------------

TABLE_COLUMNS = ("plant", "initial state", "controller", "design", "outcome", "t_up [s]", "peak|u| [N·m]",
                 "∫u² [N²m²s]", "peak|x3| [rad/s]", "peak|x4| [rad/s]", "solve_ivp", "start")


def table_cells(row: ComparisonRow) -> tuple[str, ...]:
    """The row as strings, in :data:`TABLE_COLUMNS` order."""
    summary = row.summary
    outcome = "upright" if summary.converged else (row.status if row.status != "ok" else "not upright")
    if not summary.converged:
        ended = ", ".join(f"{value:.2f}" for value in summary.final_state_wrapped)
        outcome += f" (ends at ({ended}) wrapped)"
    check = "—" if row.cross_validation is None else cross_validation_text(row.cross_validation)
    start = "ok" if row.start.can_start else "cannot start (exact)"
    return (
        row.plant,
        row.initial_state,
        row.controller,
        row.design,
        outcome,
        "—" if summary.time_to_upright is None else f"{summary.time_to_upright:.2f}",
        f"{summary.peak_abs_u:.4g}",
        f"{summary.integral_u_squared:.4g}",
        f"{summary.peak_abs_x3:.4g}",
        f"{summary.peak_abs_x4:.4g}",
        check,
        start,
    )


def cross_validation_text(check) -> str:
    """The cross-validation in a few words: same outcome? same final state? when paths separate."""
    if not check.same_outcome or not check.same_status:
        return "DIFFERENT outcome"
    if check.agree:
        return "same outcome and final state"
    if check.separation_time is not None:
        return f"same outcome; paths separate at {check.separation_time:.3g} s"
    return f"same outcome; finals {check.final_state_difference:.1e} apart"


def format_table(result: ComparisonResult) -> str:
    """The comparison as a plain-text table, with the criterion, integrator and notes below."""
    cells = [TABLE_COLUMNS] + [table_cells(row) for row in result.rows]
    widths = [max(len(line[column]) for line in cells) for column in range(len(TABLE_COLUMNS))]
    lines = ["  ".join(text.ljust(width) for text, width in zip(line, widths)).rstrip() for line in cells]
    lines.insert(1, "  ".join("-" * width for width in widths))
    lines += [
        "",
        f"horizon {result.duration:g} s; integrator {result.integrator}; {result.criterion}.",
        "Initial states (paper x): " + "; ".join(
            f"{name} = ({', '.join(f'{value:.4g}' for value in x)})" for name, x in result.initial_states.items()
        ) + f". Drake's from {DRAKE_TEST_STATES_SOURCE}.",
    ]
    notes = result.notes()
    if notes:
        lines += ["", "Notes:"] + [f"- {note}" for note in notes]
    return "\n".join(lines)


# -- equality of the re-implementation with Drake's controller ------------------------------------------


@dataclass(frozen=True)
class SpongEquality:
    """The re-implemented Spong law against Drake's ``AcrobotSpongController`` on Drake's defaults.

    Attributes
    ----------
    states : int
        How many seeded Drake states were compared (half over θ1, θ2 ∈ [−3π, 3π], rates in
        [−10, 10] rad/s; half near the upright, σ = 0.1 rad, 0.2 rad/s).
    seed : int
    max_abs_du : float
        max |u_mine − u_drake| over the states [N·m].
    max_relative_du : float
        max |Δu| / (1 + |u_p| + |u_e|): the difference relative to the size of the swing-up
        terms, whose cancellation sets the rounding error.
    branch_counts : dict
        How many states fell in each branch (balancing, swing-up, saturated).
    trajectory_theta0 : (4,)
        Drake θ of the closed-loop comparison (Drake's run_swing_up test state).
    horizon : float [s]
    max_trajectory_deviation : float
        max over the log of ‖x_mine(t) − x_drake(t)‖₂, both in Drake diagrams with the default
        plant and the same integrator.
    final_deviation : float
        ‖x_mine(T) − x_drake(T)‖₂.
    """

    states: int
    seed: int
    max_abs_du: float
    max_relative_du: float
    branch_counts: dict[str, int]
    trajectory_theta0: NDArray[np.float64]
    horizon: float
    max_trajectory_deviation: float
    final_deviation: float
    integrator: str

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {
            "states": self.states,
            "seed": self.seed,
            "max_abs_du": self.max_abs_du,
            "max_relative_du": self.max_relative_du,
            "branch_counts": dict(self.branch_counts),
            "trajectory_theta0": [float(value) for value in self.trajectory_theta0],
            "horizon": self.horizon,
            "max_trajectory_deviation": self.max_trajectory_deviation,
            "final_deviation": self.final_deviation,
            "integrator": self.integrator,
        }


def equality_sample_states_theta(count: int, seed: int) -> NDArray[np.float64]:
    """Seeded Drake states for the equality check (see :class:`SpongEquality`), shape (count, 4)."""
    rng = np.random.default_rng(seed)
    wide = count // 2
    global_states = rng.uniform([-3 * np.pi, -3 * np.pi, -10.0, -10.0], [3 * np.pi, 3 * np.pi, 10.0, 10.0], (wide, 4))
    upright = paper_to_drake_theta(np.zeros(4))
    near = upright + rng.normal(0.0, 1.0, (count - wide, 4)) * np.array([0.1, 0.1, 0.2, 0.2])
    return np.vstack([global_states, near])


def spong_equality_study(*, states: int = 4000, seed: int = 20240607, horizon: float = 10.0) -> SpongEquality:
    """Compare :class:`qtoolkit.control.spong.SpongControllerSpec` (on Drake's defaults) with Drake's controller.

    The law on ``states`` seeded states, through Drake's output port; then the closed loop from
    Drake's run_swing_up test state for ``horizon`` seconds (10 s is that test's own horizon).
    """
    from qtoolkit.sim.closed_loop import named_plant, simulate_closed_loop
    from qtoolkit.control.spong import DrakeSpongControllerSpec, SpongControllerSpec

    mine = SpongControllerSpec(AcrobotParams.drake_default())
    drake = DrakeSpongControllerSpec()
    theta = equality_sample_states_theta(states, seed)
    difference = np.abs(mine.torque_theta(theta) - drake.torque_theta(theta))
    partial_feedback_linearisation, energy_pumping = mine.law.swing_up_terms_theta(theta)
    scale = 1.0 + np.abs(partial_feedback_linearisation) + np.abs(energy_pumping)
    balancing = mine.law.balancing_theta(theta)
    saturated = np.abs(mine.torque_theta(theta)) >= mine.controller_parameters.torque_bound
    counts = {
        "balancing": int(np.sum(balancing)),
        "swing_up": int(np.sum(~balancing)),
        "saturated": int(np.sum(saturated)),
    }
    theta0 = np.array(DRAKE_TEST_STATES_THETA["Drake run_swing_up test"], dtype=float)
    plant = named_plant("drake")
    runs = [
        simulate_closed_loop(plant=plant, controller=spec, x0_paper=drake_theta_to_paper(theta0), duration=horizon,
                             integrator=COMPARISON_INTEGRATOR, accuracy=COMPARISON_ACCURACY)
        for spec in (mine, drake)
    ]
    count = min(len(runs[0].t), len(runs[1].t))
    deviation = np.linalg.norm(runs[0].x[:count] - runs[1].x[:count], axis=1)
    return SpongEquality(
        states=int(len(theta)), seed=seed, max_abs_du=float(np.max(difference)),
        max_relative_du=float(np.max(difference / scale)), branch_counts=counts, trajectory_theta0=theta0,
        horizon=float(horizon), max_trajectory_deviation=float(np.max(deviation)),
        final_deviation=float(deviation[-1]), integrator=runs[0].integrator,
    )


# -- figures ----------------------------------------------------------------------------------------------

_FIGURE_CONTROLLERS = ("quotient unwrapped", "spong (re-impl.)", "Drake spong")


def trajectory_figure(result: ComparisonResult, *, plant: str, initial_state: str, controllers: Sequence[str] | None = None):
    """x1, x2 (wrapped), x3, x4 and u against time for the chosen controllers (matplotlib Figure)."""
    from matplotlib.figure import Figure

    from qtoolkit.core.conventions import wrap_paper_angles

    labels = [label for label in (controllers or _FIGURE_CONTROLLERS)
              if (plant, initial_state, label) in result.runs]
    if not labels:
        raise InputError(f"no runs for plant {plant!r} from {initial_state!r}")
    figure = Figure(figsize=(7.0, 8.0), constrained_layout=True)
    axes = figure.subplots(5, 1, sharex=True)
    def wrapped(run, column: int) -> NDArray[np.float64]:
        # Break the line where the wrapped angle jumps by 2π instead of drawing a vertical stroke.
        angle = wrap_paper_angles(run.x)[:, column]
        jumps = np.flatnonzero(np.abs(np.diff(angle)) > np.pi)
        return np.insert(angle, jumps + 1, np.nan), np.insert(run.t, jumps + 1, np.nan)

    quantities = (
        ("x1 (mod 2π) [rad]", lambda run: wrapped(run, 0)),
        ("x2 (mod 2π) [rad]", lambda run: wrapped(run, 1)),
        ("x3 [rad/s]", lambda run: (run.x[:, 2], run.t)),
        ("x4 [rad/s]", lambda run: (run.x[:, 3], run.t)),
        ("u [N·m]", lambda run: (run.u, run.t)),
    )
    for label in labels:
        run = result.runs[(plant, initial_state, label)]
        for axis, (_, quantity) in zip(axes, quantities):
            values, times = quantity(run)
            axis.plot(times, values, linewidth=0.8, label=label)
    for axis, (name, _) in zip(axes, quantities):
        axis.set_ylabel(name)
        axis.grid(True, linewidth=0.3)
    axes[-1].set_yscale("symlog", linthresh=20.0)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=7)
    figure.suptitle(f"{plant}: from {initial_state}", fontsize=10)
    return figure


def effort_figure(result: ComparisonResult):
    """Peak |u| and time to upright per run, grouped by plant and initial state (matplotlib Figure)."""
    from matplotlib.figure import Figure

    groups = [(plant, state) for plant in result.plants for state in result.initial_states]
    labels = [choice.label for choice in result.controllers]
    rows = {(row.plant, row.initial_state, row.controller): row for row in result.rows}
    figure = Figure(figsize=(7.5, 7.0), constrained_layout=True)
    peak_axis, time_axis = figure.subplots(2, 1, sharex=True)
    width = 0.8 / max(len(labels), 1)
    positions = np.arange(len(groups))
    for index, label in enumerate(labels):
        offsets = positions - 0.4 + (index + 0.5) * width
        peaks = [rows[(plant, state, label)].summary.peak_abs_u if (plant, state, label) in rows else np.nan
                 for plant, state in groups]
        times = []
        for plant, state in groups:
            row = rows.get((plant, state, label))
            times.append(np.nan if row is None or row.summary.time_to_upright is None else row.summary.time_to_upright)
        peak_axis.bar(offsets, peaks, width=width, label=label)
        time_axis.bar(offsets, times, width=width, label=label)
    peak_axis.set_yscale("log")
    peak_axis.set_ylim(bottom=1.0)  # the Spong bars (20 N·m) must show on the log axis
    peak_axis.set_ylabel("peak |u| [N·m]")
    time_axis.set_ylabel("time to upright [s]\n(no bar: not upright)")
    time_axis.set_xticks(positions)
    time_axis.set_xticklabels([f"{plant}\n{state}" for plant, state in groups], rotation=90, fontsize=6)
    for axis in (peak_axis, time_axis):
        axis.grid(True, axis="y", linewidth=0.3)
    peak_axis.legend(fontsize=6, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.0))
    return figure


def comparison_figures(result: ComparisonResult) -> dict[str, Any]:
    """Name → matplotlib Figure: one trajectory figure per plant and initial state, and the effort bars."""
    figures = {"effort": effort_figure(result)}
    for plant in result.plants:
        for index, state in enumerate(result.initial_states):
            try:
                figures[f"trajectories_{plant}_{index}"] = trajectory_figure(result, plant=plant, initial_state=state)
            except InputError:
                continue  # a reduced comparison without those controllers
    return figures


def write_figures(figures: dict[str, Any], out_dir: str | Path, *, format: str = "svg") -> list[Path]:
    """Write each figure to ``out_dir/<name>.<format>`` atomically (:mod:`qtoolkit.core.files`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [write_figure(out_dir / f"{name}.{format}", figure) for name, figure in figures.items()]

r"""How each batch run ended: the five outcome classes of :mod:`qtoolkit.sim.outcomes`, without a log.

Every run of a batch study is classified by :func:`qtoolkit.sim.outcomes.outcome_codes` from its
verdict, its final state and the closed loop's accelerations ẋ3, ẋ4 at that state, which the
kernel's own lane code evaluates (:func:`~qtoolkit.studies.batch.simulator.closed_loop_rates`)
with the run's plant, controller and torque-limit rows: the class judges the closed loop the run
integrated. The torque there is what holds an equilibrium.

A run still moving at the end (``no_equilibrium``) has no log to read an envelope from, so two
answers are given, each where it pays:

**The linearisation (every run still moving near the upright).** Within
:data:`~qtoolkit.sim.outcomes.LINEAR_RADIUS` of the upright the closed loop is its Jacobian A there
(:func:`qtoolkit.sim.outcomes.upright_jacobian` of the kernel's rates with the run's rows). When A
is Hurwitz (σ = −max Re λ > 0) the linear system is propagated from the final state
(:func:`linear_entry_times`), and the run is *approaching* the upright, predicted inside the ball
for good from the last time the linear state is outside it. The propagation is exact for the
linear system: it stops when the Lyapunov function V = xᵀPx ((A + σ/2)ᵀP + P(A + σ/2) = −I, so
that V decays at least as e^{−σt}) is below λ_min(P)·ball², below which ‖x‖ stays inside the
ball. (The final distance alone would not do: the slow modes near the upright oscillate, and the
final state need not be where the envelope is.)
A is the continuous closed loop's: sampling, noise and delay are not in it (a slow mode is
sensitive to them: on the damped plant below, the sampled loop at 2 ms decays markedly faster
than the continuous one), so where a study samples, the longer run decides.

**A longer run (the robustness study).** Its runs are few, and each level's success rate is
what the study reports, so a slow decay must not pass for a failure: its runs still moving near
the upright are run again from their initial state over :data:`EXTENSION_FACTOR` times the
horizon (:func:`extend_moving_runs`) — the same runs continued, since the kernel is deterministic
and every noise draw depends only on (run, step, channel) — and the class at the longer horizon
and the time to upright are reported beside the 30-s verdict, which stays the study's. At most
:data:`EXTENSION_MAX_SHARE` of a batch is run again (the nearest to the upright first), so the
work estimate can include it (:func:`extension_allowance`). The domain-of-attraction maps and the
gain search judge at the paper's horizon and keep the linearised prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.sim.outcomes import (
    LINEAR_RADIUS, NO_EQUILIBRIUM, OFFSET_EQUILIBRIUM, OUTCOME_CLASSES, OUTCOME_DESCRIPTIONS, SPURIOUS_EQUILIBRIUM,
    UPRIGHT, Outcome, linear_entry_times, outcome_codes, upright_jacobian, wrap_coordinates,
)
from qtoolkit.studies.batch.simulator import (
    STATUS_DIVERGED, STATUS_NON_FINITE, BatchProblem, BatchResult, closed_loop_rates,
)

__all__ = [
    "CLASS_COLOURS", "CLASS_LABELS", "EXTENSION_FACTOR", "EXTENSION_MAX_SHARE", "TARGET_CLASS_LABELS", "BatchOutcomes",
    "Extension", "classify_batch", "extend_moving_runs", "extension_allowance", "extension_cap",
]

#: How many times the horizon the robustness study runs its runs still moving near the upright:
#: the slowest near-upright decays the default study meets (unmodelled damping of 0.1 N·m·s/rad:
#: σ ≈ 0.02 /s on Table I) enter the ball at about one and a half to two horizons; four leave
#: room for slower ones, and the runs are few.
EXTENSION_FACTOR = 4
#: At most this share of a batch's runs is run again (the nearest to the upright first): the
#: reruns then cost at most EXTENSION_FACTOR × EXTENSION_MAX_SHARE = half of the batch's own
#: full-length work, which the work estimate includes. The default robustness study needs a
#: little over half of it (quotient law: 89 of 1160 runs).
EXTENSION_MAX_SHARE = 1 / 8
#: Colours and short labels of the classes, by code, for maps and legends (the same everywhere).
CLASS_COLOURS: tuple[str, ...] = ("#2e7d32", "#80cbc4", "#ef6c00", "#9e9e9e", "#c62828")
CLASS_LABELS: tuple[str, ...] = ("upright", "offset equilibrium", "spurious equilibrium", "no equilibrium (moving)",
                                 "diverged")
#: The same for a map about another target (a derivation file's claim): "upright" is "at the target".
TARGET_CLASS_LABELS: tuple[str, ...] = ("at the target", "offset equilibrium", "other equilibrium",
                                        "no equilibrium (moving)", "diverged")


@dataclass(frozen=True)
class Extension:
    """Runs of a batch run again over a longer horizon (:func:`extend_moving_runs`).

    ``indices`` are the rerun runs (into the batch); ``outcomes`` their classes at ``duration``;
    ``time_to_upright`` [s] when they are upright then (NaN otherwise); ``skipped`` the runs still
    moving near the upright that were not rerun (past :data:`EXTENSION_MAX_SHARE`).
    """

    duration: float
    indices: NDArray[np.int64]
    outcomes: "BatchOutcomes"
    time_to_upright: NDArray[np.float64]
    skipped: int = 0

    def lookup(self, index: int) -> int | None:
        """Position of batch run ``index`` among the rerun runs (None: not rerun)."""
        found = np.flatnonzero(self.indices == index)
        return int(found[0]) if len(found) else None

    def as_dict(self) -> dict:
        return {"duration": float(self.duration), "runs": int(len(self.indices)), "skipped": int(self.skipped),
                "counts": self.outcomes.counts(),
                "upright_by": _finite_or_none(np.nanmax(self.time_to_upright))
                if np.any(np.isfinite(self.time_to_upright)) else None}


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class BatchOutcomes:
    """The class of every run of a batch and what goes with it (build with :func:`classify_batch`).

    Attributes
    ----------
    codes : (n,) int8
        Index into :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES`.
    deviations : (n, 4)
        Final states with the angles wrapped (the distance from the upright or target, per coordinate).
    final_torque : (n,)
        u at the final state [N·m] (the holding torque of an equilibrium).
    decay_rate : (n,)
        σ [1/s] of the linearised closed loop at the upright, for runs still moving within
        LINEAR_RADIUS of it (NaN for the others).
    predicted_entry : (n,)
        When the linearisation puts such a run inside the ball for good [s from the start] (NaN:
        not approaching, or not predicted).
    horizon, ball : float
        The batch's duration [s] and upright ball.
    angles : (bool, bool)
        Which coordinates are angles (wrapped); lengths are not.
    extension : Extension or None
        The runs run again over a longer horizon, when the study does that.
    """

    codes: NDArray[np.int8]
    deviations: NDArray[np.float64]
    final_torque: NDArray[np.float64]
    decay_rate: NDArray[np.float64]
    predicted_entry: NDArray[np.float64]
    horizon: float
    ball: float
    angles: tuple[bool, bool] = (True, True)
    extension: Extension | None = None

    @property
    def size(self) -> int:
        return int(len(self.codes))

    @property
    def distance(self) -> NDArray[np.float64]:
        """Final Euclidean distance from the upright (angles wrapped)."""
        return np.linalg.norm(self.deviations, axis=1)

    @property
    def near_moving(self) -> NDArray[np.bool_]:
        """Still moving at the end, within LINEAR_RADIUS of the upright (where the linearisation speaks)."""
        return (self.codes == NO_EQUILIBRIUM) & (self.distance <= LINEAR_RADIUS)

    @property
    def approaching(self) -> NDArray[np.bool_]:
        """Still moving near the upright, which is exponentially stable for this closed loop."""
        return self.near_moving & (self.decay_rate > 0)

    def counts(self, mask: ArrayLike | None = None) -> dict[str, int]:
        """Runs per class (of the runs where ``mask`` is true)."""
        codes = self.codes if mask is None else self.codes[np.asarray(mask, dtype=bool).reshape(-1)]
        return {name: int(np.sum(codes == code)) for code, name in enumerate(OUTCOME_CLASSES)}

    def grid(self, sizes: tuple[int, int]) -> NDArray[np.int8]:
        """The codes laid out on a map's grid."""
        return self.codes.reshape(sizes)

    def outcome(self, index: int) -> Outcome:
        """Run ``index`` as a :class:`qtoolkit.sim.outcomes.Outcome` (offset and holding torque for equilibria)."""
        code, wrapped = int(self.codes[index]), self.deviations[index]
        if code in (OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM):
            return Outcome(OUTCOME_CLASSES[code], wrapped.copy(), offset=(float(wrapped[0]), float(wrapped[1])),
                           holding_torque=float(self.final_torque[index]))
        return Outcome(OUTCOME_CLASSES[code], wrapped.copy())

    def approach_text(self, index: int) -> str:
        """For a run still moving: how far from the upright, and what the linearisation (and a longer run) say."""
        distance = float(self.distance[index])
        if distance > LINEAR_RADIUS:
            text = f"still moving, {distance:.3g} from the upright at {self.horizon:g} s"
        else:
            sigma, entry = float(self.decay_rate[index]), float(self.predicted_entry[index])
            text = f"still moving, {distance:.3g} from the upright at {self.horizon:g} s; "
            if not sigma > 0:
                text += f"the upright's linearisation is not stable (max Re λ = {-sigma:+.3g})"
            elif math.isfinite(entry):
                text += (f"approaching it (linearised slowest decay e^(−{sigma:.3g} t)): predicted inside the "
                         f"{self.ball:g} ball for good by t ≈ {entry:.3g} s")
            else:
                text += f"approaching it too slowly to predict (linearised slowest decay e^(−{sigma:.3g} t))"
        return text + self.extension_text(index)

    def extension_text(self, index: int) -> str:
        """'; run over 120 s: upright from t = 48.8 s' for a run that was run again, else ''."""
        if self.extension is None:
            return ""
        position = self.extension.lookup(index)
        if position is None:
            return ""
        longer = self.extension.outcomes
        code = int(longer.codes[position])
        head = f"; run over {self.extension.duration:g} s: "
        if code == UPRIGHT:
            return head + f"upright from t = {self.extension.time_to_upright[position]:.3g} s"
        if code in (OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM):
            return head + longer.outcome(position).describe()
        if code == NO_EQUILIBRIUM:
            return head + f"still moving, {longer.distance[position]:.3g} from the upright"
        return head + "diverged"

    def describe(self, index: int) -> str:
        """Run ``index``'s class with its figures, in one phrase."""
        code = int(self.codes[index])
        if code == NO_EQUILIBRIUM:
            return self.approach_text(index)
        if code in (OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM):
            return self.outcome(index).describe()
        return OUTCOME_DESCRIPTIONS[OUTCOME_CLASSES[code]] if code != UPRIGHT else "upright"

    def as_dict(self) -> dict:
        """Counts per class, runs still approaching, and the longer runs (JSON-ready)."""
        approaching = self.approaching
        entries = self.predicted_entry[approaching & np.isfinite(self.predicted_entry)]
        return {
            "counts": self.counts(), "moving_near_upright": int(np.sum(self.near_moving)),
            "approaching": int(np.sum(approaching)),
            "latest_predicted_entry_s": _finite_or_none(entries.max()) if len(entries) else None,
            "extension": None if self.extension is None else self.extension.as_dict(),
        }

    def arrays(self) -> dict[str, NDArray]:
        """Per-run arrays for npz files (the longer runs: index, class and time to upright; −1 / NaN where not rerun)."""
        extended_code = np.full(self.size, -1, np.int8)
        extended_time = np.full(self.size, np.nan)
        if self.extension is not None and len(self.extension.indices):
            extended_code[self.extension.indices] = self.extension.outcomes.codes
            extended_time[self.extension.indices] = self.extension.time_to_upright
        return {"outcome": self.codes, "final_torque": self.final_torque, "decay_rate": self.decay_rate,
                "predicted_entry": self.predicted_entry, "extended_outcome": extended_code,
                "extended_time_to_upright": extended_time}


def _rows_key(problem: BatchProblem, index: int) -> bytes:
    return b"".join(np.ascontiguousarray(array[index]).tobytes() for array in (
        problem.plant_parameters, problem.controller_parameters, problem.torque_limits))


def classify_batch(problem: BatchProblem, result: BatchResult, *, angles: tuple[bool, bool] = (True, True)) -> BatchOutcomes:
    """The class of every run of ``result`` (the runs of ``problem``), and for runs still moving
    near the upright the linearised prediction (see the module docstring).

    The upright is x = 0 of the kernel's state: the paper's upright for the named families, the
    claim's target for a derivation file's (``angles`` says which of its coordinates wrap).
    """
    states = result.final_states
    rates, torque = closed_loop_rates(problem.family, states, plant_parameters=problem.plant_parameters,
                                      controller_parameters=problem.controller_parameters,
                                      torque_limits=problem.torque_limits)
    diverged = np.isin(result.status, (STATUS_DIVERGED, STATUS_NON_FINITE))
    codes = outcome_codes(converged=result.converged, diverged=diverged,
                          final_states=states, final_accelerations=rates[:, 2:], angles=angles)
    deviations = wrap_coordinates(states, angles)
    decay_rate = np.full(result.size, np.nan)
    predicted = np.full(result.size, np.nan)
    near = (codes == NO_EQUILIBRIUM) & (np.linalg.norm(deviations, axis=1) <= LINEAR_RADIUS)
    groups: dict[bytes, list[int]] = {}
    for index in np.flatnonzero(near):
        groups.setdefault(_rows_key(problem, int(index)), []).append(int(index))
    for members in groups.values():
        first = members[0]
        rows = {"plant_parameters": problem.plant_parameters[first], "controller_parameters":
                problem.controller_parameters[first], "torque_limits": problem.torque_limits[first:first + 1]}
        jacobian = upright_jacobian(lambda x: closed_loop_rates(problem.family, x[None, :], **rows)[0][0])
        sigma, times = linear_entry_times(jacobian, deviations[members], ball=problem.settings.ball)
        decay_rate[members] = sigma
        predicted[members] = problem.settings.duration + times
    return BatchOutcomes(codes=codes, deviations=deviations, final_torque=np.asarray(torque, dtype=float),
                         decay_rate=decay_rate, predicted_entry=predicted, horizon=float(problem.settings.duration),
                         ball=float(problem.settings.ball), angles=tuple(angles))


def extension_cap(runs: int) -> int:
    """The most runs of a batch of ``runs`` that :func:`extend_moving_runs` runs again."""
    return int(math.ceil(runs * EXTENSION_MAX_SHARE))


def extension_allowance(runs: float, steps_per_run: float) -> float:
    """The most state-steps :func:`extend_moving_runs` adds to a batch of ``runs`` full-length runs
    of ``steps_per_run`` steps (for the work estimate)."""
    return EXTENSION_FACTOR * math.ceil(float(runs) * EXTENSION_MAX_SHARE) * float(steps_per_run)


def extend_moving_runs(problem: BatchProblem, result: BatchResult, outcomes: BatchOutcomes, *, runner=None,
                       description: str = "longer runs") -> BatchOutcomes:
    """``outcomes`` with an :class:`Extension`: its runs still moving near the upright run again
    from their initial states over :data:`EXTENSION_FACTOR` × the horizon (at most
    :func:`extension_cap` of them, the nearest first)."""
    from qtoolkit.studies.batch.distributed import Runner

    candidates = np.flatnonzero(outcomes.near_moving)
    chosen = np.sort(candidates[np.argsort(outcomes.distance[candidates], kind="stable")][:extension_cap(result.size)])
    settings = replace(problem.settings, duration=EXTENSION_FACTOR * problem.settings.duration)
    if len(chosen) == 0:
        empty = BatchOutcomes(codes=np.zeros(0, np.int8), deviations=np.zeros((0, 4)), final_torque=np.zeros(0),
                              decay_rate=np.zeros(0), predicted_entry=np.zeros(0), horizon=settings.duration,
                              ball=settings.ball, angles=outcomes.angles)
        return replace(outcomes, extension=Extension(settings.duration, chosen, empty, np.zeros(0), 0))
    longer_problem = problem.select(chosen, settings=settings)
    longer = (runner or Runner()).run(longer_problem, description=description)
    return replace(outcomes, extension=Extension(
        duration=settings.duration, indices=chosen, outcomes=classify_batch(longer_problem, longer, angles=outcomes.angles),
        time_to_upright=longer.time_to_upright, skipped=int(len(candidates) - len(chosen))))

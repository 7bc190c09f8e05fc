r"""How a closed-loop run ended: one of five outcome classes, the same for every study.

``upright``
    converged: the criterion of :func:`qtoolkit.sim.metrics.convergence_criterion` holds.
``offset_equilibrium``
    at rest (:data:`REST_TOLERANCE`) at an equilibrium whose configuration, angles wrapped, is
    within :data:`OFFSET_RADIUS` of the upright but outside the ball: the law balances the arm
    off the target. (The upright is an equilibrium of every plant, since the law's torque there is
    zero; on a plant other than its design model the law can make it unstable, and the arm comes
    to rest where the law's torque equals the elbow's gravity load: the law has no integral action
    that would rule such a point out.) The offset and the torque that holds it are kept.
``spurious_equilibrium``
    at rest at an equilibrium farther from the upright (a closed-loop equilibrium the design did
    not intend, or the hanging position).
``no_equilibrium``
    still moving at the end of the horizon. With the run's log and the closed loop's Jacobian at
    the upright, :func:`approach_to_upright` says whether it is still approaching the upright and,
    from the linearisation propagated from the final state, when it would enter the ball.
``diverged``
    the state left the divergence bound or became non-finite.

Every function takes states in the paper's convention, x = (q1 − π/2, q2, q̇1, q̇2), angles
unwrapped; "distance to the upright" always wraps the angles to (−π, π].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import wrap_angle, wrap_paper_angles
from qtoolkit.core.numerics import central_difference_jacobian

__all__ = [
    "ARRIVAL_MARGIN", "JACOBIAN_STEP", "LINEAR_RADIUS", "OFFSET_RADIUS", "OUTCOME_CLASSES", "OUTCOME_DESCRIPTIONS",
    "LINEAR_PREDICTION_MAX_STEPS", "LINEAR_PREDICTION_STEP", "LINEAR_PREDICTION_STEPS_PER_RATE", "PREDICTION_STEP",
    "REST_TOLERANCE", "Approach", "Outcome", "approach_to_upright", "classify_outcome", "linear_entry_times",
    "outcome_codes", "upright_jacobian", "wrap_coordinates",
]

#: The classes, by code (:func:`outcome_codes` returns indices into this tuple).
OUTCOME_CLASSES: tuple[str, ...] = (
    "upright", "offset_equilibrium", "spurious_equilibrium", "no_equilibrium", "diverged",
)
UPRIGHT, OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM, NO_EQUILIBRIUM, DIVERGED = range(len(OUTCOME_CLASSES))
#: Each class in a few words, for tables and legends.
OUTCOME_DESCRIPTIONS: dict[str, str] = {
    "upright": "balances at the upright",
    "offset_equilibrium": "balances at an offset equilibrium near the upright",
    "spurious_equilibrium": "rests at another equilibrium",
    "no_equilibrium": "still moving at the end",
    "diverged": "diverged",
}

#: A run is at rest when its velocities |x3|, |x4| [rad/s] and accelerations |ẋ3|, |ẋ4| [rad/s²]
#: at the end are all below this: moving slower, it would need more than 100 s to cross the
#: 0.1-wide upright ball, so the state is an equilibrium to the horizon's resolution.
REST_TOLERANCE = 1e-3
#: Largest distance [rad] of an equilibrium's configuration (x1, x2), angles wrapped, from the
#: upright for it to count as an offset of the upright rather than another equilibrium: half the
#: distance from the upright to the nearest other equilibrium of the quotient law designed on and
#: simulating Table I (1.81 rad: the unwrapped law one turn of x1 and two of x2 away from the
#: upright's sheet; the wrapped law has none nearer), so that an offset equilibrium is nearer the
#: upright than any of the nominal law's spurious ones. The upright stays an equilibrium of every
#: plant (u(0) = 0), but a model error can destabilise it, and stable equilibria appear instead:
#: at 0.30 rad (m1 or lc1 × 0.98), 0.38 rad (m2 × 0.99, at (−0.155, 0.349)) and 0.70 rad
#: (m2 × 0.98), offsets; larger errors put them farther (0.99 rad for m2 × 0.95), where "near the
#: upright" no longer describes them and they count as spurious (``tests/test_outcomes.py``
#: computes on which side of the radius each of these lies).
OFFSET_RADIUS = 0.9
#: Largest distance [rad, rad/s, Euclidean, angles wrapped] from the upright over the last half
#: of a run for its closed-loop linearisation at the upright to say whether it is still
#: approaching: the slow decay of the quotient law on Drake's damped acrobot stays within 0.44 of
#: the upright over the last half of 30 s from hanging, and the linear prediction from its final
#: state (0.21 away) gives the entry of a 100-s run to 0.2 s (``tests/test_outcomes.py``).
LINEAR_RADIUS = 0.6
#: Relative step of the central-difference Jacobian of the closed loop at the upright (accurate
#: to about 1e-6 relative, far finer than the decay rates it gives).
JACOBIAN_STEP = 1e-6
#: Longest time step [s] of the linear prediction for one run (:func:`approach_to_upright`): a
#: run's default log period, so the estimate resolves an entry as finely as a log does.
PREDICTION_STEP = 0.01
#: Factor [-] on the estimated entry time plus the hold when suggesting a run length that shows the
#: arrival: the prediction neglects terms of relative size r, the final distance, which moves the
#: entry by about r/ω (ω the slow mode's angular frequency; on Drake's damped plant 0.4 s, and
#: measured 0.2 s of 43 s, ``tests/test_outcomes.py``); 10 % more covers that for any entry later
#: than a few seconds.
ARRIVAL_MARGIN = 1.1
#: Longest sampling interval [s] of the linear prediction of :func:`linear_entry_times` (a batch of
#: final states; one run's uses :data:`PREDICTION_STEP`) (and at most
#: 1 / (LINEAR_PREDICTION_STEPS_PER_RATE · ρ(A)), ρ the spectral radius, so that the fastest
#: oscillation is sampled a few times per radian): an excursion above the ball between samples
#: shorter than this is missed.
LINEAR_PREDICTION_STEP = 0.05
LINEAR_PREDICTION_STEPS_PER_RATE = 4
#: The prediction gives up (NaN) beyond this many samples (1000 s at the longest interval): a
#: decay that slow is not "approaching" on any horizon a study runs.
LINEAR_PREDICTION_MAX_STEPS = 20_000
#: Samples propagated at once (Φ^1 … Φ^B from one state): the loop runs once per block.
_PREDICTION_BLOCK = 256


@dataclass(frozen=True)
class Approach:
    """Whether a run that is still moving is approaching the upright, from the closed loop's
    linearisation there (:func:`approach_to_upright`).

    Attributes
    ----------
    decaying : bool
        The upright is exponentially stable for this closed loop (slowest eigenvalue real part
        −σ < 0) and the run stayed within :data:`LINEAR_RADIUS` of it over its last half.
    decay_rate : float
        σ [1/s]: the slowest decay of the linearised closed loop at the upright.
    amplitude : float
        The run's largest distance to the upright over its last half [Euclidean, angles wrapped].
    estimated_entry_time : float
        When the linearised closed loop, started from the run's final state, enters ``ball`` for
        good [s] (:func:`linear_entry_times` after the end): a prediction, not a run. NaN when
        not decaying, inf when beyond the :data:`LINEAR_PREDICTION_MAX_STEPS` samples it covers.
    ball : float
        The upright ball the estimate refers to.
    """

    decaying: bool
    decay_rate: float
    amplitude: float
    estimated_entry_time: float
    ball: float

    def describe(self) -> str:
        """One clause, e.g. "still approaching the upright (…): inside the 0.1 ball from about t ≈ 43.5 s"."""
        if not self.decaying:
            if math.isfinite(self.decay_rate) and self.decay_rate <= 0:
                return "the upright is not exponentially stable for this closed loop"
            return f"not approaching the upright (up to {self.amplitude:.3g} from it over the last half)"
        when = (f"from about t ≈ {self.estimated_entry_time:.3g} s" if math.isfinite(self.estimated_entry_time)
                else f"only beyond the {LINEAR_PREDICTION_MAX_STEPS} steps of at most {PREDICTION_STEP:g} s the "
                     "prediction covers")
        return (f"still approaching the upright (within {self.amplitude:.3g} of it over the last half, slowest "
                f"closed-loop decay there e^(−{self.decay_rate:.3g} t)): by the linearisation at the upright, "
                f"inside the {self.ball:g} ball {when}")

    def duration_to_show_arrival(self, *, hold: float) -> float:
        """A run length [s, whole seconds] that would show the arrival: :data:`ARRIVAL_MARGIN` ×
        (estimated entry + ``hold``), rounded up; NaN when not decaying, inf when the entry is."""
        if not self.decaying:
            return float("nan")
        if not math.isfinite(self.estimated_entry_time):
            return math.inf
        return float(math.ceil(ARRIVAL_MARGIN * (self.estimated_entry_time + hold)))

    def as_dict(self) -> dict:
        return {"decaying": bool(self.decaying), "decay_rate_per_s": _finite_or_none(self.decay_rate),
                "amplitude": _finite_or_none(self.amplitude),
                "estimated_entry_time_s": _finite_or_none(self.estimated_entry_time), "ball": float(self.ball)}


@dataclass(frozen=True)
class Outcome:
    """The class of one run and what goes with it.

    ``offset`` (wrapped x1, x2 [rad]) and ``holding_torque`` [N·m] are set for the two equilibrium
    classes, ``approach`` for ``no_equilibrium`` when the run's log was given.
    """

    name: str
    final_state_wrapped: NDArray[np.float64]
    offset: tuple[float, float] | None = None
    holding_torque: float | None = None
    approach: Approach | None = None

    @property
    def description(self) -> str:
        return OUTCOME_DESCRIPTIONS[self.name]

    def cell(self) -> str:
        """The class with its figures in a few words, for a table cell (the same in every table):
        "upright", "spurious equilibrium at (x1, x2) = (3.14, 0.00) rad, held by u = 0 N·m",
        "still moving, approaching the upright: in the 0.1 ball by ≈ 43.5 s (estimated)", …"""
        if self.name in ("offset_equilibrium", "spurious_equilibrium"):
            kind = "offset" if self.name == "offset_equilibrium" else "spurious"
            return (f"{kind} equilibrium at (x1, x2) = ({self.offset[0]:.2f}, {self.offset[1]:.2f}) rad, "
                    f"held by u = {self.holding_torque:.3g} N·m")
        if self.name == "no_equilibrium":
            approach = self.approach
            if approach is not None and approach.decaying:
                return (f"still moving, approaching the upright: in the {approach.ball:g} ball by ≈ "
                        f"{approach.estimated_entry_time:.3g} s (estimated)")
            return "still moving, not approaching the upright"
        return self.name

    def describe(self) -> str:
        """The class with its figures in one phrase (for command-line output)."""
        x = self.final_state_wrapped
        if self.name == "upright":
            return "upright"
        if self.name in ("offset_equilibrium", "spurious_equilibrium"):
            where = "offset equilibrium" if self.name == "offset_equilibrium" else "spurious equilibrium"
            return (f"{where} at (x1, x2) = ({self.offset[0]:.3g}, {self.offset[1]:.3g}) rad, "
                    f"held by u = {self.holding_torque:.3g} N·m")
        if self.name == "diverged":
            return "diverged"
        text = f"no equilibrium: still moving at the end (x = ({', '.join(f'{value:.2g}' for value in x)}), wrapped)"
        return text if self.approach is None else f"{text}; {self.approach.describe()}"

    def as_dict(self) -> dict:
        return {
            "class": self.name,
            "final_state_wrapped": [float(value) for value in self.final_state_wrapped],
            "offset": None if self.offset is None else [float(value) for value in self.offset],
            "holding_torque": None if self.holding_torque is None else float(self.holding_torque),
            "approach": None if self.approach is None else self.approach.as_dict(),
        }


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def wrap_coordinates(states: ArrayLike, angles: tuple[bool, bool] = (True, True)) -> NDArray[np.float64]:
    """States (n, 4) with the coordinates that are angles (``angles``, for x1 and x2) wrapped to
    (−π, π]; lengths (a derivation file's cart position) and rates kept."""
    wrapped = np.array(states, dtype=float, copy=True).reshape(-1, 4)
    for index, angle in enumerate(angles):
        if angle:
            wrapped[:, index] = wrap_angle(wrapped[:, index])
    return wrapped


def outcome_codes(
    *, converged: ArrayLike, diverged: ArrayLike, final_states: ArrayLike, final_accelerations: ArrayLike,
    angles: tuple[bool, bool] = (True, True),
) -> NDArray[np.int8]:
    """The class code (index into :data:`OUTCOME_CLASSES`) of each of n runs.

    Parameters
    ----------
    converged, diverged : (n,) bool
        The run met the convergence criterion; it left the divergence bound or became non-finite.
    final_states : (n, 4)
        The last state, paper convention (angles wrapped here).
    final_accelerations : (n, 2)
        ẋ3, ẋ4 of the closed loop at the last state [rad/s²] (the torque that was applied there).
    angles : (bool, bool)
        Which of the two coordinates are angles (wrapped: :func:`wrap_coordinates`); the paper's both.
    """
    converged = np.asarray(converged, dtype=bool).reshape(-1)
    diverged = np.asarray(diverged, dtype=bool).reshape(-1)
    states = np.asarray(final_states, dtype=float).reshape(-1, 4)
    accelerations = np.asarray(final_accelerations, dtype=float).reshape(-1, 2)
    finite = np.all(np.isfinite(states), axis=1) & np.all(np.isfinite(accelerations), axis=1)
    wrapped = wrap_coordinates(np.where(finite[:, None], states, 0.0), angles)
    at_rest = finite & (np.max(np.abs(np.hstack([states[:, 2:], accelerations])), axis=1, initial=0.0) <= REST_TOLERANCE)
    near = np.linalg.norm(wrapped[:, :2], axis=1) <= OFFSET_RADIUS
    codes = np.full(len(states), NO_EQUILIBRIUM, np.int8)
    codes[at_rest & near] = OFFSET_EQUILIBRIUM
    codes[at_rest & ~near] = SPURIOUS_EQUILIBRIUM
    codes[diverged | ~finite] = DIVERGED
    codes[converged] = UPRIGHT
    return codes


def classify_outcome(
    *, converged: bool, diverged: bool, final_state: ArrayLike, final_acceleration: ArrayLike,
    final_torque: float, log: tuple[ArrayLike, ArrayLike] | None = None,
    upright_jacobian: ArrayLike | None = None, ball: float | None = None,
) -> Outcome:
    """The :class:`Outcome` of one run (rules of :func:`outcome_codes`).

    ``log`` = (t, x) of the run (x: (N, 4), paper convention) and ``upright_jacobian`` (the
    closed loop's ∂ẋ/∂x at the upright, :func:`upright_jacobian`) give a ``no_equilibrium`` run
    its :func:`approach_to_upright` against ``ball`` (then required: the radius of the criterion's
    upright ball, :data:`qtoolkit.sim.metrics.UPRIGHT_BALL` by default there).
    """
    state = np.asarray(final_state, dtype=float).reshape(4)
    code = int(outcome_codes(converged=[converged], diverged=[diverged], final_states=state[None, :],
                             final_accelerations=np.asarray(final_acceleration, dtype=float).reshape(1, 2))[0])
    name = OUTCOME_CLASSES[code]
    wrapped = wrap_paper_angles(state) if np.all(np.isfinite(state)) else state.copy()
    if code in (OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM):
        return Outcome(name, wrapped, offset=(float(wrapped[0]), float(wrapped[1])), holding_torque=float(final_torque))
    if code == NO_EQUILIBRIUM and log is not None and upright_jacobian is not None:
        if ball is None:
            raise ValueError("classify_outcome needs the upright ball's radius for the approach of a run still moving")
        return Outcome(name, wrapped, approach=approach_to_upright(*log, jacobian=upright_jacobian, ball=ball))
    return Outcome(name, wrapped)


def upright_jacobian(rate: Callable[[NDArray[np.float64]], NDArray[np.float64]]) -> NDArray[np.float64]:
    """∂ẋ/∂x of a closed loop at the upright x = 0 by central differences (:data:`JACOBIAN_STEP`);
    ``rate(x)`` is ẋ at a paper state x."""
    return central_difference_jacobian(rate, np.zeros(4), step=JACOBIAN_STEP, relative=True)


def linear_entry_times(jacobian: ArrayLike, deviations: ArrayLike, *, ball: float,
                       max_step: float = LINEAR_PREDICTION_STEP) -> tuple[float, NDArray[np.float64]]:
    """σ of the linear closed loop ẋ = A x and, per deviation x(0), when x stays inside ``ball``.

    Returns (σ, τ): σ = −max Re λ(A) [1/s]; τ (n,) the time [s] after which ‖e^{Aτ'} x(0)‖ ≤ ball
    for every τ' ≥ τ (0 when already so), sampled every min(``max_step``,
    1 / (:data:`LINEAR_PREDICTION_STEPS_PER_RATE` ρ(A))); NaN when A is not Hurwitz or the
    prediction would need more than :data:`LINEAR_PREDICTION_MAX_STEPS` samples.
    """
    from scipy.linalg import expm, solve_continuous_lyapunov

    matrix = np.asarray(jacobian, dtype=float).reshape(4, 4)
    states = np.asarray(deviations, dtype=float).reshape(-1, 4)
    times = np.full(len(states), np.nan)
    eigenvalues = np.linalg.eigvals(matrix)
    sigma = -float(np.max(eigenvalues.real))
    if not (sigma > 0) or len(states) == 0:
        return sigma, times
    # P from (A + σ/2 I)ᵀP + P(A + σ/2 I) = −I, so that V̇ = −‖x‖² − σV ≤ −σV: V(t) ≤ V(0) e^{−σt}
    # (the plain AᵀP + PA = −I decays only as e^{−t/λ_max(P)}, far slower for a slow mode).
    shifted = matrix + 0.5 * sigma * np.eye(4)
    lyapunov = solve_continuous_lyapunov(shifted.T, -np.eye(4))
    lyapunov = (lyapunov + lyapunov.T) / 2
    smallest = float(np.linalg.eigvalsh(lyapunov)[0])
    if not smallest > 0:  # Hurwitz to rounding only
        return sigma, times
    interval = min(max_step, 1.0 / (LINEAR_PREDICTION_STEPS_PER_RATE * float(np.max(np.abs(eigenvalues)))))
    # Below V = λ_min(P) ball², ‖x‖ ≤ ball for good; the bound on V gets there by:
    energy = np.einsum("ij,jk,ik->i", states, lyapunov, states)
    stop = np.log(np.maximum(energy / (smallest * ball**2), 1.0)) / sigma
    samples = np.ceil(stop / interval).astype(np.int64)
    reachable = samples <= LINEAR_PREDICTION_MAX_STEPS
    if not reachable.any():
        return sigma, times
    # Samples in blocks: Φ^1 … Φ^B at once (Φ = e^{A·interval}), then the block's last state starts the next.
    powers = [expm(matrix * interval)]
    for _ in range(_PREDICTION_BLOCK - 1):
        powers.append(powers[0] @ powers[-1])
    powers = np.array(powers)  # (B, 4, 4)
    state = states[reachable]
    last_outside = np.where(np.linalg.norm(state, axis=1) > ball, 0, -1)
    total = int(samples[reachable].max())
    for start in range(0, total, _PREDICTION_BLOCK):
        block = np.einsum("bij,nj->nbi", powers, state)  # (n, B, 4): samples start + 1 … start + B
        outside = np.linalg.norm(block, axis=2) > ball
        latest = _PREDICTION_BLOCK - 1 - np.argmax(outside[:, ::-1], axis=1)
        last_outside = np.where(outside.any(axis=1), start + 1 + latest, last_outside)
        state = block[:, -1]
    times[reachable] = np.where(last_outside >= 0, (last_outside + 1) * interval, 0.0)
    return sigma, times


def approach_to_upright(t: ArrayLike, x: ArrayLike, *, jacobian: ArrayLike, ball: float) -> Approach:
    """Whether a run still moving at its end is approaching the upright, and when it would arrive.

    Near the upright the closed loop is its linearisation ``jacobian``; when that is
    exponentially stable (σ = −max Re λ > 0) and the run stayed within :data:`LINEAR_RADIUS` over
    the last half of ``t``, the run is approaching, and the linearisation propagated from its
    final state (angles wrapped) says when it enters ``ball`` for good
    (:func:`linear_entry_times`); a final state already inside that stays inside entered when
    the log last came in. (An envelope e^{−σ t} from the run's peak distance instead ignores the
    faster modes and the phase of the slow one: on Drake's damped acrobot it is 5 s late where
    the prediction is within 0.2 s.)
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    x = np.asarray(x, dtype=float).reshape(-1, 4)
    matrix = np.asarray(jacobian, dtype=float).reshape(4, 4)
    if not np.all(np.isfinite(matrix)):
        return Approach(False, float("nan"), float("nan"), float("nan"), float(ball))
    rate = -float(np.max(np.linalg.eigvals(matrix).real))
    if len(t) == 0 or not np.all(np.isfinite(x)):
        return Approach(False, rate, float("nan"), float("nan"), float(ball))
    distance = np.linalg.norm(wrap_paper_angles(x), axis=1)
    last_half = t >= t[0] + 0.5 * (t[-1] - t[0])
    amplitude = float(distance[last_half].max())
    if not (rate > 0 and amplitude <= LINEAR_RADIUS):
        return Approach(False, rate, amplitude, float("nan"), float(ball))
    _sigma, delays = linear_entry_times(matrix, wrap_paper_angles(x[-1])[None, :], ball=ball, max_step=PREDICTION_STEP)
    delay = float(delays[0]) if np.isfinite(delays[0]) else math.inf
    if delay > 0:
        return Approach(True, rate, amplitude, float(t[-1] + delay), float(ball))
    outside = np.flatnonzero(distance > ball)
    entry = t[0] if len(outside) == 0 else t[min(outside[-1] + 1, len(t) - 1)]
    return Approach(True, rate, amplitude, float(entry), float(ball))

"""Can a controller leave the initial state? Found by computation, before each comparison run.

In exact arithmetic a closed loop cannot leave an equilibrium, nor an invariant set. Two such
obstacles occur in the comparison: the exact hanging state is an equilibrium of the Spong
closed loop (u = 0 there), and when the design model is the plant the set x2 = x4 = 0 (elbow
straight and at rest) is invariant under Spong's swing-up branch (its PD term and energy pumping
vanish there). In floating point a run still leaves an *unstable* one, on a path decided by
rounding; :func:`analyse_start` says how fast, and :func:`departure_time` when a logged run did.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.control.registry import closed_loop_field
from qtoolkit.core.conventions import as_paper_state, wrap_angle
from qtoolkit.core.jsonable import finite_or_none
from qtoolkit.core.numerics import central_difference_jacobian
from qtoolkit.core.params import AcrobotParams

__all__ = [
    "EQUILIBRIUM_TOLERANCE", "ESCAPE_SIZE", "JACOBIAN_STEP", "ROUNDING_SIZE", "START_NEIGHBOURHOOD",
    "START_SAMPLES", "START_SAMPLE_SEED", "StartAnalysis", "analyse_start", "departure_time"
]

#: ‖ẋ(x0)‖ below which x0 counts as an equilibrium of the closed loop [rad/s, rad/s²]. The terms
#: that cancel at an equilibrium are O(g c4) ≈ 10–50, so rounding leaves ~1e-14; 1e-9 is far
#: above rounding and far below any motion that a 30 s run would show.
EQUILIBRIUM_TOLERANCE = 1e-9
#: Relative size of a rounding perturbation [dimensionless, of the state], for the time an
#: unstable invariant set takes to let it grow to :data:`ESCAPE_SIZE`.
ROUNDING_SIZE = 1e-16
#: Distance from the equilibrium or the invariant set [rad, rad/s] at which a run counts as
#: having left it: large against rounding, small against the swing.
ESCAPE_SIZE = 0.1
#: Seed of the points at which the invariance of x2 = x4 = 0 is sampled; fixed so that the
#: verdict is the same on every run (any seed would do: the set is invariant or it is not).
START_SAMPLE_SEED = 20240607
#: Half-width [rad, rad/s] of the box of x1, x3 around x0 in which invariance is sampled: the
#: neighbourhood a run that has not left the set explores first.
START_NEIGHBOURHOOD = 0.5
#: How many points of that box are sampled.
START_SAMPLES = 32
#: Central-difference step [rad, rad/s] of the linearisation about x0: truncation O(step²)
#: ≈ 1e-12 and rounding O(1e-16/step) ≈ 1e-10, both far below the growth rates (~1e2 1/s).
JACOBIAN_STEP = 1e-6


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
        perturbation needs to grow to :data:`ESCAPE_SIZE` when the set is invariant and unstable.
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
        measured = ("torque", "rate_norm", "transverse_growth_rate", "escape_time")
        return {name: finite_or_none(value) if name in measured else value
                for name, value in asdict(self).items()}


def analyse_start(controller, plant_params: AcrobotParams, x0_paper: ArrayLike, *,
                  torque_limit: float | None = None, seed: int = START_SAMPLE_SEED,
                  neighbourhood: float = START_NEIGHBOURHOOD, samples: int = START_SAMPLES,
                  step: float = JACOBIAN_STEP) -> StartAnalysis:
    """Can ``controller`` move the plant away from ``x0_paper``? Computed on the derived model.

    1. u(x0) finite? (else the law is undefined there);
    2. ‖ẋ(x0)‖ ≤ :data:`EQUILIBRIUM_TOLERANCE`? (an equilibrium of the closed loop);
    3. if x2 = x4 = 0 at x0: is ẍ2 = 0 on the set {x2 = x4 = 0} at ``samples`` seeded points with
       x1, x3 within ±``neighbourhood`` of x0's? Then the set is invariant there (the elbow stays
       straight and at rest), and the transverse eigenvalues of ∂(ẋ2, ẋ4)/∂(x2, x4) (central
       differences with ``step``) say how fast rounding errors leave it.

    Parameters
    ----------
    controller : ControllerSpec
        Its ``torque_paper`` is evaluated (with ``torque_limit`` applied).
    plant_params : AcrobotParams
        The simulated plant (its derived model, damping included).
    """
    x0 = as_paper_state(x0_paper, name="initial state")
    field = closed_loop_field(controller, plant_params, torque_limit=torque_limit)
    torque = float(np.clip(controller.torque_paper(x0), -np.inf if torque_limit is None else -torque_limit,
                           np.inf if torque_limit is None else torque_limit))
    if not math.isfinite(torque):
        return StartAnalysis(torque, math.nan, False, False, None, None, None, False,
                             f"the law is undefined at x0 (u = {torque}): the controller cannot start")
    rate_norm = float(np.linalg.norm(field(x0)))
    equilibrium = rate_norm <= EQUILIBRIUM_TOLERANCE
    on_set = bool(x0[1] == 0.0 and x0[3] == 0.0)
    invariant = growth = escape = None
    if on_set:
        rng = np.random.default_rng(seed)
        points = np.zeros((samples, 4))
        points[:, 0] = x0[0] + rng.uniform(-neighbourhood, neighbourhood, samples)
        points[:, 2] = x0[2] + rng.uniform(-neighbourhood, neighbourhood, samples)
        elbow_accelerations = field(np.vstack([x0, points]))[:, 3]
        invariant = bool(np.all(np.abs(elbow_accelerations) <= EQUILIBRIUM_TOLERANCE))
    if equilibrium or invariant:
        # Linearise about x0: all four directions at an equilibrium, the two transverse to
        # {x2 = x4 = 0} on that invariant set.
        components = [0, 1, 2, 3] if equilibrium else [1, 3]
        jacobian = central_difference_jacobian(_restricted(field, x0, components), x0[components], step=step)
        growth = float(np.max(np.linalg.eigvals(jacobian).real))
        if growth > 0:
            escape = math.log(ESCAPE_SIZE / ROUNDING_SIZE) / growth
    can_start = not equilibrium and not bool(invariant)
    verdict = _start_verdict(torque, rate_norm, equilibrium, on_set, invariant, growth, escape)
    return StartAnalysis(torque, rate_norm, equilibrium, on_set, invariant, growth, escape, can_start, verdict)


def _restricted(field, x0: NDArray[np.float64], components: list[int]):
    """ẋ_i for i in ``components`` as a function of x_j for j in ``components``, the rest at x0."""
    # x0 + 0.0, as x0 + δ would be: the other components then carry the same bits (−0.0 → 0.0).
    base = x0 + 0.0

    def restricted(values: NDArray[np.float64]) -> NDArray[np.float64]:
        x = base.copy()
        x[components] = values
        return field(x)[components]

    return restricted


def _start_verdict(torque, rate_norm, equilibrium, on_set, invariant, growth, escape) -> str:
    if equilibrium:
        parts = [f"x0 is an equilibrium of the closed loop (u(x0) = {torque:.1e} N·m, "
                 f"‖ẋ(x0)‖ = {rate_norm:.1e}): in exact arithmetic the controller cannot start"]
        where = "the equilibrium"
    elif on_set and invariant:
        parts = [f"u(x0) = {torque:.4g} N·m, but the set x2 = x4 = 0 is invariant around x0 (ẍ2 = 0 on it: "
                 "the elbow never moves and the energy pumping ∝ x4 stays off), so in exact arithmetic the "
                 "controller cannot swing up from x0"]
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


def departure_time(run, start: StartAnalysis) -> float | None:
    """When a run that cannot start in exact arithmetic actually left, on its log (None: never,
    or the run can start). Distance from x0 (angles mod 2π) for an equilibrium; from the set
    x2 = x4 = 0 (x2 mod 2π) for the invariant set; the threshold is :data:`ESCAPE_SIZE`."""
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

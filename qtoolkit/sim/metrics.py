"""Summaries of closed-loop runs: converged or not (criterion stated), peaks, effort, wrap crossings.

All quantities are computed from the logged samples of a
:class:`qtoolkit.sim.simulation.ClosedLoopRun` (paper convention, angles unwrapped). Angles are
taken modulo 2π (wrapped to (−π, π]) wherever "upright" is judged, since x1 = 2π is the same
upright configuration as x1 = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.sim.outcomes import Outcome, classify_outcome

__all__ = [
    "UPRIGHT_BALL", "UPRIGHT_HOLD", "RunSummary", "convergence_criterion", "count_wrap_crossings",
    "inside_ball", "summarize_run", "wrap_sheet_index"
]

#: Radius of the upright ball of the convergence criterion, Euclidean over (x1, x2, x3, x4) with
#: the angles wrapped [rad, rad/s]: small against a swing (angles of order π, rates of order
#: 10 rad/s), so that a run that stays inside it is balancing at the upright, not passing by.
UPRIGHT_BALL = 0.1
#: How long a run must end inside :data:`UPRIGHT_BALL` to count as converged [s]: long enough
#: that a pass through the ball on a swing does not count.
UPRIGHT_HOLD = 2.0


@dataclass(frozen=True)
class RunSummary:
    """The figures of one run.

    Attributes
    ----------
    converged : bool
        The state, angles taken modulo 2π, stayed within ``ball`` (Euclidean norm of the four
        components) of the upright for the last ``hold`` seconds of the run, and the run
        finished (status ``"ok"``).
    criterion : str
        The criterion in words, with its numbers.
    final_state, final_state_wrapped : (4,)
        The last logged state, unwrapped and with angles wrapped to (−π, π].
    time_to_upright : float or None
        The earliest logged time after which the wrapped state stays inside the ball until the
        end; None unless converged.
    peak_abs_u, peak_abs_x3, peak_abs_x4 : float
        Largest magnitudes [N·m], [rad/s], [rad/s]: over every integrator step for a Drake run
        (:mod:`qtoolkit.sim.simulation` records them), over the samples otherwise.
    integral_u_squared : float
        ∫ u² dt by the trapezoid rule [N²·m²·s], over every integrator step for a Drake run, over
        the samples otherwise.
    wrap_crossings : int
        How many times x1 or x2 crosses an odd multiple of π (where the wrapped law jumps).
    outcome : Outcome
        How the run ended, one of :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES` (``upright``
        exactly when ``converged``), from the closed loop's ẋ at the last state (a Drake run
        records it; otherwise the last two samples' difference) and, for a Drake run still moving,
        its approach to the upright (the closed loop's linearisation there, propagated from the
        final state: :func:`qtoolkit.sim.outcomes.approach_to_upright`).
    """

    converged: bool
    criterion: str
    final_state: NDArray[np.float64]
    final_state_wrapped: NDArray[np.float64]
    time_to_upright: float | None
    peak_abs_u: float
    peak_abs_x3: float
    peak_abs_x4: float
    integral_u_squared: float
    wrap_crossings: int
    outcome: Outcome

    def as_dict(self) -> dict:
        """JSON-ready values."""
        return {
            "converged": bool(self.converged),
            "criterion": self.criterion,
            "final_state": [float(value) for value in self.final_state],
            "final_state_wrapped": [float(value) for value in self.final_state_wrapped],
            "time_to_upright": None if self.time_to_upright is None else float(self.time_to_upright),
            "peak_abs_u": float(self.peak_abs_u),
            "peak_abs_x3": float(self.peak_abs_x3),
            "peak_abs_x4": float(self.peak_abs_x4),
            "integral_u_squared": float(self.integral_u_squared),
            "wrap_crossings": int(self.wrap_crossings),
            "outcome": self.outcome.as_dict(),
        }


def convergence_criterion(*, ball: float, hold: float) -> str:
    """The convergence criterion in words."""
    return (f"converged: the state with x1, x2 taken modulo 2π (wrapped to (−π, π]) stays within "
            f"‖x‖₂ ≤ {ball:g} of the upright x = 0 for the last {hold:g} s of the run")


def wrap_sheet_index(angles: NDArray[np.float64]) -> NDArray[np.int64]:
    """n with angle ∈ ((2n − 1)π, (2n + 1)π]: the number of 2π turns the wrapping removes."""
    return -np.floor((np.pi - np.asarray(angles, dtype=float)) / (2.0 * np.pi)).astype(np.int64)


def count_wrap_crossings(x: NDArray[np.float64]) -> int:
    """Crossings of odd multiples of π by x1 or x2 between consecutive samples (shape (N, 4)).

    Each sample-to-sample change of the sheet index counts |Δn| crossings, so a sample interval
    in which an angle moves by more than 2π still counts every crossing.
    """
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return 0
    return int(np.abs(np.diff(wrap_sheet_index(x[:, :2]), axis=0)).sum())


def inside_ball(x: NDArray[np.float64], ball: float) -> NDArray[np.bool_]:
    """Whether each state, angles wrapped, is within ``ball`` of the upright."""
    return np.linalg.norm(wrap_paper_angles(np.asarray(x, dtype=float)), axis=-1) <= ball


def summarize_run(run, *, ball: float = UPRIGHT_BALL, hold: float = UPRIGHT_HOLD) -> RunSummary:
    """Summarise a :class:`qtoolkit.sim.simulation.ClosedLoopRun` (criterion: :func:`convergence_criterion`).

    Parameters
    ----------
    run : ClosedLoopRun
    ball : float
        Radius of the upright ball, Euclidean norm over (x1, x2, x3, x4) in rad and rad/s.
    hold : float
        How long the run must end inside the ball [s].
    """
    if not (np.isfinite(ball) and ball > 0):
        raise InputError(f"ball must be positive, got {ball!r}")
    if not (np.isfinite(hold) and hold >= 0):
        raise InputError(f"hold must be non-negative, got {hold!r}")
    t = np.asarray(run.t, dtype=float)
    x = np.asarray(run.x, dtype=float)
    u = np.asarray(run.u, dtype=float)
    if len(t) == 0:
        raise InputError("the run has no samples")
    finite = np.all(np.isfinite(x), axis=1)
    inside = inside_ball(np.where(finite[:, None], x, np.inf), ball) & finite
    # The last index from which every later sample is inside: the start of the final inside run.
    outside = np.flatnonzero(~inside)
    entry = 0 if len(outside) == 0 else outside[-1] + 1
    stays = entry < len(t) and (t[-1] - t[entry]) >= hold
    converged = bool(run.status == "ok" and stays)
    finite_u = u[np.isfinite(u)]
    peaks = {
        "peak_abs_u": float(np.max(np.abs(finite_u))) if len(finite_u) else float("nan"),
        "peak_abs_x3": float(np.nanmax(np.abs(x[:, 2]))),
        "peak_abs_x4": float(np.nanmax(np.abs(x[:, 3]))),
        "integral_u_squared": float(np.trapezoid(np.where(np.isfinite(u), u, 0.0) ** 2, t)) if len(t) > 1 else 0.0,
    }
    stepped = (getattr(run, "extras", None) or {}).get("step_figures")
    if stepped and stepped.get("steps", 0) > 0:
        # A Drake run's figures over every integrator step (qtoolkit.sim.simulation): a spike
        # shorter than the log period is in them. The log's own samples are taken too, so a peak
        # is never below a logged value.
        peaks = {name: max(value, float(stepped[name])) if name != "integral_u_squared" else float(stepped[name])
                 for name, value in peaks.items()}
    extras = getattr(run, "extras", None) or {}
    final_rate = extras.get("final_rate")
    if final_rate is not None:
        final_acceleration = np.asarray(final_rate, dtype=float)[2:]
    elif len(t) >= 2 and t[-1] > t[-2]:
        final_acceleration = (x[-1, 2:] - x[-2, 2:]) / (t[-1] - t[-2])
    else:
        final_acceleration = np.full(2, np.nan)
    outcome = classify_outcome(
        converged=converged, diverged=run.status == "diverged", final_state=x[-1], final_acceleration=final_acceleration,
        final_torque=float(u[-1]) if len(u) else float("nan"), log=(t[finite], x[finite]),
        upright_jacobian=extras.get("upright_jacobian"), ball=ball,
    )
    return RunSummary(
        converged=converged,
        criterion=convergence_criterion(ball=ball, hold=hold),
        final_state=x[-1].copy(),
        final_state_wrapped=wrap_paper_angles(x[-1]),
        time_to_upright=float(t[entry]) if converged else None,
        **peaks,
        wrap_crossings=count_wrap_crossings(x[finite]),
        outcome=outcome,
    )

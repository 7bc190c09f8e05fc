"""The same closed loop integrated independently of Drake, and the comparison of the two.

:func:`integrate_reference` integrates ẋ = f(x) + g(x) sat(u(x)) with scipy's ``solve_ivp``
(DOP853, rtol = atol = 1e-10 by default) on the toolkit's own derived model
(:mod:`qtoolkit.model.derivation`, the equations :class:`qtoolkit.model.dynamics.AcrobotModel` compiles) and
the controller's numpy law (``torque_paper``, or its ``scalar_torque_paper`` fast path when the
controller has one). Nothing of Drake's enters: not the plant, not the diagram's state
conversion, not its integrator.

:func:`cross_validate` then compares a Drake run with the reference run. Swing-up phases are
chaotic (tiny differences grow exponentially until the arm settles), so the comparison is:
the same outcome (converged or not, by :func:`qtoolkit.sim.metrics.summarize_run`), and final states
close (angles compared modulo 2π), with the largest deviation over time reported alongside.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core import notation
from qtoolkit.core.conventions import wrap_angle
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_plain
from qtoolkit.robots.registry import PlantSpec
from qtoolkit.sim.diagram import ControllerSpec
from qtoolkit.sim.metrics import UPRIGHT_BALL, UPRIGHT_HOLD, RunSummary, summarize_run
from qtoolkit.sim.simulation import (
    DEFAULT_LOG_PERIOD, DIVERGENCE_BOUND, MAX_DURATION, MAX_LOG_SAMPLES, ClosedLoopRun, check_initial_state,
)

__all__ = [
    "FINAL_STATE_TOLERANCE", "MAX_EVALUATIONS_PER_SECOND", "REFERENCE_METHOD", "REFERENCE_TOLERANCE",
    "SEPARATION_THRESHOLD", "CrossValidation", "cross_validate", "integrate_reference", "reference_for", "scalar_xdot"
]

#: The reference integrator: scipy's explicit 8th-order Runge–Kutta with error control, a
#: method unrelated to Drake's, so that agreement is evidence rather than a shared error.
REFERENCE_METHOD = "DOP853"
#: solve_ivp's rtol and atol [dimensionless, rad or rad/s]: a tenth of the accuracy the Drake runs
#: request by default (:data:`qtoolkit.sim.simulation.DEFAULT_ACCURACY`), so that the reference is
#: the more accurate of the two.
REFERENCE_TOLERANCE = 1e-10
#: Relative slack [dimensionless] on duration / period when counting log samples, so that a
#: duration that is a whole number of periods up to rounding gets its last sample.
_SAMPLE_COUNT_SLACK = 1e-9

#: Most evaluations of ẋ the reference may make per simulated second, the first second counted
#: whole [evaluations/s] (DOP853: 12 per step, 3 more on a step that holds a sample). The busiest
#: runs measured peak below 9e3 (the quotient law behind a 20 N·m limit, 30 s; a Spong swing-up:
#: 6e3); past this the closed loop is too stiff for an explicit method and the reference stops as
#: ``integrator_failed`` with what it has (~2–5 s of Python work per second of allowance here)
#: instead of running for days, like the Drake run
#: (:data:`qtoolkit.sim.simulation.MAX_STEPS_PER_SECOND`).
MAX_EVALUATIONS_PER_SECOND = 1e5

#: Final-state tolerance of :func:`cross_validate` [rad, rad/s], on the angle-wrapped difference.
#: Both integrators run at ≤ 1e-9 local accuracy; once a run has settled (or stopped at an
#: equilibrium) its final state is attracting, so the two finals agree far better than this.
#: A disagreement larger than 1e-4 means the runs went to different places.
FINAL_STATE_TOLERANCE = 1e-4

#: Deviation ‖x_drake − x_ref‖₂ [rad, rad/s mixed] at which two integrations of the same closed
#: loop count as having separated: a million times their local accuracy, so rounding and
#: truncation alone do not reach it until chaos amplifies them.
SEPARATION_THRESHOLD = 1e-3


@lru_cache(maxsize=None)
def _scalar_closed_loop_field():
    """ẋ(x, u; physical parameters) compiled for ``math`` (one state at a time).

    The same symbolic equations as :class:`qtoolkit.model.dynamics.AcrobotModel` (derive_physical,
    damping included), without the broadcasting overhead of ``AcrobotModel.xdot`` on a single
    state: it is what makes a tight DOP853 integration of a 30 s swing-up affordable.
    """
    symbolic = derivation.derive_physical()
    field = list(symbolic.f + symbolic.g * notation.u)
    arguments = (*notation.STATE, notation.u, *derivation.PHYSICAL_PARAMETERS)
    return compile_plain(arguments, field, backend="math", cse=True)


def scalar_xdot(params: AcrobotParams):
    """``xdot(x1, x2, x3, x4, u) -> list`` of the derived model for ``params`` (paper convention)."""
    field = _scalar_closed_loop_field()
    values = tuple(getattr(params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS)

    def xdot(x1: float, x2: float, x3: float, x4: float, u: float) -> list[float]:
        return field(x1, x2, x3, x4, u, *values)

    return xdot


def integrate_reference(
    *, params: AcrobotParams, controller: ControllerSpec, x0_paper: ArrayLike, duration: float,
    sample_times: ArrayLike | None = None, log_period: float = DEFAULT_LOG_PERIOD,
    torque_limit: float | None = None, method: str = REFERENCE_METHOD, rtol: float = REFERENCE_TOLERANCE,
    atol: float = REFERENCE_TOLERANCE, divergence_bound: float = DIVERGENCE_BOUND, plant_name: str = "",
    max_evaluations_per_second: float = MAX_EVALUATIONS_PER_SECOND,
) -> ClosedLoopRun:
    """Integrate the closed loop with ``solve_ivp`` on the derived model of ``params``.

    Parameters
    ----------
    params : AcrobotParams
        The simulated plant (damping included).
    controller : ControllerSpec
        Its ``torque_paper`` (or ``scalar_torque_paper``) law; ``torque_limit`` clips it.
    x0_paper, duration : the initial paper state and the horizon [s]
    sample_times : array, optional
        Where to report the state (dense output); default every ``log_period`` and the end.
    method, rtol, atol : solve_ivp's
    divergence_bound : float
        A terminal event stops the integration when any |x_i| reaches it (status "diverged");
        an initial state beyond it is refused.
    max_evaluations_per_second : float
        A terminal event stops the integration (status "integrator_failed") once ẋ has been
        evaluated more often than this per simulated second, the first second counted whole
        (:data:`MAX_EVALUATIONS_PER_SECOND`).

    Returns
    -------
    ClosedLoopRun
        with ``extras["simulator"] = "scipy"`` and the evaluation count.
    """
    from scipy.integrate import solve_ivp

    x0 = check_initial_state(x0_paper, divergence_bound=divergence_bound)
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be positive and finite, got {duration!r} s")
    if duration > MAX_DURATION:
        raise InputError(f"duration {duration:g} s is longer than the limit of {MAX_DURATION:g} s for one run")
    xdot = scalar_xdot(params)
    law = getattr(controller, "scalar_torque_paper", None) or (
        lambda x1, x2, x3, x4: float(controller.torque_paper(np.array([x1, x2, x3, x4])))
    )
    limit = None if torque_limit is None else float(torque_limit)

    def torque(x1: float, x2: float, x3: float, x4: float) -> float:
        value = law(x1, x2, x3, x4)
        return value if limit is None else min(max(value, -limit), limit)

    evaluations = 0
    too_stiff: list[float] = []  # the time at which the evaluation allowance ran out

    def rhs(_time: float, x: NDArray[np.float64]) -> list[float]:
        nonlocal evaluations
        evaluations += 1
        # Python floats, not numpy scalars: the math-module law and model run 3-6x faster on them
        # (measured: the quotient law 23 -> 7.7 us, Spong 33 -> 5.9 us, the model 10 -> 4.1 us).
        x1, x2, x3, x4 = x.tolist()
        return xdot(x1, x2, x3, x4, torque(x1, x2, x3, x4))

    def escaped(_time: float, x: NDArray[np.float64]) -> float:
        return divergence_bound - float(np.max(np.abs(x)))

    last_step: list = [0.0, x0]  # the last accepted step's (t, x): where a failed integration stopped

    def over_allowance(time_: float, x: NDArray[np.float64]) -> float:
        # solve_ivp calls this at the end of every accepted step: positive while the evaluations
        # are within the allowance; once they are not, it changes sign at that step's end, which
        # is where the terminal event then stops the integration (the root search on the step
        # sees stop − t, positive before it and zero at it).
        last_step[:] = time_, np.array(x, dtype=float)
        if not too_stiff and evaluations > max_evaluations_per_second * max(time_, 1.0):
            too_stiff.append(time_)
        return 1.0 if not too_stiff else too_stiff[0] - time_

    escaped.terminal = True
    over_allowance.terminal = True
    if sample_times is None:
        count = int(math.floor(duration / log_period + _SAMPLE_COUNT_SLACK))
        if count > MAX_LOG_SAMPLES:
            raise InputError(f"a {duration:g} s run sampled every {log_period:g} s needs {count:.3g} samples, "
                             f"more than the limit of {MAX_LOG_SAMPLES:.3g}")
        sample_times = np.append(np.arange(count + 1) * log_period, duration)
        sample_times = np.unique(sample_times[sample_times <= duration])
    sample_times = np.asarray(sample_times, dtype=float)
    if sample_times.size > MAX_LOG_SAMPLES:
        raise InputError(f"{sample_times.size:.3g} sample times requested, more than the limit of {MAX_LOG_SAMPLES:.3g}")
    started = time.perf_counter()
    status, message = "ok", ""
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        try:
            # The states at the samples only (t_eval), not a dense output of every step: DOP853's
            # interpolant costs 3 more evaluations of ẋ on each step it is built for, and most steps
            # hold no sample (a step of a swing-up is ~2 ms, the samples 10 ms apart).
            solution = solve_ivp(
                rhs, (0.0, duration), x0, method=method, rtol=rtol, atol=atol, t_eval=sample_times,
                events=(escaped, over_allowance),
            )
        except (FloatingPointError, ZeroDivisionError, OverflowError, ValueError) as error:
            solution = None
            status, message = "integrator_failed", f"integrator failed: solve_ivp raised {type(error).__name__}: {error}"
    wall_time = time.perf_counter() - started
    if solution is None:
        t, x = np.array([0.0]), x0[None, :]
    else:
        stopped = [(float(times[0]), states[0]) for times, states in zip(solution.t_events, solution.y_events)
                   if len(times)]
        end = stopped[0][0] if stopped else (float(duration) if solution.status == 0 else last_step[0])
        if solution.status == 1 and len(solution.t_events[0]):
            status, message = "diverged", f"diverged: the state reached |x_i| = {divergence_bound:g} at t = {end:.6g} s"
        elif solution.status == 1:
            status, message = "integrator_failed", (
                f"integrator failed: the closed loop is too stiff for {method}: {evaluations} evaluations by "
                f"t = {end:.6g} s, more than {max_evaluations_per_second:g} per simulated second (the first second "
                "counted whole)")
        elif solution.status < 0:
            status, message = "integrator_failed", f"integrator failed: solve_ivp stopped at t = {end:.6g} s: {solution.message}"
        t, x = np.asarray(solution.t, dtype=float), np.asarray(solution.y, dtype=float).T
        if len(t) == 0 or t[-1] < end:  # the stop, between samples: an event's state, or the last step's
            t = np.append(t, end)
            x = np.vstack([x, stopped[0][1] if stopped else last_step[1]])
    u = np.array([torque(*state) for state in x.tolist()])
    return ClosedLoopRun(
        t=t, x=x, u=u, controller=controller.name, plant=plant_name,
        integrator=f"scipy solve_ivp {method} (rtol {rtol:g}, atol {atol:g})", torque_limit=limit,
        status=status, message=message, extras={
            **dict(getattr(controller, "extras", {}) or {}),
            "simulator": "scipy",
            "derivative_evaluations": int(solution.nfev) if solution is not None else 0,
            "wall_time_s": wall_time,
        },
    )


def reference_for(run: ClosedLoopRun, *, plant: PlantSpec, controller: ControllerSpec, **options) -> ClosedLoopRun:
    """The reference integration of the same plant, controller, initial state, horizon and limit.

    ``plant.params`` must be known (AcrobotPlant specs always have it; URDF specs carry the
    parameters identified from the plant). The requested horizon is the Drake run's
    ``extras["requested_duration"]`` when present (a diverged Drake run stops early), else its
    last time; the samples are the Drake run's times.
    """
    if plant.params is None:
        raise InputError(f"plant {plant.name!r} has no parameters for the reference integration")
    duration = float(run.extras.get("requested_duration", run.t[-1]))
    samples = np.asarray(run.t, dtype=float)
    if run.status == "ok":
        sample_times = samples
    else:
        # Sample past the Drake run's stop, on its log period (not the spacing of its samples: a
        # run that stopped at once has two samples nanoseconds apart), so that both stories are
        # complete.
        period = float(run.extras.get("log_period", DEFAULT_LOG_PERIOD))
        if (duration - samples[-1]) / period > MAX_LOG_SAMPLES:
            raise InputError(f"sampling the reference every {period:g} s up to {duration:g} s needs more than "
                             f"{MAX_LOG_SAMPLES:.3g} samples")
        sample_times = np.unique(np.concatenate([samples, np.arange(samples[-1], duration, period), [duration]]))
    return integrate_reference(
        params=plant.params, controller=controller, x0_paper=run.x[0], duration=duration,
        sample_times=sample_times, torque_limit=run.torque_limit, plant_name=plant.name, **options,
    )


@dataclass(frozen=True)
class CrossValidation:
    """Drake run vs reference run.

    Attributes
    ----------
    agree : bool
        ``same_outcome and final_state_difference <= tolerance`` (and the same status).
    same_outcome : bool
        Both converged, or neither did (criterion of :func:`qtoolkit.sim.metrics.summarize_run`).
    same_status : bool
        The same run status ("ok", "diverged", ...).
    final_state_difference : float
        ‖x_drake(T) − x_ref(T)‖₂ at the common final time, angle differences wrapped to (−π, π].
    tolerance : float
        The final-state tolerance used (:data:`FINAL_STATE_TOLERANCE` by default).
    max_deviation : float
        max over the common sample times of ‖x_drake − x_ref‖₂ (angles unwrapped).
    separation_time : float or None
        The first common sample time at which that deviation exceeds :data:`SEPARATION_THRESHOLD`
        (None: never), a measure of how long the two integrations follow the same path before
        chaos separates them.
    drake, reference : RunSummary
    explanation : str
    """

    agree: bool
    same_outcome: bool
    same_status: bool
    final_state_difference: float
    tolerance: float
    max_deviation: float
    separation_time: float | None
    drake: RunSummary
    reference: RunSummary
    explanation: str

    def as_dict(self) -> dict:
        """JSON-ready values (without the two summaries)."""
        return {
            "agree": bool(self.agree),
            "same_outcome": bool(self.same_outcome),
            "same_status": bool(self.same_status),
            "final_state_difference": float(self.final_state_difference),
            "tolerance": float(self.tolerance),
            "max_deviation": float(self.max_deviation),
            "separation_time": None if self.separation_time is None else float(self.separation_time),
            "reference_converged": bool(self.reference.converged),
            "explanation": self.explanation,
        }


def cross_validate(
    run: ClosedLoopRun, reference: ClosedLoopRun, *, tolerance: float = FINAL_STATE_TOLERANCE,
    ball: float = UPRIGHT_BALL, hold: float = UPRIGHT_HOLD,
) -> CrossValidation:
    """Compare a Drake run with the reference integration of the same closed loop."""
    drake_summary = summarize_run(run, ball=ball, hold=hold)
    reference_summary = summarize_run(reference, ball=ball, hold=hold)
    common_end = min(float(run.t[-1]), float(reference.t[-1]))
    times = np.asarray(run.t, dtype=float)
    times = times[times <= common_end]
    drake_x = _interpolate(run, times)
    reference_x = _interpolate(reference, times)
    deviation = np.linalg.norm(drake_x - reference_x, axis=1)
    finite = np.isfinite(deviation)
    max_deviation = float(np.max(deviation[finite])) if finite.any() else float("nan")
    separated = np.flatnonzero(deviation > SEPARATION_THRESHOLD)
    separation_time = float(times[separated[0]]) if len(separated) else None
    final_difference = drake_x[-1] - reference_x[-1]
    final_difference[:2] = wrap_angle(final_difference[:2])
    final_norm = float(np.linalg.norm(final_difference))
    same_outcome = drake_summary.converged == reference_summary.converged
    same_status = run.status == reference.status
    agree = bool(same_outcome and same_status and final_norm <= tolerance)
    explanation = (
        f"{'agree' if agree else 'DISAGREE'}: outcome {'same' if same_outcome else 'different'} "
        f"(Drake {'converged' if drake_summary.converged else 'not converged'}, reference "
        f"{'converged' if reference_summary.converged else 'not converged'}), final states "
        f"{final_norm:.2e} apart at t = {common_end:g} s (tolerance {tolerance:g}, angles mod 2π); "
        f"largest deviation along the way {max_deviation:.2e}"
        + (f", paths separate by > {SEPARATION_THRESHOLD:g} at t = {separation_time:g} s" if separation_time is not None else "")
    )
    return CrossValidation(
        agree=agree, same_outcome=same_outcome, same_status=same_status, final_state_difference=final_norm,
        tolerance=tolerance, max_deviation=max_deviation, separation_time=separation_time,
        drake=drake_summary, reference=reference_summary, explanation=explanation,
    )


def _interpolate(run: ClosedLoopRun, times: NDArray[np.float64]) -> NDArray[np.float64]:
    """The run's states at ``times`` (exact where the samples coincide, linear otherwise)."""
    t = np.asarray(run.t, dtype=float)
    x = np.asarray(run.x, dtype=float)
    return np.column_stack([np.interp(times, t, x[:, column]) for column in range(4)])

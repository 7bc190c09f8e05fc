"""One closed-loop run with Drake's ``Simulator``: how it is integrated, and what it returns.

:func:`simulate_closed_loop` builds the diagram of :mod:`qtoolkit.sim.diagram`, integrates it
from a paper state and returns a :class:`ClosedLoopRun` in the paper's convention with angles
*not* wrapped; :mod:`qtoolkit.sim.metrics` summarises it and :mod:`qtoolkit.sim.reference`
integrates it again independently.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import as_paper_state, drake_theta_to_paper
from qtoolkit.core.errors import InputError
from qtoolkit.robots.registry import PlantSpec
from qtoolkit.sim.diagram import ClosedLoopDiagram, ControllerSpec, build_closed_loop_diagram

__all__ = [
    "DEFAULT_ACCURACY", "DEFAULT_INTEGRATOR", "DEFAULT_LOG_PERIOD", "DEFAULT_MAX_STEP", "DIVERGENCE_BOUND",
    "MAX_DURATION", "MAX_LOG_SAMPLES", "MAX_STEPS_PER_SECOND", "ClosedLoopRun", "check_initial_state",
    "check_integrator", "check_run_size", "describe_integrator", "integration_schemes", "simulate_closed_loop",
    "step_allowance"
]

#: The integrator of every run unless asked otherwise: Drake's error-controlled third-order
#: Runge–Kutta, at a target accuracy (Drake's dimensionless per-step error measure) far below
#: what the metrics resolve, with steps of at most the log period [s].
DEFAULT_INTEGRATOR = "runge_kutta3"
DEFAULT_ACCURACY = 1e-9
DEFAULT_MAX_STEP = 0.01
#: Logging period [s] of the state and the applied torque.
DEFAULT_LOG_PERIOD = 0.01
#: A run stops as diverged when any state component's magnitude (rad, rad/s) exceeds this: no
#: swing-up of a two-link arm comes near it, an unstable integration passes it within steps.
DIVERGENCE_BOUND = 1e4
#: Longest horizon of one run [s]. The paper's runs are 30 s, and ``qtoolkit check`` allows a
#: ``reaches`` claim at most 1000 s; at the default 10 ms log period this is 1e5 samples. The
#: work is bounded by :data:`MAX_STEPS_PER_SECOND`; in practice a Spong swing-up averages 1.5e4
#: steps per simulated second (RK3 at 1e-9) and the quotient law behind a 20 N·m limit 3e4, so
#: 1000 s is 1.5e7–3e7 steps, 10–30 minutes here. Longer horizons are the batch simulator's job.
MAX_DURATION = 1000.0
#: Most integrator steps a run may take per simulated second, the first second counted whole
#: [steps/s]: an average step of 5 µs. The busiest runs measured (error-controlled RK3 at 1e-9,
#: 30 s) peak at 3.7e4 (the paper's stabilisation from an arbitrary state) and 4.4e4 (the same
#: behind a 20 N·m limit); the comparison's RK5 runs at 3e3. A closed loop that needs more is too
#: stiff for an explicit integrator (the gains 100,10,10,10 from hanging took 4e7 steps per
#: simulated second, 2 minutes for 0.05 s) and is stopped as ``integrator_failed`` with its
#: partial log, after ~2e5 steps (15–30 s here), instead of running for days. The same limit
#: refuses up front a --max-step (or log period) that alone would need more.
MAX_STEPS_PER_SECOND = 2e5
#: Most logged samples of one run [samples]: each costs ~60 B in Drake's loggers and a few
#: copies of that in the run, its reference and the summaries, so 1e6 samples stay below
#: ~0.5 GB. The defaults log 1e5 samples at :data:`MAX_DURATION`.
MAX_LOG_SAMPLES = 1_000_000


@dataclass
class ClosedLoopRun:
    """One closed-loop trajectory, logged every ``log_period`` (plus the final state).

    Attributes
    ----------
    t : (N,) [s]
    x : (N, 4) paper convention, angles NOT wrapped
    u : (N,) torque applied to the plant (after any saturation) [N·m], paper sign
    controller, plant : names
    integrator : e.g. ``"runge_kutta3 (error-controlled, accuracy 1e-09, max step 0.01 s)"``
    torque_limit : float or None [N·m]
    status : ``"ok"`` | ``"diverged"`` | ``"integrator_failed"``
    message : empty when ok
    extras : controller-specific facts (angle treatment, gains) and integrator statistics
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    controller: str
    plant: str
    integrator: str
    torque_limit: float | None
    status: str
    message: str
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Simulated time actually covered [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


@lru_cache(maxsize=1)
def integration_schemes() -> tuple[str, ...]:
    """Drake's integration scheme names (``GetIntegrationSchemes``)."""
    from pydrake.systems.analysis import GetIntegrationSchemes

    return tuple(GetIntegrationSchemes())


def check_integrator(name: str) -> str:
    """A Drake integration scheme name, or an InputError listing the valid ones."""
    if name not in integration_schemes():
        raise InputError(f"unknown integrator {name!r}; expected one of {', '.join(integration_schemes())}")
    return name


def _positive(value: float, name: str, unit: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number) or number <= 0.0:
        raise InputError(f"{name} must be positive and finite, got {value!r} {unit}".rstrip())
    return number


def check_initial_state(x0_paper: ArrayLike, *, divergence_bound: float = DIVERGENCE_BOUND,
                        name: str = "initial state") -> NDArray[np.float64]:
    """A finite 4-vector whose components are within the divergence bound, or an InputError.

    A run stops as diverged as soon as a state component's magnitude exceeds ``divergence_bound``,
    so a start beyond it would be "diverged" before its first step; worse, the law evaluated at
    such a state overflows or asks the integrator for ever smaller steps. Refused instead.
    """
    x0 = as_paper_state(x0_paper, name=name)
    if x0.shape != (4,):
        raise InputError(f"{name} must have 4 components, got shape {x0.shape}")
    largest = int(np.argmax(np.abs(x0)))
    if abs(x0[largest]) > divergence_bound:
        unit = "rad" if largest < 2 else "rad/s"
        raise InputError(
            f"{name} x{largest + 1} = {x0[largest]:g} {unit} is beyond the divergence bound ±{divergence_bound:g} "
            "(rad, rad/s) at which a run stops as diverged"
        )
    return x0


def step_allowance(simulated_time: float, max_steps_per_second: float) -> float:
    """Integrator steps a run may have taken by ``simulated_time`` [s]: the rate times at least 1 s."""
    return max_steps_per_second * max(simulated_time, 1.0)


def check_run_size(*, duration: float, max_step: float, log_period: float = DEFAULT_LOG_PERIOD,
                   max_steps_per_second: float = MAX_STEPS_PER_SECOND, max_duration: float = MAX_DURATION) -> int:
    """Estimate a run's work before it starts and refuse it past the limits (one-line InputError).

    Drake's simulator steps at most ``max_step`` and stops at every log sample, so a run takes at
    least duration / min(max_step, log_period) steps whatever the closed loop; it is refused when
    that alone exceeds :func:`step_allowance`, when the horizon exceeds ``max_duration``
    (:data:`MAX_DURATION`) or when the log would exceed :data:`MAX_LOG_SAMPLES`. Returns the
    minimum step count.
    """
    least = duration / min(max_step, log_period)  # a float: it may be huge (or inf) before the refusal
    if duration > max_duration:
        raise InputError(f"duration {duration:g} s is longer than the limit of {max_duration:g} s for one run "
                         f"(it would take at least {least:.3g} integrator steps)")
    minimum_steps = math.ceil(least)
    samples = math.floor(duration / log_period) + 2
    if samples > MAX_LOG_SAMPLES:
        raise InputError(f"a {duration:g} s run logged every {log_period:g} s needs {samples:.3g} samples, "
                         f"more than the limit of {MAX_LOG_SAMPLES:.3g}")
    allowed = step_allowance(duration, max_steps_per_second)
    if minimum_steps > allowed:
        raise InputError(
            f"a {duration:g} s run with steps of at most {min(max_step, log_period):g} s needs at least "
            f"{minimum_steps:.3g} integrator steps, more than the limit of {allowed:.3g} "
            f"({max_steps_per_second:g} per simulated second)"
        )
    return minimum_steps


def describe_integrator(integrator) -> str:
    """How a Drake integrator is configured, in words."""
    if integrator.get_fixed_step_mode():
        return f"fixed step {integrator.get_maximum_step_size():g} s"
    return (f"error-controlled, accuracy {integrator.get_target_accuracy():g}, "
            f"max step {integrator.get_maximum_step_size():g} s")


def simulate_closed_loop(
    *, plant: PlantSpec, controller: ControllerSpec, x0_paper: ArrayLike, duration: float,
    integrator: str = DEFAULT_INTEGRATOR, accuracy: float = DEFAULT_ACCURACY,
    max_step: float = DEFAULT_MAX_STEP, torque_limit: float | None = None,
    log_period: float = DEFAULT_LOG_PERIOD, divergence_bound: float = DIVERGENCE_BOUND,
    max_steps_per_second: float = MAX_STEPS_PER_SECOND, max_duration: float = MAX_DURATION,
) -> ClosedLoopRun:
    """Simulate the closed loop with Drake's ``Simulator`` from a paper state.

    Parameters
    ----------
    plant, controller : PlantSpec, ControllerSpec
    x0_paper : (4,)
        Initial state in the paper's convention (x1 from the upward vertical).
    duration : float
        Simulated time [s].
    integrator : str
        A Drake scheme name (``GetIntegrationSchemes()``), applied with ``SimulatorConfig``.
    accuracy : float
        The error-controlled integrator's target accuracy (ignored by fixed-step schemes).
    max_step : float
        Maximum step [s] (the step of fixed-step schemes).
    torque_limit : float, optional
        Saturate u to ±torque_limit [N·m] with Drake's ``Saturation``.
    log_period : float
        ``LogVectorOutput`` period [s]; the final state is appended when it falls between samples.
    divergence_bound : float
        Stop (status ``"diverged"``, keeping the log) when any state component's magnitude
        exceeds this or is not finite; an initial state beyond it is refused.
    max_steps_per_second : float
        Stop (status ``"integrator_failed"``, keeping the log) when the integrator has taken more
        than this many steps per simulated second, the first second counted whole
        (:data:`MAX_STEPS_PER_SECOND`): the closed loop is too stiff for the scheme.
    max_duration : float
        The longest horizon accepted [s] (:data:`MAX_DURATION`).

    Returns
    -------
    ClosedLoopRun
        status ``"ok"``, or ``"diverged"`` / ``"integrator_failed"`` with the trajectory up to
        the stop and a message; never raises for those.

    Raises
    ------
    InputError
        for bad arguments, and for a run whose size :func:`check_run_size` refuses.
    """
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import EventStatus

    divergence_bound = _positive(divergence_bound, "divergence_bound", "")
    x0 = check_initial_state(x0_paper, divergence_bound=divergence_bound)
    duration = _positive(duration, "duration", "s")
    accuracy = _positive(accuracy, "accuracy", "")
    max_step = _positive(max_step, "max_step", "s")
    log_period = _positive(log_period, "log_period", "s")
    max_steps_per_second = _positive(max_steps_per_second, "max_steps_per_second", "")
    if torque_limit is not None:
        torque_limit = _positive(torque_limit, "torque limit", "N·m")
    check_integrator(integrator)
    check_run_size(duration=duration, max_step=max_step, log_period=log_period,
                   max_steps_per_second=max_steps_per_second, max_duration=max_duration)

    built = build_closed_loop_diagram(plant=plant, controller=controller, torque_limit=torque_limit, log_period=log_period)
    context = built.create_context()
    built.set_paper_state(context, x0)
    simulator = Simulator(built.diagram, context)
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme=integrator, max_step_size=max_step, accuracy=accuracy, use_error_control=True),
        simulator,
    )
    description = f"{integrator} ({describe_integrator(simulator.get_integrator())})"
    plant_subsystem = built.plant
    stepper = simulator.get_integrator()
    too_stiff: list[tuple[int, float]] = []  # (steps, time) when the step allowance ran out
    # The run's figures over every integrator step (the log is every log_period, and a torque
    # spike can be shorter than that): peaks of |x3|, |x4| and the applied |u|, and ∫u² dt by the
    # trapezoidal rule over the steps. The monitor runs in Python after every step, so it works on
    # Python floats and on handles fetched once (the subsystem contexts live as long as the root
    # context): with a controller Drake evaluates in C++ it would otherwise cost more than the step.
    theta_port, torque_port = built.theta_source, built.torque_source
    theta_context = theta_port.get_system().GetMyContextFromRoot(context)
    torque_context = torque_port.get_system().GetMyContextFromRoot(context)
    plant_context = plant_subsystem.GetMyContextFromRoot(context)
    theta_is_plant_state = plant.kind == "acrobot_plant"  # AcrobotPlant's output is its state θ
    succeeded = EventStatus.Succeeded()
    figures = {"peak_abs_u": 0.0, "peak_abs_x3": 0.0, "peak_abs_x4": 0.0, "integral_u_squared": 0.0, "steps": 0}
    previous: list[float] = []  # (t, u) at the last step with a finite u

    def monitor(root_context):
        theta = theta_port.Eval(theta_context).tolist()
        state = theta if theta_is_plant_state else plant_context.get_continuous_state_vector().CopyToVector().tolist()
        magnitudes = [abs(value) for value in state]
        # A NaN or inf anywhere makes the sum so (and a finite sum that overflows exceeds the bound).
        if not math.isfinite(sum(magnitudes)) or max(magnitudes) > divergence_bound:
            return EventStatus.ReachedTermination(built.diagram, "diverged")
        steps, now = stepper.get_num_steps_taken(), root_context.get_time()
        u = torque_port.Eval(torque_context).tolist()[0]
        figures["peak_abs_x3"] = max(figures["peak_abs_x3"], abs(theta[2]))
        figures["peak_abs_x4"] = max(figures["peak_abs_x4"], abs(theta[3]))
        if math.isfinite(u):
            figures["peak_abs_u"] = max(figures["peak_abs_u"], abs(u))
            if previous:
                last_t, last_u = previous
                figures["integral_u_squared"] += 0.5 * (last_u ** 2 + u * u) * (now - last_t)
            previous[:] = (now, u)
        figures["steps"] += 1
        if steps > step_allowance(now, max_steps_per_second):
            too_stiff.append((steps, now))
            return EventStatus.ReachedTermination(built.diagram, "too stiff")
        return succeeded

    simulator.set_monitor(monitor)
    status, message = "ok", ""
    started = time.perf_counter()
    try:
        simulator.Initialize()
        result = simulator.AdvanceTo(duration)
        if result.reason() == result.ReturnReason.kReachedTerminationCondition and too_stiff:
            steps, now = too_stiff[0]
            status = "integrator_failed"
            message = (f"integrator failed: the closed loop is too stiff for {integrator}: {steps} steps by "
                       f"t = {now:.6g} s, more than {max_steps_per_second:g} per simulated second (the first "
                       "second counted whole)")
        elif result.reason() == result.ReturnReason.kReachedTerminationCondition:
            status = "diverged"
            message = (f"diverged: the state left |x_i| ≤ {divergence_bound:g} (or became non-finite) at t = "
                       f"{context.get_time():.6g} s")
    except RuntimeError as error:
        status = "integrator_failed"
        text = str(error).strip().splitlines()
        message = f"integrator failed at t = {context.get_time():.6g} s: {text[0] if text else type(error).__name__}"
    wall_time = time.perf_counter() - started

    t, x, u = _collect_log(built, context, status)
    final_rate, jacobian = _outcome_inputs(built, context)
    stats = simulator.get_integrator()
    extras = dict(getattr(controller, "extras", {}) or {})
    extras.update({
        "integrator_steps": int(stats.get_num_steps_taken()),
        "derivative_evaluations": int(stats.get_num_derivative_evaluations()),
        "wall_time_s": wall_time, "simulator": "drake", "requested_duration": duration,
        "log_period": log_period, "too_stiff": bool(too_stiff),
        # Read by qtoolkit.sim.metrics.summarize_run for the run's outcome class (qtoolkit.sim.outcomes).
        "final_rate": final_rate, "upright_jacobian": jacobian,
        # Read by qtoolkit.sim.metrics.summarize_run instead of the log's samples.
        "step_figures": {name: float(figures[name]) for name in ("peak_abs_u", "peak_abs_x3", "peak_abs_x4",
                                                                 "integral_u_squared")} | {"steps": figures["steps"]},
    })
    return ClosedLoopRun(
        t=t, x=x, u=u, controller=controller.name, plant=plant.name, integrator=description,
        torque_limit=torque_limit, status=status, message=message, extras=extras,
    )


def _outcome_inputs(built: ClosedLoopDiagram, context) -> tuple[list[float], list[list[float]] | None]:
    """The closed loop's ẋ where the run stopped and its Jacobian at the upright (paper
    convention), evaluated on a copy of the final context."""
    from qtoolkit.sim.outcomes import upright_jacobian

    probe = context.Clone()
    try:
        final_rate = [float(value) for value in built.paper_rate(probe)]
    except RuntimeError:
        final_rate = [float("nan")] * 4

    def rate(x_paper):
        built.set_paper_state(probe, x_paper)
        return built.paper_rate(probe)

    try:
        jacobian = upright_jacobian(rate).tolist()
    except RuntimeError:
        jacobian = None
    return final_rate, jacobian


def _collect_log(built: ClosedLoopDiagram, context, status: str):
    state_log = built.state_logger.FindLog(context)
    torque_log = built.torque_logger.FindLog(context)
    t = np.asarray(state_log.sample_times(), dtype=float)
    x = drake_theta_to_paper(np.asarray(state_log.data(), dtype=float).T.reshape(-1, 4))
    u = np.asarray(torque_log.data(), dtype=float).reshape(-1)
    count = min(len(t), len(u))
    t, x, u = t[:count], x[:count], u[:count]
    final_time = context.get_time()
    if count == 0 or final_time > t[-1]:
        final_x = built.paper_state(context)
        if status == "ok" or np.all(np.isfinite(final_x)):
            try:
                torque_context = built.torque_source.get_system().GetMyContextFromRoot(context)
                final_u = float(built.torque_source.Eval(torque_context)[0])
            except RuntimeError:
                final_u = float("nan")
            t = np.append(t, final_time)
            x = np.vstack([x, final_x])
            u = np.append(u, final_u)
    return t, x, u

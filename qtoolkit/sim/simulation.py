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
    "ClosedLoopRun", "check_integrator", "describe_integrator", "integration_schemes", "simulate_closed_loop"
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
        exceeds this or is not finite.

    Returns
    -------
    ClosedLoopRun
        status ``"ok"``, or ``"diverged"`` / ``"integrator_failed"`` with the trajectory up to
        the stop and a message; never raises for those.
    """
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import EventStatus

    x0 = as_paper_state(x0_paper, name="initial state")
    if x0.shape != (4,):
        raise InputError(f"initial state must have 4 components, got shape {x0.shape}")
    duration = _positive(duration, "duration", "s")
    accuracy = _positive(accuracy, "accuracy", "")
    max_step = _positive(max_step, "max_step", "s")
    log_period = _positive(log_period, "log_period", "s")
    divergence_bound = _positive(divergence_bound, "divergence_bound", "")
    if torque_limit is not None:
        torque_limit = _positive(torque_limit, "torque limit", "N·m")
    check_integrator(integrator)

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

    def monitor(root_context):
        state = plant_subsystem.GetMyContextFromRoot(root_context).get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(state)) or np.max(np.abs(state)) > divergence_bound:
            return EventStatus.ReachedTermination(built.diagram, "diverged")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    status, message = "ok", ""
    started = time.perf_counter()
    try:
        simulator.Initialize()
        result = simulator.AdvanceTo(duration)
        if result.reason() == result.ReturnReason.kReachedTerminationCondition:
            status = "diverged"
            message = (f"diverged: the state left |x_i| ≤ {divergence_bound:g} (or became non-finite) at t = "
                       f"{context.get_time():.6g} s")
    except RuntimeError as error:
        status = "integrator_failed"
        text = str(error).strip().splitlines()
        message = f"integrator failed at t = {context.get_time():.6g} s: {text[0] if text else type(error).__name__}"
    wall_time = time.perf_counter() - started

    t, x, u = _collect_log(built, context, status)
    stats = simulator.get_integrator()
    extras = dict(getattr(controller, "extras", {}) or {})
    extras.update({
        "integrator_steps": int(stats.get_num_steps_taken()),
        "derivative_evaluations": int(stats.get_num_derivative_evaluations()),
        "wall_time_s": wall_time, "simulator": "drake", "requested_duration": duration,
    })
    return ClosedLoopRun(
        t=t, x=x, u=u, controller=controller.name, plant=plant.name, integrator=description,
        torque_limit=torque_limit, status=status, message=message, extras=extras,
    )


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

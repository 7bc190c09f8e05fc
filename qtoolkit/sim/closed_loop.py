"""Closed-loop simulation in a Drake diagram: which plant, which controller, how it is integrated.

The diagram::

    plant ──state──▶ [to Drake θ] ──θ──▶ controller ──u──▶ [Saturation ±U] ──▶ [joint sign] ──▶ plant
                          │                                      │
                          └──▶ LogVectorOutput (θ)               └──▶ LogVectorOutput (applied u)

``[to Drake θ]`` is the one place where a plant's own state is converted, an ``AffineSystem``
built from :func:`qtoolkit.core.conventions.joint_state_to_drake_theta_affine`. For
``pydrake.examples.AcrobotPlant`` the plant state *is* θ and nothing is inserted. Every
controller therefore sees Drake's θ and outputs the elbow torque in the paper's (= Drake's)
sign; ``[joint sign]`` flips it for a URDF whose elbow axis points the other way.

Runs are returned in the paper's convention with angles *not* wrapped
(:class:`ClosedLoopRun`); :mod:`qtoolkit.sim.metrics` summarises them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import (
    BUNDLED_URDF_MAP,
    DRAKE_THETA_MAP,
    JointAngleMap,
    as_paper_state,
    drake_theta_to_paper,
    joint_state_to_drake_theta_affine,
    joint_state_to_paper_affine,
    paper_to_drake_theta,
    paper_to_joint_state_affine,
)
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path
from qtoolkit.core.params import AcrobotParams

PlantKind = Literal["acrobot_plant", "multibody"]
#: Names accepted by :func:`named_plant`.
PLANT_NAMES = ("table1", "drake", "drake_undamped")
RUN_STATUSES = ("ok", "diverged", "integrator_failed")


@dataclass(frozen=True)
class PlantSpec:
    """Which plant a diagram simulates. Build with :func:`plant_from_params`,
    :func:`plant_from_urdf` or :func:`named_plant`.

    Attributes
    ----------
    name : str
        e.g. ``"table1"``, ``"drake"``, ``"drake_undamped"``, ``"urdf:<path>"``.
    kind : {"acrobot_plant", "multibody"}
        ``pydrake.examples.AcrobotPlant`` or a continuous ``MultibodyPlant`` parsed from a URDF.
    params : AcrobotParams or None
        acrobot_plant: the parameters set in the AcrobotPlant context. multibody: the
        parameters identified from the parsed plant (:func:`identify_multibody_params`), used by
        the independent integration and as the default design model.
    urdf_path : Path or None
        multibody: the URDF parsed into the plant.
    joint_map : JointAngleMap
        the plant's joint angles ↔ the paper's x (:data:`DRAKE_THETA_MAP` for AcrobotPlant).
    """

    name: str
    kind: PlantKind
    params: AcrobotParams | None
    urdf_path: Path | None
    joint_map: JointAngleMap


def plant_from_params(params: AcrobotParams, *, name: str) -> PlantSpec:
    """``pydrake.examples.AcrobotPlant`` with its numeric parameters set from ``params``."""
    if not isinstance(params, AcrobotParams):
        raise InputError(f"plant parameters must be AcrobotParams, got {type(params).__name__}")
    return PlantSpec(name=name, kind="acrobot_plant", params=params, urdf_path=None, joint_map=DRAKE_THETA_MAP)


def _known_joint_map(path: Path) -> JointAngleMap | None:
    from qtoolkit.robots.drake_adapter import drake_acrobot_urdf_path
    from qtoolkit.robots.urdf_gen import BUNDLED_URDF_PATH

    resolved = path.resolve()
    if resolved == drake_acrobot_urdf_path().resolve():
        return DRAKE_THETA_MAP
    if resolved == BUNDLED_URDF_PATH.resolve():
        return BUNDLED_URDF_MAP
    return None


def _identified_joint_map(path: Path) -> JointAngleMap:
    """The joint map identified from the URDF's geometry by :mod:`qtoolkit.robots.pinocchio_adapter`."""
    from qtoolkit.robots.pinocchio_adapter import PinocchioAcrobot

    return PinocchioAcrobot.from_urdf(path).angle_map


def plant_from_urdf(path: str | Path, *, joint_map: JointAngleMap | None = None, name: str | None = None) -> PlantSpec:
    """A continuous ``MultibodyPlant`` parsed from a URDF.

    Parameters
    ----------
    path : str or Path
        The URDF. Its two one-degree-of-freedom joints are taken as shoulder (the one nearer
        the world) and elbow; exactly one actuator, on the elbow.
    joint_map : JointAngleMap, optional
        The URDF's joint angles ↔ the paper's x. When omitted: :data:`DRAKE_THETA_MAP` for
        Drake's ``Acrobot.urdf``, :data:`BUNDLED_URDF_MAP` for ``urdf/acrobot_table1.urdf``,
        else the map that :class:`qtoolkit.robots.pinocchio_adapter.PinocchioAcrobot` identifies from
        the geometry (an InputError when the URDF is not a planar two-link arm).
    name : str, optional
        Default ``"urdf:<path>"``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"URDF file not found: {path}")
    if joint_map is None:
        joint_map = _known_joint_map(path) or _identified_joint_map(path)
    params = identify_multibody_params(path, joint_map)
    return PlantSpec(
        name=name or f"urdf:{path}", kind="multibody", params=params, urdf_path=path, joint_map=joint_map
    )


def named_plant(name: str) -> PlantSpec:
    """``"table1"`` (Table I, undamped), ``"drake"`` (Drake's defaults, damping 0.1 N·m·s/rad)
    or ``"drake_undamped"`` (Drake's defaults without damping), each an AcrobotPlant."""
    if name == "table1":
        return plant_from_params(AcrobotParams.table1(), name="table1")
    if name == "drake":
        return plant_from_params(AcrobotParams.drake_default(), name="drake")
    if name == "drake_undamped":
        return plant_from_params(AcrobotParams.drake_default().replace(b1=0.0, b2=0.0), name="drake_undamped")
    raise InputError(f"unknown plant {name!r}; expected one of {', '.join(PLANT_NAMES)} (or a URDF)")


class ControllerSpec(Protocol):
    """A controller that a closed-loop diagram can use and that numpy can evaluate the same way.

    ``make_system()`` returns a Drake LeafSystem with input port 0 = Drake θ state (4) and
    output port 0 = elbow torque (1) [N·m]; ``torque_paper(x)`` is the SAME law for paper states
    x of shape (..., 4), without saturation. An ``extras`` dict attribute, when present, is
    copied into each run's ``extras``.
    """

    name: str

    def make_system(self): ...

    def torque_paper(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...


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


# -- plants ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _MultibodyJoints:
    """Where the shoulder and elbow live in a MultibodyPlant's state vector."""

    shoulder: Any
    elbow: Any
    selection: NDArray[np.float64]  # (4, num_states): s = (q_sh, q_el, v_sh, v_el) = P state

    @property
    def position_indices(self) -> list[int]:
        return [self.shoulder.position_start(), self.elbow.position_start()]

    @property
    def velocity_indices(self) -> list[int]:
        return [self.shoulder.velocity_start(), self.elbow.velocity_start()]


def _parse_multibody(path: Path, *, plant=None):
    """A finalised continuous MultibodyPlant of the URDF with any free root link welded."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = plant if plant is not None else MultibodyPlant(time_step=0.0)
    try:
        (instance,) = Parser(plant).AddModels(str(path))
    except (RuntimeError, ValueError) as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"Drake cannot parse {path}: {first_line}") from None
    jointed = {plant.get_joint(index).child_body().index() for index in plant.GetJointIndices(instance)}
    for body_index in plant.GetBodyIndices(instance):
        if body_index not in jointed:
            plant.WeldFrames(plant.world_frame(), plant.get_body(body_index).body_frame(), RigidTransform())
    plant.Finalize()
    return plant


def _multibody_joints(plant, path: Path) -> _MultibodyJoints:
    from pydrake.multibody.tree import JointActuatorIndex

    joints = [plant.get_joint(index) for index in plant.GetJointIndices() if plant.get_joint(index).num_velocities() == 1]
    if len(joints) != 2 or plant.num_velocities() != 2:
        raise InputError(f"{path} is not a two-joint acrobot: {plant.num_velocities()} degrees of freedom")
    first, second = joints
    if second.child_body().index() == first.parent_body().index():
        first, second = second, first
    if first.child_body().index() != second.parent_body().index():
        raise InputError(f"{path}: the two joints do not form a chain (shoulder → elbow)")
    shoulder, elbow = first, second
    if plant.num_actuators() != 1:
        raise InputError(f"{path} must have exactly one actuator (on the elbow), has {plant.num_actuators()}")
    actuator = plant.get_joint_actuator(JointActuatorIndex(0))
    if actuator.joint().index() != elbow.index():
        raise InputError(f"{path} actuates joint {actuator.joint().name()!r}, not the elbow {elbow.name()!r}")
    selection = np.zeros((4, plant.num_multibody_states()))
    positions = plant.num_positions()
    for row, joint in enumerate((shoulder, elbow)):
        selection[row, joint.position_start()] = 1.0
        selection[2 + row, positions + joint.velocity_start()] = 1.0
    return _MultibodyJoints(shoulder=shoulder, elbow=elbow, selection=selection)


def identify_multibody_params(path: str | Path, joint_map: JointAngleMap) -> AcrobotParams:
    """AcrobotParams equivalent to the URDF's MultibodyPlant, identified from its dynamics.

    With the joint map, M(q) and the gravity torques are read in the paper's coordinates:
    at x2 = 0, M = [[c1 + c2 + 2c3, c2 + c3], [c2 + c3, c2]]; at x = (π/2, 0), φ = −g (c4 + c5,
    c5). The link masses m1, m2 are the bodies' masses, then l1 = c3/c5, lc2 = c5/m2,
    I2 = c2 − m2 lc2², lc1 = (c4 − m2 l1)/m1, I1 = c1 − m1 lc1² − m2 l1², and b1, b2 the joints'
    damping. l2 does not enter the dynamics: 2 lc2 is used (drawings only). The result is
    checked against the plant's own time derivatives at seeded random states.

    Raises
    ------
    InputError
        when the plant is not of the acrobot model's form under ``joint_map`` (a centre of mass
        off its link's line, a wrong joint map, a non-planar arm).
    """
    path = Path(path)
    plant = _parse_multibody(path)
    joints = _multibody_joints(plant, path)
    context = plant.CreateDefaultContext()
    to_state, to_state_offset = paper_to_joint_state_affine(joint_map)
    selection = joints.selection

    def set_paper_state(x: NDArray[np.float64]) -> None:
        plant.SetPositionsAndVelocities(context, selection.T @ (to_state @ x + to_state_offset))

    sign = np.asarray(joint_map.sign, dtype=float)
    set_paper_state(np.zeros(4))
    velocities = joints.velocity_indices
    mass = np.outer(sign, sign) * plant.CalcMassMatrix(context)[np.ix_(velocities, velocities)]
    set_paper_state(np.array([np.pi / 2, 0.0, 0.0, 0.0]))
    gravity_force = sign * plant.CalcGravityGeneralizedForces(context)[velocities]  # = −φ, paper coordinates
    gravity = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
    c2 = mass[1, 1]
    c3 = mass[0, 1] - c2
    c1 = mass[0, 0] - c2 - 2.0 * c3
    c5 = gravity_force[1] / gravity
    c4 = gravity_force[0] / gravity - c5
    m1, m2 = (joint.child_body().default_mass() for joint in (joints.shoulder, joints.elbow))
    b1, b2 = (float(joint.default_damping()) for joint in (joints.shoulder, joints.elbow))
    try:
        l1 = c3 / c5
        lc2 = c5 / m2
        lc1 = (c4 - m2 * l1) / m1
        params = AcrobotParams(
            m1=m1, m2=m2, l1=l1, l2=2.0 * lc2, lc1=lc1, lc2=lc2,
            I1=c1 - m1 * lc1**2 - m2 * l1**2, I2=c2 - m2 * lc2**2, g=gravity, b1=b1, b2=b2,
        )
    except (InputError, ZeroDivisionError) as error:
        raise InputError(f"{path} is not an acrobot of the paper's form under the given joint map ({error})") from None
    _check_identified(plant, context, params, set_paper_state, velocities, sign, path)
    return params


def _check_identified(plant, context, params, set_paper_state, velocities, sign, path) -> None:
    from qtoolkit.model.dynamics import AcrobotModel

    model = AcrobotModel(params)
    rng = np.random.default_rng(20240607)
    states = np.column_stack([rng.uniform(-np.pi, np.pi, (8, 2)), rng.uniform(-3.0, 3.0, (8, 2))])
    torques = rng.uniform(-5.0, 5.0, 8)
    actuation = plant.get_actuation_input_port()
    for x, u in zip(states, torques):
        set_paper_state(x)
        actuation.FixValue(context, [float(u)])
        derivative = plant.EvalTimeDerivatives(context).CopyToVector()
        accelerations = sign * derivative[plant.num_positions() :][velocities]
        expected = model.xdot(x, u)[2:]
        # 1e-8 relative: both sides are exact rigid-body dynamics in double precision.
        if not np.allclose(accelerations, expected, rtol=1e-8, atol=1e-8):
            raise InputError(
                f"{path} is not an acrobot of the paper's form under the given joint map "
                f"(accelerations differ by {np.max(np.abs(accelerations - expected)):.3g} rad/s²)"
            )


# -- the diagram ----------------------------------------------------------------------------------


@dataclass
class ClosedLoopDiagram:
    """A built closed-loop diagram and the handles a simulation or a linearisation needs."""

    diagram: Any
    plant: Any
    controller: Any
    theta_source: Any  # the output port carrying Drake θ (4)
    torque_source: Any  # the output port carrying the applied torque, paper sign (1)
    state_logger: Any | None
    torque_logger: Any | None
    plant_spec: PlantSpec

    def create_context(self):
        """A diagram context with the plant's parameters set (AcrobotPlant) — use this one."""
        context = self.diagram.CreateDefaultContext()
        if self.plant_spec.kind == "acrobot_plant":
            from qtoolkit.robots.drake_adapter import set_acrobot_plant_parameters

            set_acrobot_plant_parameters(self.plant, self.plant.GetMyMutableContextFromRoot(context), self.plant_spec.params)
        return context

    def set_paper_state(self, context, x_paper: ArrayLike) -> None:
        """Set the plant's state from a paper state (converted through the plant's joint map)."""
        x_paper = np.asarray(x_paper, dtype=float)
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        if self.plant_spec.kind == "acrobot_plant":
            plant_context.SetContinuousState(paper_to_drake_theta(x_paper))
            return
        to_state, offset = paper_to_joint_state_affine(self.plant_spec.joint_map)
        selection = _multibody_joints(self.plant, self.plant_spec.urdf_path).selection
        self.plant.SetPositionsAndVelocities(plant_context, selection.T @ (to_state @ x_paper + offset))

    def paper_state(self, context) -> NDArray[np.float64]:
        """The plant's current state in the paper's convention (unwrapped)."""
        theta = self.theta_source.Eval(self.theta_source.get_system().GetMyContextFromRoot(context))
        return drake_theta_to_paper(theta)


def build_closed_loop_diagram(
    *, plant: PlantSpec, controller: ControllerSpec, torque_limit: float | None = None, log_period: float | None = None
) -> ClosedLoopDiagram:
    """Wire plant and controller (see the module docstring); loggers only when ``log_period``."""
    from pydrake.examples import AcrobotPlant
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import AffineSystem, Gain, LogVectorOutput, Saturation

    builder = DiagramBuilder()
    if plant.kind == "acrobot_plant":
        plant_system = builder.AddSystem(AcrobotPlant())
        theta_source = plant_system.get_output_port(0)
        actuation = plant_system.get_input_port(0)
        actuator_sign = 1.0
    elif plant.kind == "multibody":
        plant_system = builder.AddSystem(_parse_multibody(plant.urdf_path, plant=MultibodyPlant(time_step=0.0)))
        joints = _multibody_joints(plant_system, plant.urdf_path)
        matrix, offset = joint_state_to_drake_theta_affine(plant.joint_map)
        to_theta = builder.AddSystem(AffineSystem(D=matrix @ joints.selection, y0=offset))
        to_theta.set_name("to_drake_theta")
        builder.Connect(plant_system.get_state_output_port(), to_theta.get_input_port())
        theta_source = to_theta.get_output_port()
        actuation = plant_system.get_actuation_input_port()
        # τ_paper = S τ_joint (conventions.JointAngleMap.sign_matrix): the elbow joint torque is sign2·u.
        actuator_sign = plant.joint_map.sign[1]
    else:
        raise InputError(f"unknown plant kind {plant.kind!r}")
    plant_system.set_name("plant")

    controller_system = builder.AddSystem(controller.make_system())
    controller_system.set_name(f"{controller.name}_controller")
    builder.Connect(theta_source, controller_system.get_input_port(0))
    torque_source = controller_system.get_output_port(0)
    if torque_limit is not None:
        saturation = builder.AddSystem(Saturation([-torque_limit], [torque_limit]))
        saturation.set_name("torque_limit")
        builder.Connect(torque_source, saturation.get_input_port())
        torque_source = saturation.get_output_port()
    if actuator_sign == 1.0:
        builder.Connect(torque_source, actuation)
    else:
        flip = builder.AddSystem(Gain(actuator_sign, 1))
        builder.Connect(torque_source, flip.get_input_port())
        builder.Connect(flip.get_output_port(), actuation)

    state_logger = torque_logger = None
    if log_period is not None:
        state_logger = LogVectorOutput(theta_source, builder, log_period)
        torque_logger = LogVectorOutput(torque_source, builder, log_period)
    diagram = builder.Build()
    return ClosedLoopDiagram(
        diagram=diagram,
        plant=plant_system,
        controller=controller_system,
        theta_source=theta_source,
        torque_source=torque_source,
        state_logger=state_logger,
        torque_logger=torque_logger,
        plant_spec=plant,
    )


# -- simulation -----------------------------------------------------------------------------------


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
    return (
        f"error-controlled, accuracy {integrator.get_target_accuracy():g}, "
        f"max step {integrator.get_maximum_step_size():g} s"
    )


def simulate_closed_loop(
    *,
    plant: PlantSpec,
    controller: ControllerSpec,
    x0_paper: ArrayLike,
    duration: float,
    integrator: str = "runge_kutta3",
    accuracy: float = 1e-9,
    max_step: float = 0.01,
    torque_limit: float | None = None,
    log_period: float = 0.01,
    divergence_bound: float = 1e4,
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
            message = (
                f"diverged: the state left |x_i| ≤ {divergence_bound:g} (or became non-finite) at t = "
                f"{context.get_time():.6g} s"
            )
    except RuntimeError as error:
        status = "integrator_failed"
        text = str(error).strip().splitlines()
        message = f"integrator failed at t = {context.get_time():.6g} s: {text[0] if text else type(error).__name__}"
    wall_time = time.perf_counter() - started

    t, x, u = _collect_log(built, context, status)
    stats = simulator.get_integrator()
    extras = dict(getattr(controller, "extras", {}) or {})
    extras.update(
        {
            "integrator_steps": int(stats.get_num_steps_taken()),
            "derivative_evaluations": int(stats.get_num_derivative_evaluations()),
            "wall_time_s": wall_time,
            "simulator": "drake",
            "requested_duration": duration,
        }
    )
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


def joint_state_to_paper(plant: PlantSpec, state: ArrayLike) -> NDArray[np.float64]:
    """Paper x from a plant's joint state s = (q1, q2, v1, v2) (an affine map of the joint map)."""
    matrix, offset = joint_state_to_paper_affine(plant.joint_map)
    return np.asarray(state, dtype=float) @ matrix.T + offset


# -- writing runs ------------------------------------------------------------------------------------

RUN_FILE_SUFFIXES = (".npz", ".csv")


def check_run_file(path: str | Path) -> Path:
    """Validate an output path for :func:`write_run` before anything is computed."""
    path = Path(path)
    if path.suffix.lower() not in RUN_FILE_SUFFIXES:
        raise InputError(f"output file must end in {' or '.join(RUN_FILE_SUFFIXES)}, got {path}")
    if not path.parent.is_dir():
        raise InputError(f"folder for the output file does not exist: {path.parent}")
    return path


def write_run(run: ClosedLoopRun, path: str | Path, *, metadata: dict | None = None) -> Path:
    """Write the trajectory atomically: ``.npz`` (t, x, u and a JSON ``metadata``) or ``.csv``.

    The CSV has the header ``t [s], x1 [rad], x2 [rad], x3 [rad/s], x4 [rad/s], u [N·m]`` (paper
    convention, angles unwrapped) preceded by ``#`` comment lines with the metadata.
    """
    import json

    path = check_run_file(path)
    info = {
        "convention": "paper x (x1 from the upward vertical), angles not wrapped",
        "controller": run.controller,
        "plant": run.plant,
        "integrator": run.integrator,
        "torque_limit": run.torque_limit,
        "status": run.status,
        "message": run.message,
        **(metadata or {}),
    }
    with atomic_output_path(path) as temporary:
        if path.suffix.lower() == ".npz":
            np.savez(temporary, t=run.t, x=run.x, u=run.u, metadata=json.dumps(info, default=str))
        else:
            with open(temporary, "w", encoding="utf-8") as handle:
                for key, value in info.items():
                    handle.write(f"# {key}: {json.dumps(value, default=str)}\n")
                handle.write("t [s],x1 [rad],x2 [rad],x3 [rad/s],x4 [rad/s],u [N·m]\n")
                np.savetxt(handle, np.column_stack([run.t, run.x, run.u]), delimiter=",", fmt="%.17g")
    return path

"""The closed-loop Drake diagram, and the contract a controller meets to be wired into it.

The diagram::

    plant ──state──▶ [to Drake θ] ──θ──▶ controller ──u──▶ [Saturation ±U] ──▶ [joint sign] ──▶ plant
                          │                                      │
                          └──▶ LogVectorOutput (θ)               └──▶ LogVectorOutput (applied u)

The plant is the one a :class:`qtoolkit.robots.registry.PlantSpec` names: a
``pydrake.examples.AcrobotPlant``, whose state *is* θ and nothing is inserted, or a
``MultibodyPlant`` parsed by :func:`qtoolkit.robots.drake_adapter.load_multibody_acrobot`.
``[to Drake θ]`` is the one place where a plant's own state is converted, an ``AffineSystem``
built from :func:`qtoolkit.core.conventions.joint_state_to_drake_theta_affine`. Every
controller therefore sees Drake's θ and outputs the elbow torque in the paper's (= Drake's)
sign; ``[joint sign]`` flips it for a URDF whose elbow axis points the other way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import (
    drake_theta_to_paper, joint_state_to_drake_theta_affine, paper_to_drake_theta,
    paper_to_joint_state_affine,
)
from qtoolkit.core.errors import InputError
from qtoolkit.robots.drake_adapter import (
    MultibodyAcrobot, load_multibody_acrobot, set_acrobot_plant_parameters,
)
from qtoolkit.robots.registry import PlantSpec

__all__ = ["ClosedLoopDiagram", "ControllerSpec", "build_closed_loop_diagram", "subsystem_state_indices"]


def subsystem_state_indices(diagram, subsystem) -> NDArray[np.int64]:
    """Where ``subsystem``'s continuous state sits in ``diagram``'s continuous state vector (the
    rows and columns of its block in a ``Linearize`` of the diagram): the diagram's state set to
    0, 1, 2, … and read back through the subsystem's context."""
    context = diagram.CreateDefaultContext()
    context.SetContinuousState(np.arange(context.num_continuous_states(), dtype=float))
    return subsystem.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector().astype(np.int64)


class ControllerSpec(Protocol):
    """A controller that a closed-loop diagram can use and that numpy can evaluate the same way.

    ``make_system()`` returns a Drake system (the toolkit's controllers: a ``SymbolicVectorSystem``
    that Drake evaluates in C++; Drake's Spong controller: its C++ ``AcrobotSpongController``) with
    input port 0 = Drake θ state (4) and output port 0 = elbow torque (1) [N·m]; ``torque_paper(x)`` is the SAME law for paper states
    x of shape (..., 4), without saturation. An ``extras`` dict attribute, when present, is
    copied into each run's ``extras``.
    """

    name: str

    def make_system(self): ...

    def torque_paper(self, x: NDArray[np.float64]) -> NDArray[np.float64]: ...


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
    multibody: MultibodyAcrobot | None  # the MultibodyPlant's joints, for a URDF plant

    def create_context(self):
        """A diagram context with the plant's parameters set (AcrobotPlant) — use this one."""
        context = self.diagram.CreateDefaultContext()
        if self.plant_spec.kind == "acrobot_plant":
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
        self.plant.SetPositionsAndVelocities(plant_context, self.multibody.selection.T @ (to_state @ x_paper + offset))

    def paper_state(self, context) -> NDArray[np.float64]:
        """The plant's current state in the paper's convention (unwrapped)."""
        theta = self.theta_source.Eval(self.theta_source.get_system().GetMyContextFromRoot(context))
        return drake_theta_to_paper(theta)

    def paper_rate(self, context) -> NDArray[np.float64]:
        """ẋ of the closed loop at the current state, paper convention (the plant's time
        derivatives with the torque the diagram applies now, through the same linear maps as
        :meth:`paper_state`)."""
        plant_context = self.plant.GetMyContextFromRoot(context)
        derivatives = np.asarray(self.plant.EvalTimeDerivatives(plant_context).CopyToVector(), dtype=float)
        if self.plant_spec.kind == "acrobot_plant":
            theta_rate = derivatives
        else:
            matrix, _offset = joint_state_to_drake_theta_affine(self.plant_spec.joint_map)
            theta_rate = matrix @ self.multibody.selection @ derivatives
        return drake_theta_to_paper(theta_rate) - drake_theta_to_paper(np.zeros(4))

    def plant_state_indices(self) -> NDArray[np.int64]:
        """Where the plant's state sits in the diagram's continuous state vector (a controller may
        carry a state of its own, e.g. :func:`qtoolkit.model.drake_expressions.symbolic_function_system`'s)."""
        return subsystem_state_indices(self.diagram, self.plant)


def build_closed_loop_diagram(
    *, plant: PlantSpec, controller: ControllerSpec, torque_limit: float | None = None, log_period: float | None = None
) -> ClosedLoopDiagram:
    """Wire plant and controller (see the module docstring); loggers only when ``log_period``."""
    from pydrake.examples import AcrobotPlant
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import AffineSystem, Gain, LogVectorOutput, Saturation

    builder = DiagramBuilder()
    multibody = None
    if plant.kind == "acrobot_plant":
        plant_system = builder.AddSystem(AcrobotPlant())
        theta_source = plant_system.get_output_port(0)
        actuation = plant_system.get_input_port(0)
        actuator_sign = 1.0
    elif plant.kind == "multibody":
        multibody = load_multibody_acrobot(plant.urdf_path, plant=MultibodyPlant(time_step=0.0))
        multibody.require_elbow_actuator()
        plant_system = builder.AddSystem(multibody.plant)
        matrix, offset = joint_state_to_drake_theta_affine(plant.joint_map)
        to_theta = builder.AddSystem(AffineSystem(D=matrix @ multibody.selection, y0=offset))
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
    return ClosedLoopDiagram(
        diagram=builder.Build(), plant=plant_system, controller=controller_system, theta_source=theta_source,
        torque_source=torque_source, state_logger=state_logger, torque_logger=torque_logger, plant_spec=plant,
        multibody=multibody,
    )

"""The one adapter to Drake's acrobot plants: ``AcrobotPlant`` with qtoolkit's parameters, and
the one loader of a URDF into a ``MultibodyPlant``.

Drake's state is ``θ = (θ1, θ2, θ̇1, θ̇2)`` with θ1 from the downward vertical (upright at
θ = (π, 0)); conversions to and from the paper's x are in :mod:`qtoolkit.core.conventions` and
nowhere else. Functions here that take or return a state say which convention in their name.

Every ``MultibodyPlant`` of qtoolkit is parsed by :func:`load_multibody_acrobot` (continuous
time; a root link that the URDF leaves free is welded to the world, as Pinocchio fixes it;
Drake's parser provides the implicit ``world`` link of Drake's ``Acrobot.urdf`` itself, so the
file is parsed as it is). Joint damping declared in the URDF is part of MultibodyPlant's
dynamics (unlike Pinocchio's), and ``CalcGravityGeneralizedForces`` is τ_g = −φ.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import JointAngleMap, paper_to_drake_theta
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states

__all__ = [
    "MULTIBODY_CHECK_RATE_SCALE", "MULTIBODY_CHECK_SAMPLES", "MULTIBODY_CHECK_SEED",
    "MULTIBODY_CHECK_TOLERANCE", "MULTIBODY_CHECK_TORQUE", "DrakeAcrobotPlantEvaluator", "MultibodyAcrobot", "MultibodyChain",
    "check_multibody_matches_model", "drake_acrobot_urdf_path", "load_multibody_acrobot", "parse_into_plant",
    "set_acrobot_plant_parameters", "to_drake_params"
]

#: The states on which :func:`check_multibody_matches_model` compares a MultibodyPlant with the
#: paper's model: fixed, so that loading a plant is repeatable and independent of any user seed,
#: and other than :data:`qtoolkit.robots.identification.IDENTIFICATION_SEED`'s, so that the parameters
#: are checked on states their identification did not see. Angles uniform in [−π, π) rad,
#: rates uniform in ±:data:`MULTIBODY_CHECK_RATE_SCALE` rad/s, then elbow torques uniform in
#: ±:data:`MULTIBODY_CHECK_TORQUE` N·m from the same generator.
MULTIBODY_CHECK_SEED = 20240607
MULTIBODY_CHECK_SAMPLES = 8
MULTIBODY_CHECK_RATE_SCALE = 3.0
MULTIBODY_CHECK_TORQUE = 5.0
#: Relative and absolute [rad/s²] agreement of the two models' accelerations: both sides are
#: exact rigid-body dynamics in double precision, so they agree to ~1e-13; a wrong joint map or
#: a robot outside the paper's model class misses by far more.
MULTIBODY_CHECK_TOLERANCE = 1e-8


def drake_acrobot_urdf_path() -> Path:
    """Path of ``examples/acrobot/Acrobot.urdf`` inside the installed drake wheel (never edited)."""
    from pydrake.common import FindResourceOrThrow

    return Path(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))


def to_drake_params(params: AcrobotParams):
    """A ``pydrake.examples.AcrobotParams`` with the values of ``params`` (l2 is not one)."""
    from pydrake.examples import AcrobotParams as DrakeAcrobotParams

    drake_params = DrakeAcrobotParams()
    names = (("m1", "m1"), ("m2", "m2"), ("l1", "l1"), ("lc1", "lc1"), ("lc2", "lc2"), ("Ic1", "I1"),
             ("Ic2", "I2"), ("b1", "b1"), ("b2", "b2"), ("gravity", "g"))
    for drake_name, name in names:
        getattr(drake_params, f"set_{drake_name}")(getattr(params, name))
    return drake_params


def set_acrobot_plant_parameters(plant, plant_context, params: AcrobotParams) -> None:
    """Write ``params`` into the numeric parameters of an ``AcrobotPlant`` context."""
    plant.get_mutable_parameters(plant_context).SetFrom(to_drake_params(params))


class DrakeAcrobotPlantEvaluator:
    """Evaluate ``pydrake.examples.AcrobotPlant`` at paper states, for cross-checks.

    One plant and one context, its parameters set from ``params``. Inputs and outputs of the
    ``*_paper`` methods are in the paper's convention; the plant itself is evaluated at
    Drake's θ (:func:`qtoolkit.core.conventions.paper_to_drake_theta`).
    """

    def __init__(self, params: AcrobotParams) -> None:
        from pydrake.examples import AcrobotPlant

        self.params = params
        self.plant = AcrobotPlant()
        self.context = self.plant.CreateDefaultContext()
        set_acrobot_plant_parameters(self.plant, self.context, params)
        self._input_port = self.plant.get_input_port(0)

    def _at_paper_states(self, x: ArrayLike, evaluate, shape: tuple[int, ...]) -> NDArray[np.float64]:
        theta = paper_to_drake_theta(np.asarray(x, dtype=float))
        out = np.empty(theta.shape[:-1] + shape)
        for index in np.ndindex(theta.shape[:-1]):
            self.context.SetContinuousState(theta[index])
            out[index] = evaluate(self.context)
        return out

    def mass_matrix_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """M at paper states x (..., 4) → (..., 2, 2). (Same matrix in both conventions.)"""
        return self._at_paper_states(x, self.plant.MassMatrix, (2, 2))

    def dynamics_bias_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """Drake's ``DynamicsBiasTerm`` (h + φ + B q̇ in Drake's sign) at paper states → (..., 2)."""
        return self._at_paper_states(x, self.plant.DynamicsBiasTerm, (2,))

    def xdot_paper(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Time derivatives at paper states and elbow torques u, in the paper's convention."""
        theta = paper_to_drake_theta(np.asarray(x, dtype=float))
        torque = np.broadcast_to(np.asarray(u, dtype=float), theta.shape[:-1])
        out = np.empty(theta.shape)
        for index in np.ndindex(theta.shape[:-1]):
            self.context.SetContinuousState(theta[index])
            self._input_port.FixValue(self.context, [float(torque[index])])
            out[index] = self.plant.EvalTimeDerivatives(self.context).CopyToVector()  # d/dt θ = d/dt x
        return out


@dataclass
class MultibodyAcrobot:
    """A continuous ``MultibodyPlant`` parsed from a two-joint URDF, and where its joints are.

    The shoulder is the one of the two one-degree-of-freedom joints nearer the world, the elbow
    the other. Methods take the URDF's joint angles and rates (a :class:`JointAngleMap` converts
    paper states) and return quantities of the two joints, in the URDF's joint coordinates.

    Attributes
    ----------
    plant : pydrake.multibody.plant.MultibodyPlant
        Finalised. A diagram may own it (:func:`load_multibody_acrobot`'s ``plant`` argument).
    path : Path
        The URDF.
    shoulder, elbow : pydrake.multibody.tree.Joint
    elbow_actuated : bool
        True when the URDF declares exactly one actuator, on the elbow; a URDF without actuators
        (example-robot-data's double pendulums) takes the elbow torque as an applied generalized
        force.
    """

    plant: Any
    path: Path
    shoulder: Any
    elbow: Any
    elbow_actuated: bool
    _context: Any = field(default=None, repr=False)

    @property
    def context(self):
        """The plant's own context (created on first use; a diagram's plant uses the diagram's)."""
        if self._context is None:
            self._context = self.plant.CreateDefaultContext()
        return self._context

    @property
    def velocity_indices(self) -> list[int]:
        return [self.shoulder.velocity_start(), self.elbow.velocity_start()]

    @property
    def selection(self) -> NDArray[np.float64]:
        """P (4, num_multibody_states) with (q_shoulder, q_elbow, v_shoulder, v_elbow) = P · state."""
        plant = self.plant
        selection = np.zeros((4, plant.num_multibody_states()))
        positions = plant.num_positions()
        for row, joint in enumerate((self.shoulder, self.elbow)):
            selection[row, joint.position_start()] = 1.0
            selection[2 + row, positions + joint.velocity_start()] = 1.0
        return selection

    def require_elbow_actuator(self) -> None:
        """:class:`InputError` unless the URDF declares exactly one actuator, on the elbow."""
        from pydrake.multibody.tree import JointActuatorIndex

        plant = self.plant
        if plant.num_actuators() != 1:
            raise InputError(f"{self.path} must have exactly one actuator (on the elbow), has {plant.num_actuators()}")
        actuator = plant.get_joint_actuator(JointActuatorIndex(0))
        if actuator.joint().index() != self.elbow.index():
            raise InputError(
                f"{self.path} actuates joint {actuator.joint().name()!r}, not the elbow {self.elbow.name()!r}"
            )

    def set_joint_state(self, angles: ArrayLike, rates: ArrayLike) -> None:
        """Set the two joints' angles [rad] and rates [rad/s] (other coordinates zero)."""
        q = np.zeros(self.plant.num_positions())
        v = np.zeros(self.plant.num_velocities())
        q[[self.shoulder.position_start(), self.elbow.position_start()]] = angles
        v[self.velocity_indices] = rates
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, v)

    def mass_matrix(self, angles: ArrayLike) -> NDArray[np.float64]:
        """M of the two joints (``CalcMassMatrix``)."""
        self.set_joint_state(angles, np.zeros(2))
        velocities = self.velocity_indices
        return self.plant.CalcMassMatrix(self.context)[np.ix_(velocities, velocities)]

    def gravity_torque(self, angles: ArrayLike) -> NDArray[np.float64]:
        """φ = −τ_g of the two joints (``CalcGravityGeneralizedForces`` is τ_g)."""
        self.set_joint_state(angles, np.zeros(2))
        return -self.plant.CalcGravityGeneralizedForces(self.context)[self.velocity_indices]

    def bias(self, angles: ArrayLike, rates: ArrayLike) -> NDArray[np.float64]:
        """C(q, v) v of the two joints, the centrifugal and Coriolis terms (``CalcBiasTerm``)."""
        self.set_joint_state(angles, rates)
        return self.plant.CalcBiasTerm(self.context)[self.velocity_indices]

    def accelerations(self, angles: ArrayLike, rates: ArrayLike, elbow_torque: float) -> NDArray[np.float64]:
        """v̇ of the two joints with the elbow joint torque [N·m] (URDF damping included)."""
        plant, context = self.plant, self.context
        self.set_joint_state(angles, rates)
        if self.elbow_actuated:
            plant.get_actuation_input_port().FixValue(context, [float(elbow_torque)])
        else:
            generalized = np.zeros(plant.num_velocities())
            generalized[self.velocity_indices[1]] = float(elbow_torque)
            plant.get_applied_generalized_force_input_port().FixValue(context, generalized)
        derivatives = plant.EvalTimeDerivatives(context).CopyToVector()
        return derivatives[plant.num_positions() :][self.velocity_indices]


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def parse_into_plant(path: Path, plant, *, gravity: float | None = None):
    """Parse a URDF into ``plant`` (welding any free root link to the world) and finalise it.

    ``gravity`` [m/s²] along −z replaces Drake's default when given. Returns the model instance;
    raises :class:`InputError` with Drake's first line when the file cannot be parsed.
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser

    from qtoolkit.robots.urdf_io import read_urdf, validate_urdf

    validate_urdf(read_urdf(path))  # the same checks as every engine's, before Drake sees the file
    try:
        (instance,) = Parser(plant).AddModels(str(path))
    except (RuntimeError, ValueError) as error:
        raise InputError(f"Drake cannot parse {path}: {_first_line(error)}") from None
    jointed = {plant.get_joint(index).child_body().index() for index in plant.GetJointIndices(instance)}
    for body_index in plant.GetBodyIndices(instance):
        if body_index not in jointed:
            plant.WeldFrames(plant.world_frame(), plant.get_body(body_index).body_frame(), RigidTransform())
    if gravity is not None:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -float(gravity)])
    plant.Finalize()
    return instance


def load_multibody_acrobot(path: str | Path, *, plant=None) -> MultibodyAcrobot:
    """Parse a two-joint URDF into a finalised continuous ``MultibodyPlant``.

    ``plant``, when given, is an empty ``MultibodyPlant(time_step=0.0)`` to parse into (a
    diagram builder's own). Raises :class:`InputError` when Drake cannot parse the file or
    the two one-degree-of-freedom joints do not form a chain shoulder → elbow.
    """
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JointActuatorIndex

    path = Path(path)
    plant = plant if plant is not None else MultibodyPlant(time_step=0.0)
    parse_into_plant(path, plant)
    joints = [plant.get_joint(index) for index in plant.GetJointIndices() if plant.get_joint(index).num_velocities() == 1]
    if len(joints) != 2 or plant.num_velocities() != 2:
        raise InputError(f"{path} is not a two-joint acrobot: {plant.num_velocities()} degrees of freedom")
    first, second = joints
    if second.child_body().index() == first.parent_body().index():
        first, second = second, first
    if first.child_body().index() != second.parent_body().index():
        raise InputError(f"{path}: the two joints do not form a chain (shoulder → elbow)")
    elbow_actuated = plant.num_actuators() == 1 and (
        plant.get_joint_actuator(JointActuatorIndex(0)).joint().index() == second.index()
    )
    return MultibodyAcrobot(plant=plant, path=path, shoulder=first, elbow=second, elbow_actuated=elbow_actuated)


class MultibodyChain:
    """A continuous ``MultibodyPlant`` of a URDF's serial chain, evaluated in its joint coordinates.

    ``joint_names`` fixes the order of every vector (the URDF's chain order). Generalized forces
    enter through the applied-generalized-force port (the actuation port, if the URDF declares
    actuators, is held at zero), so any joint can be driven; URDF damping is in the dynamics.
    """

    def __init__(self, path: str | Path, joint_names: tuple[str, ...], *, gravity: float) -> None:
        from pydrake.multibody.plant import MultibodyPlant

        self.path = Path(path)
        self.plant = MultibodyPlant(time_step=0.0)
        parse_into_plant(self.path, self.plant, gravity=gravity)
        plant = self.plant
        if plant.num_velocities() != len(joint_names):
            raise InputError(f"{self.path}: Drake finds {plant.num_velocities()} degrees of freedom, "
                             f"the chain has {len(joint_names)}")
        joints = [plant.GetJointByName(name) for name in joint_names]
        self.position_indices = [joint.position_start() for joint in joints]
        self.velocity_indices = [joint.velocity_start() for joint in joints]
        self.damping = np.array([joint.default_damping() for joint in joints])
        self.context = plant.CreateDefaultContext()
        if plant.num_actuators():
            plant.get_actuation_input_port().FixValue(self.context, np.zeros(plant.num_actuators()))

    def _set(self, q: ArrayLike, v: ArrayLike) -> None:
        positions = np.zeros(self.plant.num_positions())
        velocities = np.zeros(self.plant.num_velocities())
        positions[self.position_indices] = q
        velocities[self.velocity_indices] = v
        self.plant.SetPositions(self.context, positions)
        self.plant.SetVelocities(self.context, velocities)

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        self._set(q, np.zeros(len(self.velocity_indices)))
        index = self.velocity_indices
        return self.plant.CalcMassMatrix(self.context)[np.ix_(index, index)]

    def coriolis(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """C(q, v) v (``CalcBiasTerm``; no gravity, no damping)."""
        self._set(q, v)
        return self.plant.CalcBiasTerm(self.context)[self.velocity_indices]

    def gravity_torque(self, q: ArrayLike) -> NDArray[np.float64]:
        """+∂V/∂q (``CalcGravityGeneralizedForces`` is its negative)."""
        self._set(q, np.zeros(len(self.velocity_indices)))
        return -self.plant.CalcGravityGeneralizedForces(self.context)[self.velocity_indices]

    def accelerations(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """q̈ with generalized forces ``tau`` (damping included, ``EvalTimeDerivatives``)."""
        self._set(q, v)
        generalized = np.zeros(self.plant.num_velocities())
        generalized[self.velocity_indices] = tau
        self.plant.get_applied_generalized_force_input_port().FixValue(self.context, generalized)
        derivatives = self.plant.EvalTimeDerivatives(self.context).CopyToVector()
        return derivatives[self.plant.num_positions():][self.velocity_indices]

    def kinetic_energy(self, q: ArrayLike, v: ArrayLike) -> float:
        self._set(q, v)
        return float(self.plant.CalcKineticEnergy(self.context))

    def potential_energy(self, q: ArrayLike) -> float:
        self._set(q, np.zeros(len(self.velocity_indices)))
        return float(self.plant.CalcPotentialEnergy(self.context))


def check_multibody_matches_model(multibody: MultibodyAcrobot, params: AcrobotParams, joint_map: JointAngleMap) -> None:
    """:class:`InputError` unless the plant's accelerations are the paper's model's with ``params``.

    Compared at the seeded states and torques of :data:`MULTIBODY_CHECK_SEED` through
    ``joint_map`` (the elbow joint torque is sign2 · u), to :data:`MULTIBODY_CHECK_TOLERANCE`.
    """
    from qtoolkit.model.dynamics import AcrobotModel

    model = AcrobotModel(params)
    states, rng = sample_paper_states(
        MULTIBODY_CHECK_SAMPLES, seed=MULTIBODY_CHECK_SEED, rate_scale=MULTIBODY_CHECK_RATE_SCALE, rates="uniform"
    )
    torques = rng.uniform(-MULTIBODY_CHECK_TORQUE, MULTIBODY_CHECK_TORQUE, MULTIBODY_CHECK_SAMPLES)
    sign = np.asarray(joint_map.sign, dtype=float)
    angles, rates = joint_map.paper_to_urdf(states)
    for index, u in enumerate(torques):
        accelerations = sign * multibody.accelerations(angles[index], rates[index], sign[1] * u)
        expected = model.xdot(states[index], u)[2:]
        tolerance = MULTIBODY_CHECK_TOLERANCE
        if not np.allclose(accelerations, expected, rtol=tolerance, atol=tolerance):
            raise InputError(
                f"{multibody.path} is not an acrobot of the paper's form under the given joint map "
                f"(accelerations differ by {np.max(np.abs(accelerations - expected)):.3g} rad/s²)"
            )

"""Drake's acrobot plants with qtoolkit's parameters: ``AcrobotPlant`` and ``MultibodyPlant``.

Drake's state is ``θ = (θ1, θ2, θ̇1, θ̇2)`` with θ1 from the downward vertical (upright at
θ = (π, 0)); conversions to and from the paper's x are in :mod:`qtoolkit.core.conventions` and
nowhere else. Functions here that take or return a state say which convention in their name.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import drake_theta_to_paper, paper_to_drake_theta
from qtoolkit.core.params import AcrobotParams


def drake_acrobot_urdf_path() -> Path:
    """Path of ``examples/acrobot/Acrobot.urdf`` inside the installed drake wheel (never edited)."""
    from pydrake.common import FindResourceOrThrow

    return Path(FindResourceOrThrow("drake/examples/acrobot/Acrobot.urdf"))


def to_drake_params(params: AcrobotParams):
    """A ``pydrake.examples.AcrobotParams`` with the values of ``params`` (l2 is not one)."""
    from pydrake.examples import AcrobotParams as DrakeAcrobotParams

    drake_params = DrakeAcrobotParams()
    drake_params.set_m1(params.m1)
    drake_params.set_m2(params.m2)
    drake_params.set_l1(params.l1)
    drake_params.set_lc1(params.lc1)
    drake_params.set_lc2(params.lc2)
    drake_params.set_Ic1(params.I1)
    drake_params.set_Ic2(params.I2)
    drake_params.set_b1(params.b1)
    drake_params.set_b2(params.b2)
    drake_params.set_gravity(params.g)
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

    def _set_theta(self, theta: NDArray[np.float64]) -> None:
        self.context.SetContinuousState(theta)

    def mass_matrix_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """M at paper states x (..., 4) → (..., 2, 2). (Same matrix in both conventions.)"""
        theta = paper_to_drake_theta(np.asarray(x, dtype=float))
        out = np.empty(theta.shape[:-1] + (2, 2))
        for index in np.ndindex(theta.shape[:-1]):
            self._set_theta(theta[index])
            out[index] = self.plant.MassMatrix(self.context)
        return out

    def dynamics_bias_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """Drake's ``DynamicsBiasTerm`` (h + φ + B q̇ in Drake's sign) at paper states → (..., 2)."""
        theta = paper_to_drake_theta(np.asarray(x, dtype=float))
        out = np.empty(theta.shape[:-1] + (2,))
        for index in np.ndindex(theta.shape[:-1]):
            self._set_theta(theta[index])
            out[index] = self.plant.DynamicsBiasTerm(self.context)
        return out

    def xdot_paper(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """Time derivatives at paper states and elbow torques u, in the paper's convention."""
        theta = paper_to_drake_theta(np.asarray(x, dtype=float))
        torque = np.broadcast_to(np.asarray(u, dtype=float), theta.shape[:-1])
        out = np.empty(theta.shape)
        for index in np.ndindex(theta.shape[:-1]):
            self._set_theta(theta[index])
            self._input_port.FixValue(self.context, [float(torque[index])])
            derivatives = self.plant.EvalTimeDerivatives(self.context).CopyToVector()
            out[index] = derivatives  # rates: d/dt θ = d/dt x component-wise
        return out


class DrakeMultibodyEvaluator:
    """A ``MultibodyPlant`` (continuous time) parsed from a URDF, evaluated at its own joint angles.

    A root link that the URDF leaves free is welded to the world (Drake would otherwise give it
    a floating joint); Drake's own ``Acrobot.urdf`` welds its base itself. The caller converts
    paper states with a :class:`qtoolkit.core.conventions.JointAngleMap`. Joint damping declared in
    the URDF is part of MultibodyPlant's dynamics (unlike Pinocchio's).
    """

    def __init__(self, urdf_path: str | Path) -> None:
        from pydrake.math import RigidTransform
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant

        self.plant = MultibodyPlant(time_step=0.0)
        (instance,) = Parser(self.plant).AddModels(str(urdf_path))
        jointed = {
            self.plant.get_joint(index).child_body().index()
            for index in self.plant.GetJointIndices(instance)
        }
        for body_index in self.plant.GetBodyIndices(instance):
            if body_index not in jointed:
                self.plant.WeldFrames(
                    self.plant.world_frame(), self.plant.get_body(body_index).body_frame(), RigidTransform()
                )
        self.plant.Finalize()
        self.context = self.plant.CreateDefaultContext()

    def set_state(self, q: ArrayLike, v: ArrayLike) -> None:
        """Set the URDF joint angles q and rates v."""
        self.plant.SetPositions(self.context, np.asarray(q, dtype=float))
        self.plant.SetVelocities(self.context, np.asarray(v, dtype=float))

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q) in the URDF's joint coordinates."""
        self.set_state(q, np.zeros(self.plant.num_velocities()))
        return self.plant.CalcMassMatrix(self.context)

    def bias(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """C(q, v) v, the centrifugal and Coriolis terms (Drake's ``CalcBiasTerm``)."""
        self.set_state(q, v)
        return self.plant.CalcBiasTerm(self.context)

    def gravity_generalized_force(self, q: ArrayLike) -> NDArray[np.float64]:
        """τ_g(q) in Drake's sign, M v̇ + C v = τ_g + τ: so τ_g = −φ."""
        self.set_state(q, np.zeros(self.plant.num_velocities()))
        return self.plant.CalcGravityGeneralizedForces(self.context)

    def time_derivatives(
        self, q: ArrayLike, v: ArrayLike, u: float, *, actuated_velocity_index: int = 1
    ) -> NDArray[np.float64]:
        """(q̇, v̇) with elbow torque u (URDF damping included).

        A URDF with one actuator takes u on it; one without actuators (example-robot-data's
        double pendulums declare no transmission) gets u as an applied generalized force on
        velocity ``actuated_velocity_index``.
        """
        self.set_state(q, v)
        if self.plant.num_actuators() == 1:
            self.plant.get_actuation_input_port().FixValue(self.context, [float(u)])
        elif self.plant.num_actuators() == 0:
            force = np.zeros(self.plant.num_velocities())
            force[actuated_velocity_index] = float(u)
            self.plant.get_applied_generalized_force_input_port().FixValue(self.context, force)
        else:
            raise ValueError(f"expected at most one actuator, the URDF declares {self.plant.num_actuators()}")
        return self.plant.EvalTimeDerivatives(self.context).CopyToVector()


def paper_state_from_drake_log(theta_samples: ArrayLike) -> NDArray[np.float64]:
    """Convert logged Drake states, shape (4, N) as ``LogVectorOutput`` gives, to paper (N, 4)."""
    return drake_theta_to_paper(np.asarray(theta_samples, dtype=float).T)

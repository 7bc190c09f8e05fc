r"""A robot's equations of motion in its own joint coordinates, computed by three independent engines.

For a URDF's serial chain of one-degree-of-freedom joints (:func:`qtoolkit.robots.urdf_io.serial_joints`)
with joint coordinates q (angles [rad], displacements [m]) and rates v, each engine gives

.. math::

    M(q)\,\ddot q + \underbrace{C(q, v)\,v + D\,v}_{\text{bias}} + \underbrace{\partial V/\partial q}_{\text{gravity}} = \tau,

the kinetic energy T(q, v) and the potential energy V(q) (each engine's own zero), and the
accelerations q̈(q, v, τ) of its forward dynamics, D the URDF's viscous joint damping:

``pinocchio``
    ``crba``, ``rnea``, ``computeGeneralizedGravity``, ``aba`` (damping folded into τ, which
    Pinocchio does not apply itself), ``computeKineticEnergy``/``computePotentialEnergy``.
``drake_multibody``
    a continuous ``MultibodyPlant`` (``CalcMassMatrix``, ``CalcBiasTerm``,
    ``CalcGravityGeneralizedForces``, ``EvalTimeDerivatives`` with its own damping, energies).
``mujoco``
    MuJoCo's ``mj_fullM``, ``qfrc_bias``, ``qfrc_passive``, ``qacc`` and energies
    (:mod:`qtoolkit.robots.mujoco_adapter`).

They share nothing but the URDF file, so their agreement (to rounding, ~1e-12 relative) is the
evidence that each computed what it claims; :func:`engine_agreement` measures it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.robots.urdf_io import ChainJoint, UrdfDocument, read_urdf, serial_joints, transmission_joint_names

__all__ = ["ENGINES", "ChainRobot", "JointSpaceTerms", "create_engines", "engine_agreement", "engine_versions", "evaluate_engines"]

#: The engines, in the order tables list them; the first is the reference the others are measured against.
ENGINES = ("pinocchio", "drake_multibody", "mujoco")


@dataclass(frozen=True)
class ChainRobot:
    """A URDF's serial chain: its joints in order, which one is actuated, and the gravity used.

    ``actuation`` says where the actuated joint came from: ``transmission`` (the URDF declares
    exactly one) or ``assumed`` (none declared: the last joint, as for example-robot-data's
    double pendulums, whose files declare no actuators).
    """

    path: Path
    document: UrdfDocument
    joints: tuple[ChainJoint, ...]
    actuated: int
    actuation: str
    gravity: float

    @classmethod
    def from_urdf(cls, path: str | Path, *, gravity: float) -> "ChainRobot":
        document = read_urdf(path)
        joints = serial_joints(document)
        names = [joint.name for joint in joints]
        declared = transmission_joint_names(document)
        if len(declared) > 1:
            raise InputError(f"{document.path}: declares {len(declared)} actuated joints ({', '.join(declared)}); "
                             "a derivation has one input")
        if declared and declared[0] not in names:
            raise InputError(f"{document.path}: the actuated joint {declared[0]!r} is not a moving joint of the chain")
        actuated, actuation = (names.index(declared[0]), "transmission") if declared else (len(names) - 1, "assumed")
        if not (np.isfinite(gravity) and gravity >= 0):
            raise InputError(f"gravity must be a finite non-negative number of m/s², got {gravity!r}")
        return cls(Path(document.path), document, joints, actuated, actuation, float(gravity))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(joint.name for joint in self.joints)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        return tuple(joint.kind for joint in self.joints)

    @property
    def n(self) -> int:
        return len(self.joints)


@dataclass(frozen=True)
class JointSpaceTerms:
    """The terms at N joint states, in joint coordinates: M (N, n, n), bias = C v + D v (N, n),
    gravity = ∂V/∂q (N, n), accelerations at the given τ (N, n), T (N,), V (N,)."""

    mass_matrix: NDArray[np.float64]
    bias: NDArray[np.float64]
    gravity: NDArray[np.float64]
    accelerations: NDArray[np.float64]
    kinetic_energy: NDArray[np.float64]
    potential_energy: NDArray[np.float64]

    FIELDS = ("mass_matrix", "bias", "gravity", "accelerations", "kinetic_energy", "potential_energy")

    def take(self, indices) -> "JointSpaceTerms":
        """The terms at the states ``indices``."""
        return JointSpaceTerms(*(getattr(self, name)[indices] for name in self.FIELDS))

    @classmethod
    def concatenate(cls, parts: list["JointSpaceTerms"]) -> "JointSpaceTerms":
        """The terms of several state sets, one after the other."""
        return cls(*(np.concatenate([getattr(part, name) for part in parts]) for name in cls.FIELDS))


class _PinocchioEngine:
    def __init__(self, robot: ChainRobot) -> None:
        import pinocchio

        from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model

        self._pinocchio = pinocchio
        model = build_pinocchio_model(robot.document, gravity=robot.gravity)
        self.adapter = PinocchioAdapter(model)
        ids = [model.getJointId(name) for name in robot.joint_names]
        if any(index >= model.njoints for index in ids) or model.nv != robot.n:
            raise InputError(f"{robot.path}: Pinocchio's model does not have the chain's {robot.n} joints")
        self.velocity_indices = [model.joints[index].idx_v for index in ids]
        self.damping = np.asarray(model.damping, dtype=float)[self.velocity_indices]

    def _configuration(self, q):
        displacement = np.zeros(self.adapter.model.nv)
        displacement[self.velocity_indices] = q
        return self.adapter.integrate_from_neutral(displacement)

    def _velocity(self, v):
        out = np.zeros(self.adapter.model.nv)
        out[self.velocity_indices] = v
        return out

    def evaluate(self, q, v, tau):
        index = self.velocity_indices
        model, data, pinocchio = self.adapter.model, self.adapter.data, self._pinocchio
        rows = []
        for qi, vi, ti in zip(q, v, tau):
            configuration, velocity = self._configuration(qi), self._velocity(vi)
            mass = self.adapter.mass_matrix(configuration)[np.ix_(index, index)]
            damping = self.damping * vi
            bias = self.adapter.bias(configuration, velocity)[index] + damping
            gravity = self.adapter.gravity_torque(configuration)[index]
            applied = self._velocity(ti - damping)
            accelerations = self.adapter.forward_dynamics(configuration, velocity, applied)[index]
            kinetic = float(pinocchio.computeKineticEnergy(model, data, configuration, velocity))
            potential = float(pinocchio.computePotentialEnergy(model, data, configuration))
            rows.append((mass, bias, gravity, accelerations, kinetic, potential))
        return rows


class _DrakeEngine:
    def __init__(self, robot: ChainRobot) -> None:
        from qtoolkit.robots.drake_adapter import MultibodyChain

        self.chain = MultibodyChain(robot.path, robot.joint_names, gravity=robot.gravity)

    def evaluate(self, q, v, tau):
        chain = self.chain
        return [
            (chain.mass_matrix(qi), chain.coriolis(qi, vi) + chain.damping * vi, chain.gravity_torque(qi),
             chain.accelerations(qi, vi, ti), chain.kinetic_energy(qi, vi), chain.potential_energy(qi))
            for qi, vi, ti in zip(q, v, tau)
        ]


class _MujocoEngine:
    def __init__(self, robot: ChainRobot) -> None:
        from qtoolkit.robots.mujoco_adapter import MujocoChain

        self.chain = MujocoChain.from_urdf(robot.document, gravity=robot.gravity)
        if tuple(self.chain.joint_names) != robot.joint_names:
            raise InputError(f"{robot.path}: MuJoCo's joints {self.chain.joint_names} are not the chain's {robot.joint_names}")

    def evaluate(self, q, v, tau):
        chain = self.chain
        return [
            (chain.mass_matrix(qi), chain.coriolis(qi, vi) + chain.damping_force(vi), chain.gravity_torque(qi),
             chain.accelerations(qi, vi, ti), chain.kinetic_energy(qi, vi), chain.potential_energy(qi))
            for qi, vi, ti in zip(q, v, tau)
        ]


_ENGINE_CLASSES = {"pinocchio": _PinocchioEngine, "drake_multibody": _DrakeEngine, "mujoco": _MujocoEngine}


def engine_versions() -> dict[str, str]:
    """Each engine's package version."""
    import mujoco
    import pinocchio
    import pydrake

    drake_version = getattr(pydrake, "__version__", None)
    if drake_version is None:
        from importlib.metadata import version

        drake_version = version("drake")
    return {"pinocchio": pinocchio.__version__, "drake_multibody": drake_version, "mujoco": mujoco.__version__}


def create_engines(robot: ChainRobot, names: tuple[str, ...] = ENGINES) -> dict[str, object]:
    """The engines' models of ``robot``, loaded once (each refuses a URDF it cannot load with
    :class:`InputError`)."""
    return {name: _ENGINE_CLASSES[name](robot) for name in names}


def evaluate_engines(
    engines: dict[str, object], q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64],
) -> dict[str, JointSpaceTerms]:
    """Every engine's terms at the joint states (q, v) (each (N, n)) with generalized forces τ (N, n)."""
    q, v, tau = (np.atleast_2d(np.asarray(array, dtype=float)) for array in (q, v, tau))
    results = {}
    for name, engine in engines.items():
        rows = engine.evaluate(q, v, tau)
        columns = list(zip(*rows))
        results[name] = JointSpaceTerms(*(np.array(column, dtype=float) for column in columns))
    return results


def engine_agreement(results: dict[str, JointSpaceTerms], statistics) -> dict[str, dict[str, float]]:
    """Max relative difference of every other engine from the first, per field (``statistics(a, b)``
    returns (max abs, max rel) with b the reference). Potential energies are compared up to a
    constant (their zeros differ by engine)."""
    reference_name, *others = results
    reference = results[reference_name]
    out = {}
    for name in others:
        terms = results[name]
        row = {}
        for field in JointSpaceTerms.FIELDS:
            a, b = getattr(terms, field), getattr(reference, field)
            if field == "potential_energy":
                a, b = a - a.mean(), b - b.mean()
            row[field] = statistics(a, b)[1]
        out[name] = row
    return out

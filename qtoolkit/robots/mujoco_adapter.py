r"""The one adapter to MuJoCo: a URDF's serial chain of 1-DoF joints, evaluated in the URDF's joint coordinates.

:class:`MujocoChain` gives, in joint coordinates and joint order (see the shared conventions:
M(q) q̈ + C(q, v) v + D v + φ(q) = τ), the terms of a URDF's equations of motion as MuJoCo
computes them, so that they can be checked against Pinocchio's and Drake's.

The URDF is compiled by MuJoCo's own URDF importer (``mujoco.MjModel.from_xml_string``), not by
MJCF that qtoolkit writes: the importer reads the file independently of qtoolkit's code, which
is what a cross-check wants, and it can be made exact (``tests/test_mujoco_adapter.py`` shows
agreement with Pinocchio to rounding). Its pitfalls, and what is done about each:

* **inertias.** The importer reads ``<inertial>`` exactly: origin ``xyz``/``rpy`` and all six
  tensor entries go into MuJoCo's ``fullinertia``, which the compiler diagonalises into a
  principal frame (exact up to rounding). Compiler options that would *replace* declared values
  are pinned off in a ``<mujoco><compiler .../></mujoco>`` element inserted in memory
  (:data:`COMPILER_OPTIONS`): ``balanceinertia`` (would alter tensors violating the triangle
  inequality; :func:`qtoolkit.robots.urdf_io.validate_urdf` refuses those anyway),
  ``inertiafromgeom`` (would compute inertias from geometry), ``boundmass``/``boundinertia``,
  ``settotalmass``. A ``<mujoco>`` element of the file itself is replaced by this one.
* **geometry.** MuJoCo opens every mesh of ``<collision>`` (``discardvisual`` drops only
  ``<visual>``), so a missing ``package://`` mesh stops the load. Geometry does not enter the
  dynamics: ``<visual>`` and ``<collision>`` are removed from the text in memory, so the model has
  no geoms (hence no contacts, and nothing for ``inertiafromgeom`` to use).
* **static links.** The importer fuses links welded by fixed joints into their parent by
  default (``fusestatic``); it is turned off, so that every URDF link is one MuJoCo body and no
  inertias are recombined. A link named ``world`` *is* MuJoCo's world body; an implicit ``world``
  link (Drake's URDFs) is added in memory (:func:`qtoolkit.robots.urdf_io.with_world_link`) since
  the importer otherwise rejects the joint naming it. The root link is welded to the world.
  MuJoCo refuses a moving link without mass or inertia (Pinocchio accepts one): such a URDF
  raises :class:`~qtoolkit.core.errors.InputError` with MuJoCo's reason.
* **joints.** ``revolute`` and ``continuous`` become hinges, ``prismatic`` a slide, with the
  axis normalised (as Pinocchio does); ``floating`` and ``planar`` would silently become a free
  joint and three joints, so they are refused (:class:`~qtoolkit.core.errors.InputError`), as
  are branches, several roots and ``<mimic>`` joints. MuJoCo's joints are found by name
  (``jnt_qposadr``, ``jnt_dofadr``), never by assumed order.
* **limits.** The importer turns revolute/prismatic ``<limit>`` into limited joints, whose
  constraint forces would enter q̈ outside the range (example-robot-data's double pendulum
  declares ``lower = upper = 0``, which MuJoCo ignores with a warning on stderr and in a
  ``MUJOCO_LOG.TXT`` it writes to the working directory). ``<limit>`` is removed in memory and all constraints are disabled (``mjDSBL_CONSTRAINT``, :data:`DISABLED`):
  this adapter evaluates the unconstrained chain, like Pinocchio's ``aba``.
* **damping and friction.** ``<dynamics damping>`` is read into ``dof_damping`` and applied as the
  passive force −D v (unlike Pinocchio). ``<dynamics friction>`` becomes ``dof_frictionloss``,
  a constraint, hence disabled: dry friction is not part of qtoolkit's equations (nor of
  Pinocchio's). Armature and joint stiffness are never set by the importer; a model in which
  they are not zero is refused.
* **states.** Only ``mj_step`` checks a state (and resets the data, with a warning, when a value
  is not finite); ``mj_forward``, which the adapter calls, evaluates whatever it is given. Inputs
  that are not finite are refused (:class:`InputError`). Each evaluation starts from
  ``mj_resetData``, so no input of an earlier call (an applied force) leaks into the next.
* **signs and energies.** ``qfrc_bias`` is C(q, v) v + φ(q) with φ = +∂V/∂q (checked against the
  derivative of the potential energy in the tests); C v is ``qfrc_bias`` with gravity disabled
  (``mjDSBL_GRAVITY``), not a difference with the v = 0 bias, so it is not swamped by φ's
  rounding. ``mj_energyPos``/``mj_energyVel`` fill ``data.energy`` only when ``mjENBL_ENERGY``
  is enabled, which the adapter does. ``mj_energyPos`` counts static links welded to the world,
  which Pinocchio's potential energy leaves out: the two differ by a constant.
* **versions.** ``mj_fullM`` takes ``(model, data, dst)`` in MuJoCo 4 (4.0.1 is what the tests
  ran on) and ``(model, dst, qM)`` in earlier 3.x releases; both are handled.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from xml.etree import ElementTree

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.robots.urdf_io import UrdfDocument, validate_urdf, serial_joints, with_world_link

__all__ = ["COMPILER_OPTIONS", "DISABLED", "ENABLED", "MUJOCO_VERSION", "MujocoChain", "mujoco_urdf_text"]

#: Version of the installed MuJoCo Python package.
MUJOCO_VERSION: str = mujoco.__version__

#: Compiler options inserted into the URDF (as ``<mujoco><compiler .../></mujoco>``): every
#: declared inertia is taken as written (see the module docstring), one body per link, radians
#: (URDF's unit; the importer's default, pinned here).
COMPILER_OPTIONS = {
    "angle": "radian",
    "balanceinertia": "false",
    "inertiafromgeom": "false",
    "boundmass": "0",
    "boundinertia": "0",
    "settotalmass": "-1",
    "fusestatic": "false",
    "discardvisual": "true",
}

#: Disabled MuJoCo features: all constraints (joint limits, dry friction, contacts, equalities).
DISABLED = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
#: Enabled MuJoCo features: the energies in ``data.energy``.
ENABLED = int(mujoco.mjtEnableBit.mjENBL_ENERGY)

#: URDF joint types of the chain's 1-DoF joints, and the kind each one is reported as.
#: The MuJoCo joint type each kind must compile to.
_MUJOCO_TYPE_OF_KIND = {"revolute": mujoco.mjtJoint.mjJNT_HINGE, "prismatic": mujoco.mjtJoint.mjJNT_SLIDE}


def mujoco_urdf_text(document: UrdfDocument) -> str:
    """The URDF text that MuJoCo compiles: the document with the in-memory repairs of the module docstring.

    An implicit ``world`` link added, ``<visual>``/``<collision>`` and ``<limit>`` removed, and the
    file's ``<mujoco>`` element replaced by one holding :data:`COMPILER_OPTIONS`.
    """
    root = ElementTree.fromstring(with_world_link(document))
    for element in root.findall("mujoco"):
        root.remove(element)
    for link in root.findall("link"):
        for element in link.findall("visual") + link.findall("collision"):
            link.remove(element)
    for joint in root.findall("joint"):
        for element in joint.findall("limit"):
            joint.remove(element)
    extension = ElementTree.Element("mujoco")
    ElementTree.SubElement(extension, "compiler", COMPILER_OPTIONS)
    root.insert(0, extension)
    return ElementTree.tostring(root, encoding="unicode")


def _one_line_reason(error: Exception) -> str:
    """MuJoCo's multi-line compiler message as one line (line numbers refer to the rewritten text: dropped)."""
    lines = [re.sub(r",\s*line \d+", "", line).strip() for line in str(error).splitlines()]
    return "; ".join(line for line in lines if line)


def _compile(document: UrdfDocument) -> mujoco.MjModel:
    try:
        return mujoco.MjModel.from_xml_string(mujoco_urdf_text(document))
    except ValueError as error:
        raise InputError(f"MuJoCo could not compile {document.path}: {_one_line_reason(error)}") from None


def _dense_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> NDArray[np.float64]:
    dense = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, dense)  # MuJoCo 4's signature
    except TypeError:
        mujoco.mj_fullM(model, dense, data.qM)
    return dense


class MujocoChain:
    """A MuJoCo model of a URDF's serial chain of 1-DoF joints, evaluated in the URDF's joint coordinates.

    Build it with :meth:`from_urdf`. Inputs q, v, τ and outputs are length-n arrays in the
    order of :attr:`joint_names`; outputs are copies.

    Attributes
    ----------
    joint_names : tuple of str
        URDF names of the 1-DoF joints in chain order from the base.
    joint_kinds : tuple of str
        ``"revolute"`` (revolute or continuous: angle [rad]) or ``"prismatic"`` (displacement [m]).
    damping : (n,) ndarray
        Viscous damping D [N·m·s/rad or N·s/m] from URDF ``<dynamics damping>``, as MuJoCo holds it.
    path : Path
        The URDF.
    model : mujoco.MjModel
    data : mujoco.MjData
        Workspace of every evaluation (reset by each call).
    """

    def __init__(self, model: mujoco.MjModel, joint_names: tuple[str, ...], joint_kinds: tuple[str, ...],
                 *, path: Path) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.joint_names = joint_names
        self.joint_kinds = joint_kinds
        self.path = path
        joints = [model.joint(name) for name in joint_names]
        self._qpos_indices = np.array([int(joint.qposadr[0]) for joint in joints])
        self._dof_indices = np.array([int(joint.dofadr[0]) for joint in joints])

    @property
    def damping(self) -> NDArray[np.float64]:
        """D (n,): MuJoCo's ``dof_damping`` of the chain's joints (a copy)."""
        return np.array(self.model.dof_damping[self._dof_indices], dtype=float)

    @classmethod
    def from_urdf(cls, document: UrdfDocument, *, gravity: float) -> MujocoChain:
        """Compile ``document`` with MuJoCo's URDF importer (see the module docstring); gravity [m/s²] along −z.

        Raises :class:`InputError` (one line) when the inertias are invalid, when the URDF is not
        a serial chain of 1-DoF joints (checked before MuJoCo sees it, since MuJoCo would compile
        a floating or planar joint or a branch), or when MuJoCo rejects it (with MuJoCo's reason).
        """
        gravity = float(gravity)
        if not math.isfinite(gravity):
            raise InputError(f"gravity must be finite, got {gravity} m/s²")
        validate_urdf(document)
        chain = serial_joints(document)
        joint_names, joint_kinds = tuple(j.name for j in chain), tuple(j.kind for j in chain)
        model = _compile(document)
        where = f"MuJoCo's model of {document.path}"
        compiled = [model.joint(index).name for index in range(model.njnt)]
        if sorted(compiled) != sorted(joint_names) or model.nq != len(joint_names) or model.nv != len(joint_names):
            raise InputError(f"{where} has joints {compiled}, expected the URDF's {list(joint_names)}")
        for name, kind in zip(joint_names, joint_kinds):
            if model.jnt_type[model.joint(name).id] != _MUJOCO_TYPE_OF_KIND[kind]:
                raise InputError(f"{where}: joint {name!r} did not compile to a {kind} joint")
        for field, values in (("armature", model.dof_armature), ("stiffness", model.jnt_stiffness),
                              ("gravcomp", model.body_gravcomp)):
            if np.any(values != 0.0):
                raise InputError(f"{where} has nonzero {field} {values.tolist()}; the URDF declares none")
        model.opt.gravity[:] = (0.0, 0.0, -gravity)
        model.opt.disableflags |= DISABLED
        model.opt.enableflags |= ENABLED
        return cls(model, joint_names, joint_kinds, path=document.path)

    # -- evaluation --------------------------------------------------------------------------------

    def _vector(self, values: ArrayLike, name: str) -> NDArray[np.float64]:
        vector = np.asarray(values, dtype=float)
        if vector.shape != (len(self.joint_names),):
            raise InputError(f"{name} must have shape ({len(self.joint_names)},) for joints "
                             f"{', '.join(self.joint_names)}; got {vector.shape}")
        if not np.all(np.isfinite(vector)):
            raise InputError(f"{name} must be finite, got {vector.tolist()}")
        return vector

    def _forward(self, q: ArrayLike, v: ArrayLike | None = None, tau: ArrayLike | None = None,
                 *, gravity: bool = True) -> mujoco.MjData:
        """Reset the data, set the state and applied forces, run ``mj_forward``; the data it filled."""
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[self._qpos_indices] = self._vector(q, "q")
        if v is not None:
            data.qvel[self._dof_indices] = self._vector(v, "v")
        if tau is not None:
            data.qfrc_applied[self._dof_indices] = self._vector(tau, "tau")
        gravity_bit = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
        if not gravity:
            model.opt.disableflags |= gravity_bit
        try:
            mujoco.mj_forward(model, data)
        finally:
            model.opt.disableflags &= ~gravity_bit
        return data

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q), dense from MuJoCo's ``qM`` (``mj_fullM``)."""
        data = self._forward(q)
        return _dense_mass_matrix(self.model, data)[np.ix_(self._dof_indices, self._dof_indices)]

    def coriolis(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """C(q, v) v: ``qfrc_bias`` with gravity disabled (no gravity, no damping)."""
        return np.array(self._forward(q, v, gravity=False).qfrc_bias[self._dof_indices])

    def gravity_torque(self, q: ArrayLike) -> NDArray[np.float64]:
        """φ(q) = +∂V/∂q: ``qfrc_bias`` at v = 0."""
        return np.array(self._forward(q).qfrc_bias[self._dof_indices])

    def damping_force(self, v: ArrayLike) -> NDArray[np.float64]:
        """D v, the force that damping subtracts: −``qfrc_passive`` at rates v (independent of q; q = 0)."""
        data = self._forward(np.zeros(len(self.joint_names)), v)
        return -np.array(data.qfrc_passive[self._dof_indices])

    def accelerations(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        r"""q̈ = M⁻¹(τ − C v − D v − φ), with τ applied as ``qfrc_applied`` (``qacc``; no constraints)."""
        return np.array(self._forward(q, v, tau).qacc[self._dof_indices])

    def kinetic_energy(self, q: ArrayLike, v: ArrayLike) -> float:
        """½ vᵀ M(q) v [J] (``mj_energyVel``)."""
        return float(self._forward(q, v).energy[1])

    def potential_energy(self, q: ArrayLike) -> float:
        """V(q) = Σ m g z over the bodies' centres of mass [J] (``mj_energyPos``).

        Static links welded to the world count too (Pinocchio's ``computePotentialEnergy`` leaves
        them out): the two differ by a constant.
        """
        return float(self._forward(q).energy[0])

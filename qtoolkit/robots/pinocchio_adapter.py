r"""Pinocchio models of planar two-link acrobots loaded from URDF, in the paper's coordinates.

:class:`PinocchioAcrobot` loads any planar two-link serial URDF whose elbow is the one actuated
revolute (or continuous) joint: the bundled ``urdf/acrobot_table1.urdf``, Drake's
``examples/acrobot/Acrobot.urdf`` and example-robot-data's double pendulums (see
:data:`ROBOTS`). From the loaded model it gives M(q), h(q, q̇), φ(q), f(x) and g(x) in the
paper's convention, and it *identifies* what the paper assumes:

* the :class:`~qtoolkit.core.conventions.JointAngleMap` between the URDF's joint angles and the
  paper's (x1, x2), from the geometry at the zero configuration (:func:`identify_planar_geometry`);
* the lumped constants c1–c5 by least squares on M and φ over sample states, h as a check
  (:func:`fit_lumped_constants`);
* physical :class:`~qtoolkit.core.params.AcrobotParams` from the links' inertias;
* whether the robot belongs to the paper's model class (:class:`ModelClassVerdict`).

Pinocchio conventions and pitfalls this module relies on (each one is tested in
``tests/test_pinocchio_bridge.py``):

* ``crba`` computes M(q). The C++ algorithm fills only the upper triangle; pin's Python binding
  symmetrises before returning. The bridge symmetrises from the upper triangle itself, so it does
  not depend on which one it gets.
* ``computeGeneralizedGravity`` returns +∂V/∂q, i.e. φ of M q̈ + h + φ = τ (Drake's
  ``CalcGravityGeneralizedForces`` has the opposite sign); ``rnea(q, v, 0)`` = h + φ, so
  h = rnea(q, v, 0) − φ.
* ``<dynamics damping>`` is parsed into ``model.damping`` but *not* applied by ``rnea``/``aba``;
  the bridge adds −B q̇ itself where asked (``include_damping=True``).
* derivative algorithms (``computeABADerivatives`` …) return arrays that alias ``data``: the next
  call overwrites them. The bridge copies them.
* continuous joints have nq = 2 (cos θ, sin θ); angles become configurations through
  ``pinocchio.integrate(model, neutral, angles)``.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from importlib import metadata
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import JointAngleMap, wrap_angle
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams, LumpedConstants
from qtoolkit.robots.urdf_io import UrdfDocument, parse_urdf_text, read_urdf, with_world_link

#: Angles [rad] below which a geometric departure from the paper's model class counts as none.
#: It matches the cross-check's relative tolerance: a departure of ε rad changes the dynamics
#: by a relative ~ε.
MODEL_CLASS_TOLERANCE = 1e-9
#: The joint axes must be parallel to within this angle [rad], else the URDF is refused.
PARALLEL_AXES_TOLERANCE = 1e-9
#: Samples (seeded) on which c1–c5 are identified when a model is loaded.
IDENTIFICATION_SAMPLES = 64
IDENTIFICATION_SEED = 20240611

_MOVABLE_TYPES = ("revolute", "continuous")
_EXAMPLE_ROBOT_DATA_URDF_DIR = "cmeel.prefix/share/example-robot-data/robots/double_pendulum_description/urdf"


# -- named robots --------------------------------------------------------------------------------


def example_robot_data_urdf_path(filename: str) -> Path:
    """A double-pendulum URDF of the installed ``example-robot-data`` distribution."""
    try:
        distribution = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise InputError("example-robot-data is not installed (pip install example-robot-data)") from None
    path = Path(distribution.locate_file(f"{_EXAMPLE_ROBOT_DATA_URDF_DIR}/{filename}"))
    if not path.is_file():
        raise InputError(f"example-robot-data has no {filename} (looked for {path})")
    return path


def _bundled() -> Path:
    from qtoolkit.robots.urdf_gen import bundled_urdf_path

    return bundled_urdf_path()


def _drake() -> Path:
    from qtoolkit.robots.drake_adapter import drake_acrobot_urdf_path

    return drake_acrobot_urdf_path()


@dataclass(frozen=True)
class RobotEntry:
    """A robot that ``--robot NAME`` can name: a description and where its URDF is found."""

    description: str
    locate: Callable[[], Path]


#: The robots known by name. ``table1`` is an alias of ``bundled``.
ROBOTS: dict[str, RobotEntry] = {
    "bundled": RobotEntry("the paper's Table I acrobot, urdf/acrobot_table1.urdf", _bundled),
    "drake_acrobot": RobotEntry("Drake's examples/acrobot/Acrobot.urdf (inside the drake wheel)", _drake),
    "double_pendulum": RobotEntry(
        "example-robot-data double_pendulum.urdf", lambda: example_robot_data_urdf_path("double_pendulum.urdf")
    ),
    "double_pendulum_continuous": RobotEntry(
        "example-robot-data double_pendulum_continuous.urdf",
        lambda: example_robot_data_urdf_path("double_pendulum_continuous.urdf"),
    ),
    "double_pendulum_simple": RobotEntry(
        "example-robot-data double_pendulum_simple.urdf",
        lambda: example_robot_data_urdf_path("double_pendulum_simple.urdf"),
    ),
}
ROBOT_ALIASES = {"table1": "bundled"}


def robot_names() -> tuple[str, ...]:
    """Names accepted by :func:`robot_urdf_path` (aliases included)."""
    return (*ROBOTS, *ROBOT_ALIASES)


def canonical_robot_name(name: str) -> str:
    """Resolve an alias; :class:`InputError` naming the known robots for an unknown name."""
    name = ROBOT_ALIASES.get(name, name)
    if name not in ROBOTS:
        raise InputError(f"unknown robot {name!r}; known robots: {', '.join(robot_names())}")
    return name


def robot_urdf_path(name: str) -> Path:
    """The URDF of a named robot (see :data:`ROBOTS`)."""
    return ROBOTS[canonical_robot_name(name)].locate()


# -- checks on the URDF text -----------------------------------------------------------------------


def _float_attribute(element, attribute: str, where: str, default: float | None = None) -> float:
    text = element.get(attribute) if element is not None else None
    if text is None:
        if default is None:
            raise InputError(f"{where}: missing attribute {attribute!r}")
        return default
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {attribute}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {attribute}={text!r} is not finite")
    return value


def _check_inertials(document: UrdfDocument) -> None:
    """Every ``<inertial>``: mass ≥ 0, inertia tensor physically valid (as Drake demands)."""
    for link in document.root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{document.path}: link {link.get('name')!r}"
        mass = _float_attribute(inertial.find("mass"), "value", f"{where} <mass>", default=0.0)
        if mass < 0:
            raise InputError(f"{where} has a negative mass ({mass} kg)")
        inertia = inertial.find("inertia")
        names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        values = {name: _float_attribute(inertia, name, f"{where} <inertia>", default=0.0) for name in names}
        for name in ("ixx", "iyy", "izz"):
            if values[name] < 0:
                raise InputError(f"{where} has a negative moment of inertia {name} = {values[name]} kg·m²")
        tensor = np.array(
            [
                [values["ixx"], values["ixy"], values["ixz"]],
                [values["ixy"], values["iyy"], values["iyz"]],
                [values["ixz"], values["iyz"], values["izz"]],
            ]
        )
        principal = np.linalg.eigvalsh(tensor)
        slack = 1e-12 * max(float(np.max(np.abs(principal))), 1e-300)
        if principal[0] < -slack or principal[2] > principal[0] + principal[1] + slack:
            raise InputError(
                f"{where} has a physically invalid inertia (principal moments "
                f"{', '.join(f'{p:.6g}' for p in principal)} kg·m² must be ≥ 0 and satisfy the "
                "triangle inequality)"
            )


def _movable_joints(document: UrdfDocument) -> list:
    joints = document.root.findall("joint")
    movable = [joint for joint in joints if joint.get("type") != "fixed"]
    described = ", ".join(f"{joint.get('name')!r} ({joint.get('type')})" for joint in movable) or "none"
    wrong_type = [joint for joint in movable if joint.get("type") not in _MOVABLE_TYPES]
    if wrong_type or len(movable) != 2:
        raise InputError(
            f"{document.path}: qtoolkit needs exactly two revolute or continuous joints (shoulder, "
            f"elbow) and otherwise fixed joints; found movable joints: {described}"
        )
    return movable


def _actuated_joint_names(document: UrdfDocument) -> list[str]:
    names = []
    for transmission in document.root.findall("transmission"):
        for joint in transmission.findall("joint"):
            if joint.get("name"):
                names.append(joint.get("name"))
    return names


@contextmanager
def _native_stderr_captured():
    """Capture what C++ code (urdfdom's console_bridge) writes to file descriptor 2.

    urdfdom reports *why* a URDF is invalid only on stderr, and Pinocchio then raises a generic
    ValueError; capturing lets the bridge put the reason in one InputError line instead.
    """
    captured: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.append(sink.read().decode("utf-8", errors="replace"))


def build_pinocchio_model(document: UrdfDocument):
    """``pinocchio.Model`` of a URDF document (fixed base; an implicit ``world`` link added in memory).

    Raises :class:`InputError` with urdfdom's own reason when the URDF is rejected.
    """
    import pinocchio

    text = with_world_link(document)
    try:
        with _native_stderr_captured() as messages:
            model = pinocchio.buildModelFromXML(text)
    except (ValueError, RuntimeError) as error:
        lines = [line.strip() for line in "".join(messages).splitlines() if line.strip().startswith("Error:")]
        reason = lines[0].removeprefix("Error:").strip() if lines else str(error).strip()
        raise InputError(f"Pinocchio could not build a model from {document.path}: {reason}") from None
    return model


# -- geometry and the paper's model class -----------------------------------------------------------


def _unit(vector: NDArray[np.float64]) -> NDArray[np.float64]:
    return vector / np.linalg.norm(vector)


def _in_plane(vector: NDArray[np.float64], axis: NDArray[np.float64]) -> NDArray[np.float64]:
    return vector - np.dot(vector, axis) * axis


def _signed_angle(start: NDArray[np.float64], end: NDArray[np.float64], axis: NDArray[np.float64]) -> float:
    """Angle [rad] from ``start`` to ``end`` (both ⟂ axis), positive about ``axis``."""
    return float(math.atan2(np.dot(axis, np.cross(start, end)), np.dot(start, end)))


@dataclass(frozen=True)
class PlanarGeometry:
    """World-frame geometry of the two links at the zero joint configuration (Pinocchio's neutral).

    Vectors are 3-vectors in the world frame [m]; ``axis`` is the shoulder axis (unit),
    ``upward`` the unit vector against gravity's component in the plane of motion.
    """

    axis: NDArray[np.float64]
    elbow_axis: NDArray[np.float64]
    gravity: NDArray[np.float64]
    upward: NDArray[np.float64]
    shoulder: NDArray[np.float64]
    elbow: NDArray[np.float64]
    centre1: NDArray[np.float64]
    centre2: NDArray[np.float64]
    masses: tuple[float, float]
    axis_inertias: tuple[float, float]
    joint_names: tuple[str, str]
    link_names: tuple[str, str]

    @property
    def joint_line(self) -> NDArray[np.float64]:
        """Shoulder → elbow, projected on the plane of motion."""
        return _in_plane(self.elbow - self.shoulder, self.axis)

    @property
    def centre1_in_plane(self) -> NDArray[np.float64]:
        """Shoulder → link 1's centre of mass, in the plane of motion."""
        return _in_plane(self.centre1 - self.shoulder, self.axis)

    @property
    def centre2_in_plane(self) -> NDArray[np.float64]:
        """Elbow → link 2's centre of mass, in the plane of motion."""
        return _in_plane(self.centre2 - self.elbow, self.axis)

    @property
    def elbow_sign(self) -> float:
        """+1 when the elbow axis points like the shoulder axis, −1 when opposite."""
        return 1.0 if float(np.dot(self.axis, self.elbow_axis)) > 0 else -1.0

    @property
    def in_plane_gravity(self) -> float:
        """|component of gravity perpendicular to the joint axis| [m/s²]: the model's g."""
        return float(np.linalg.norm(_in_plane(self.gravity, self.axis)))

    def link1_centre_angle(self) -> float:
        """Signed angle [rad] from link 1's joint-to-joint line to its centre of mass (0 if at the joint)."""
        centre = self.centre1_in_plane
        if np.linalg.norm(centre) == 0.0:
            return 0.0
        return _signed_angle(_unit(self.joint_line), _unit(centre), self.axis)

    def link1_centre_offset(self) -> float:
        """Distance [m] of link 1's centre of mass from its joint-to-joint line, in the plane."""
        line = _unit(self.joint_line)
        return float(abs(np.dot(self.axis, np.cross(line, self.centre1_in_plane))))

    def link2_centre_angle(self) -> float:
        """Signed angle [rad] from link 1's joint line to link 2's centre of mass, at elbow angle 0."""
        centre = self.centre2_in_plane
        if np.linalg.norm(centre) == 0.0:
            return 0.0
        return _signed_angle(_unit(self.joint_line), _unit(centre), self.axis)

    def gravity_tilt(self) -> float:
        """Angle [rad] between the joint axis and the horizontal plane (0 for a vertical plane of motion)."""
        norm = float(np.linalg.norm(self.gravity))
        if norm == 0.0:
            return 0.0
        return float(math.asin(min(1.0, abs(float(np.dot(self.gravity, self.axis))) / norm)))

    def along_axis_offsets(self) -> dict[str, float]:
        """Offsets [m] along the joint axis (irrelevant for planar dynamics)."""
        return {
            "elbow": float(np.dot(self.elbow - self.shoulder, self.axis)),
            "link1_centre": float(np.dot(self.centre1 - self.shoulder, self.axis)),
            "link2_centre": float(np.dot(self.centre2 - self.elbow, self.axis)),
        }

    def joint_angle_map(self) -> JointAngleMap:
        """The URDF joint angles' map to the paper's angles.

        The paper's positive sense of rotation is taken to be the shoulder axis's (a mirror image
        has the same dynamics with u → −u). x1 = 0 when link 1's joint-to-joint line points up,
        x2 = 0 when link 2's centre of mass lies on the continuation of that line — the paper's
        model class has link 2's axis through its centre of mass, so any angle link 2's centre of
        mass makes at a URDF elbow angle of 0 is an offset, not a departure.
        """
        line = _unit(self.joint_line)
        shoulder_angle_at_zero = _signed_angle(self.upward, line, self.axis)
        elbow_sign = self.elbow_sign
        offset1 = float(wrap_angle(-shoulder_angle_at_zero))
        offset2 = float(wrap_angle(-elbow_sign * self.link2_centre_angle()))
        return JointAngleMap(sign=(1.0, elbow_sign), offset=(offset1, offset2))


def identify_planar_geometry(model, document: UrdfDocument) -> PlanarGeometry:
    """Read the geometry from a Pinocchio model (its two joints in series) at zero joint angles."""
    import pinocchio

    if model.nv != 2 or model.njoints != 3:
        raise InputError(f"{document.path}: expected a model with two one-degree-of-freedom joints, got nv = {model.nv}")
    if model.parents[2] != 1:
        raise InputError(
            f"{document.path}: joints {model.names[1]!r} and {model.names[2]!r} are not in series "
            "(the elbow must move with link 1)"
        )
    data = model.createData()
    neutral = pinocchio.neutral(model)
    pinocchio.forwardKinematics(model, data, neutral)
    pinocchio.computeJointJacobians(model, data, neutral)
    axes = []
    for joint in (1, 2):
        jacobian = pinocchio.getJointJacobian(model, data, joint, pinocchio.ReferenceFrame.WORLD)
        angular = np.array(jacobian[3:, model.joints[joint].idx_v], dtype=float)
        if np.linalg.norm(angular) < 1e-12:
            raise InputError(f"{document.path}: joint {model.names[joint]!r} does not rotate")
        axes.append(_unit(angular))
    angle_between = float(math.atan2(np.linalg.norm(np.cross(axes[0], axes[1])), abs(np.dot(axes[0], axes[1]))))
    if angle_between > PARALLEL_AXES_TOLERANCE:
        raise InputError(
            f"{document.path}: joint axes are not parallel ({angle_between:.6g} rad between "
            f"{model.names[1]!r} axis {np.round(axes[0], 6).tolist()} and {model.names[2]!r} axis "
            f"{np.round(axes[1], 6).tolist()}); qtoolkit needs a planar acrobot"
        )
    axis = axes[0]
    gravity = np.array(model.gravity.linear, dtype=float)
    in_plane_gravity = _in_plane(gravity, axis)
    if np.linalg.norm(in_plane_gravity) == 0.0:
        raise InputError(f"{document.path}: gravity has no component in the plane of motion")
    centres, masses, inertias, links = [], [], [], []
    for joint in (1, 2):
        body = model.inertias[joint]
        placement = data.oMi[joint]
        if body.mass <= 0:
            raise InputError(
                f"{document.path}: the body moved by joint {model.names[joint]!r} has non-positive mass "
                f"({body.mass} kg)"
            )
        centres.append(np.array(placement.act(np.array(body.lever)), dtype=float))
        axis_local = placement.rotation.T @ axis
        moment = float(axis_local @ np.array(body.inertia) @ axis_local)
        if moment <= 0:
            raise InputError(
                f"{document.path}: the body moved by joint {model.names[joint]!r} has non-positive "
                f"moment of inertia about its centre of mass and the joint axis ({moment} kg·m²)"
            )
        masses.append(float(body.mass))
        inertias.append(moment)
        frame_names = [frame.name for frame in model.frames if frame.parentJoint == joint and frame.type == pinocchio.FrameType.BODY]
        links.append(frame_names[0] if frame_names else model.names[joint])
    geometry = PlanarGeometry(
        axis=axis,
        elbow_axis=axes[1],
        gravity=gravity,
        upward=-_unit(in_plane_gravity),
        shoulder=np.array(data.oMi[1].translation, dtype=float),
        elbow=np.array(data.oMi[2].translation, dtype=float),
        centre1=centres[0],
        centre2=centres[1],
        masses=(masses[0], masses[1]),
        axis_inertias=(inertias[0], inertias[1]),
        joint_names=(str(model.names[1]), str(model.names[2])),
        link_names=(links[0], links[1]),
    )
    if np.linalg.norm(geometry.joint_line) < 1e-12:
        raise InputError(f"{document.path}: the elbow axis coincides with the shoulder axis (l1 = 0)")
    return geometry


@dataclass(frozen=True)
class ModelClassVerdict:
    """Does the robot belong to the paper's model class, and by how much does it depart?

    The class: planar (parallel joint axes — checked on loading — and gravity perpendicular to
    them), two revolute joints with the elbow actuated, each link's centre of mass on its axis
    in the plane of motion. Link 1's axis is its joint-to-joint line; link 2's axis is *defined*
    by its centre of mass, so link 2 cannot depart (its angle at elbow angle 0 is absorbed into
    the joint angle map). Offsets along the joint axis and products of inertia do not enter
    planar dynamics and are reported as details only.

    ``departure`` holds the size of each departure (angles in rad, distances in m);
    ``fits`` is true when every angle is at most ``tolerance`` rad and c1–c5 reproduce Pinocchio's
    M, h and φ to a relative ``tolerance``.
    """

    fits: bool
    tolerance: float
    departure: dict[str, float]
    details: dict[str, object]
    reasons: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        return {
            "fits": self.fits,
            "tolerance": self.tolerance,
            "departure": dict(self.departure),
            "details": dict(self.details),
            "reasons": list(self.reasons),
        }


@dataclass(frozen=True)
class LumpedFit:
    """c1–c5 identified by least squares, with the relative residual of each block.

    c1, c2, c3 come from the entries of M (paper coordinates), c4 and c5 from φ (with the
    model's g), and h is predicted from c3 as a check. ``residual[block]`` is
    max |fit − Pinocchio| / max |Pinocchio| over the samples.
    """

    constants: LumpedConstants
    gravity: float
    residual: dict[str, float]
    samples: int

    def to_dict(self) -> dict[str, object]:
        return {
            "constants": self.constants._asdict(),
            "gravity": self.gravity,
            "residual": dict(self.residual),
            "samples": self.samples,
            "method": "least squares: c1-c3 from M, c4-c5 from phi; h predicted from c3 as a check",
        }


def lumped_design_rows(x: NDArray[np.float64], gravity: float) -> dict[str, tuple[NDArray, NDArray]]:
    """Regressors of M (c1–c3), φ (c4, c5) and h (c3) at paper states x (N, 4).

    Returns ``{"M": (A, columns), "phi": (A, columns), "h": (a, None)}`` with A of shape
    (N, entries, constants) so that ``A @ c`` gives the stacked entries.
    """
    x1, x2, x3, x4 = (x[:, i] for i in range(4))
    ones, zeros = np.ones_like(x1), np.zeros_like(x1)
    cos2, sin2 = np.cos(x2), np.sin(x2)
    mass = np.stack(
        [
            np.stack([ones, ones, 2 * cos2], axis=-1),  # M11 = c1 + c2 + 2 c3 cos x2
            np.stack([zeros, ones, cos2], axis=-1),  # M12 = c2 + c3 cos x2
            np.stack([zeros, ones, zeros], axis=-1),  # M22 = c2
        ],
        axis=1,
    )
    gravity_rows = np.stack(
        [
            np.stack([-gravity * np.sin(x1), -gravity * np.sin(x1 + x2)], axis=-1),
            np.stack([zeros, -gravity * np.sin(x1 + x2)], axis=-1),
        ],
        axis=1,
    )
    bias = np.stack([-sin2 * (2 * x3 * x4 + x4**2), sin2 * x3**2], axis=-1)  # h = c3 · bias
    return {"M": mass, "phi": gravity_rows, "h": bias}


def _relative_residual(fitted: NDArray, reference: NDArray) -> float:
    scale = float(np.max(np.abs(reference)))
    difference = float(np.max(np.abs(fitted - reference)))
    return difference / scale if scale > 0 else difference


def fit_lumped_constants(
    x: NDArray[np.float64],
    mass_matrix: NDArray[np.float64],
    bias: NDArray[np.float64],
    gravity_torque: NDArray[np.float64],
    *,
    gravity: float,
) -> LumpedFit:
    """Least-squares c1–c5 from M (N, 2, 2), h (N, 2), φ (N, 2) at paper states x (N, 4)."""
    rows = lumped_design_rows(x, gravity)
    mass_entries = np.stack([mass_matrix[:, 0, 0], mass_matrix[:, 0, 1], mass_matrix[:, 1, 1]], axis=1)
    mass_design = rows["M"].reshape(-1, 3)
    mass_constants, *_ = np.linalg.lstsq(mass_design, mass_entries.reshape(-1), rcond=None)
    gravity_design = rows["phi"].reshape(-1, 2)
    gravity_constants, *_ = np.linalg.lstsq(gravity_design, gravity_torque.reshape(-1), rcond=None)
    predicted_bias = mass_constants[2] * rows["h"]
    constants = LumpedConstants(*(float(c) for c in (*mass_constants, *gravity_constants)))
    residual = {
        "M": _relative_residual(mass_design @ mass_constants, mass_entries.reshape(-1)),
        "phi": _relative_residual(gravity_design @ gravity_constants, gravity_torque.reshape(-1)),
        "h": _relative_residual(predicted_bias, bias),
    }
    return LumpedFit(constants=constants, gravity=gravity, residual=residual, samples=len(x))


def identification_states(samples: int = IDENTIFICATION_SAMPLES, *, seed: int = IDENTIFICATION_SEED) -> NDArray[np.float64]:
    """Seeded paper states for identification: angles uniform in [−π, π], rates normal (0, 3 rad/s)."""
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=(samples, 2))
    rates = rng.normal(0.0, 3.0, size=(samples, 2))
    return np.concatenate([angles, rates], axis=1)


# -- the loaded robot ------------------------------------------------------------------------------


class PinocchioAcrobot:
    """A planar two-link URDF loaded in Pinocchio, evaluated in the paper's coordinates.

    Use :meth:`from_urdf`, :meth:`from_robot` or :meth:`from_urdf_text`. Every state-taking
    method takes the paper's convention (x of shape (..., 4), q = (x1, x2) of shape (..., 2)) and
    converts with :attr:`angle_map`; methods whose name ends in ``_urdf`` take the URDF's joint
    angles and rates. Pinocchio evaluates one state at a time; the loops are over leading axes.

    Attributes
    ----------
    document : UrdfDocument
        The URDF as read.
    model : pinocchio.Model
        Fixed-base model (gravity (0, 0, −9.81) m/s²); ``model.damping`` holds the URDF damping.
    geometry : PlanarGeometry
        The links at zero joint angles.
    angle_map : JointAngleMap
        URDF joint angles = ``sign * x + offset``.
    damping : tuple of float
        (b1, b2) [N·m·s/rad] from the URDF.
    gravity_magnitude : float
        g [m/s²], gravity's component in the plane of motion.
    elbow_actuation : str
        ``"transmission"`` (declared in the URDF) or ``"assumed"`` (the URDF declares none).
    """

    def __init__(self, document: UrdfDocument, *, robot_name: str | None = None) -> None:
        import pinocchio

        self._pinocchio = pinocchio
        self.document = document
        self.robot_name = robot_name
        _movable_joints(document)
        _check_inertials(document)
        self.model = build_pinocchio_model(document)
        self.data = self.model.createData()
        self.geometry = identify_planar_geometry(self.model, document)
        actuated = _actuated_joint_names(document)
        shoulder_name, elbow_name = self.geometry.joint_names
        if not actuated:
            self.elbow_actuation = "assumed"
        elif actuated == [elbow_name]:
            self.elbow_actuation = "transmission"
        else:
            raise InputError(
                f"{document.path}: the URDF actuates {actuated}; qtoolkit's acrobot has exactly one "
                f"actuated joint, the elbow {elbow_name!r}"
            )
        self.angle_map = self.geometry.joint_angle_map()
        self.damping = (float(self.model.damping[0]), float(self.model.damping[1]))
        self.gravity_magnitude = self.geometry.in_plane_gravity
        self._neutral = pinocchio.neutral(self.model)

    # -- constructors -----------------------------------------------------------------------------

    @classmethod
    def from_urdf(cls, path: str | Path, *, robot_name: str | None = None) -> "PinocchioAcrobot":
        """Load a URDF file (read safely by :func:`qtoolkit.robots.urdf_io.read_urdf`)."""
        return cls(read_urdf(path), robot_name=robot_name)

    @classmethod
    def from_robot(cls, name: str) -> "PinocchioAcrobot":
        """Load a robot of :data:`ROBOTS` by name."""
        canonical = canonical_robot_name(name)
        return cls.from_urdf(robot_urdf_path(canonical), robot_name=canonical)

    @classmethod
    def from_urdf_text(cls, text: str, *, source: str = "<generated>") -> "PinocchioAcrobot":
        """Load URDF text held in memory (for example from :mod:`qtoolkit.robots.urdf_gen`)."""
        return cls(parse_urdf_text(text, path=source))

    @property
    def urdf_path(self) -> Path:
        return self.document.path

    def __repr__(self) -> str:
        return f"PinocchioAcrobot({str(self.urdf_path)!r})"

    # -- URDF coordinates ---------------------------------------------------------------------------

    def configuration_urdf(self, angles: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio's configuration vector (nq) for URDF joint angles (2,)."""
        return np.array(self._pinocchio.integrate(self.model, self._neutral, np.asarray(angles, dtype=float)))

    def mass_matrix_urdf(self, angles: ArrayLike) -> NDArray[np.float64]:
        """M in URDF joint coordinates, symmetrised from the upper triangle."""
        upper = np.triu(np.array(self._pinocchio.crba(self.model, self.data, self.configuration_urdf(angles))))
        return upper + np.triu(upper, 1).T

    def gravity_urdf(self, angles: ArrayLike) -> NDArray[np.float64]:
        """φ = +∂V/∂q in URDF joint coordinates (``computeGeneralizedGravity``)."""
        q = self.configuration_urdf(angles)
        return np.array(self._pinocchio.computeGeneralizedGravity(self.model, self.data, q))

    def bias_urdf(self, angles: ArrayLike, rates: ArrayLike) -> NDArray[np.float64]:
        """h = rnea(q, v, 0) − φ: centrifugal and Coriolis torques, URDF coordinates."""
        q = self.configuration_urdf(angles)
        rates = np.asarray(rates, dtype=float)
        total = np.array(self._pinocchio.rnea(self.model, self.data, q, rates, np.zeros(2)))
        return total - np.array(self._pinocchio.computeGeneralizedGravity(self.model, self.data, q))

    # -- paper coordinates, vectorised ---------------------------------------------------------------

    def _map_states(self, x: ArrayLike) -> tuple[NDArray, NDArray, tuple[int, ...]]:
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (4,):
            raise ValueError(f"paper states must have shape (..., 4), got {x.shape}")
        angles, rates = self.angle_map.paper_to_urdf(x)
        return angles.reshape(-1, 2), rates.reshape(-1, 2), x.shape[:-1]

    def _map_configurations(self, q: ArrayLike) -> tuple[NDArray, tuple[int, ...]]:
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (2,):
            raise ValueError(f"paper configurations (x1, x2) must have shape (..., 2), got {q.shape}")
        full = np.concatenate([q, np.zeros_like(q)], axis=-1)
        angles, _ = self.angle_map.paper_to_urdf(full)
        return angles.reshape(-1, 2), q.shape[:-1]

    @property
    def _sign(self) -> NDArray[np.float64]:
        return np.asarray(self.angle_map.sign, dtype=float)

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M at paper angles (..., 2) → (..., 2, 2): S M_urdf S."""
        angles, shape = self._map_configurations(q)
        out = np.array([self.mass_matrix_urdf(a) for a in angles]).reshape(shape + (2, 2))
        sign = self._sign
        return out * sign[:, None] * sign[None, :]

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """φ(q) = ∂V/∂x at paper angles (..., 2) → (..., 2)."""
        angles, shape = self._map_configurations(q)
        return np.array([self.gravity_urdf(a) for a in angles]).reshape(shape + (2,)) * self._sign

    def bias(self, x: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇) at paper states (..., 4) → (..., 2)."""
        angles, rates, shape = self._map_states(x)
        out = np.array([self.bias_urdf(a, r) for a, r in zip(angles, rates)])
        return out.reshape(shape + (2,)) * self._sign

    def damping_torque(self, x: ArrayLike) -> NDArray[np.float64]:
        """B q̇ = (b1 x3, b2 x4) from the URDF's damping (the torque damping subtracts)."""
        x = np.asarray(x, dtype=float)
        return x[..., 2:4] * np.asarray(self.damping)

    def _dynamics(self, x: ArrayLike, *, include_damping: bool) -> tuple[NDArray, NDArray]:
        """(drift accelerations, input accelerations) in paper coordinates, each (..., 2)."""
        x = np.asarray(x, dtype=float)
        angles, rates, shape = self._map_states(x)
        sign = self._sign
        drift = np.empty((len(angles), 2))
        input_field = np.empty((len(angles), 2))
        for index, (a, r) in enumerate(zip(angles, rates)):
            q = self.configuration_urdf(a)
            mass = self.mass_matrix_urdf(a)
            nonlinear = np.array(self._pinocchio.nonLinearEffects(self.model, self.data, q, r))
            torque = -nonlinear
            if include_damping:
                torque = torque - np.asarray(self.damping) * r
            drift[index] = np.linalg.solve(mass, torque)
            input_field[index] = np.linalg.solve(mass, np.array([0.0, sign[1]]))
        return (drift * sign).reshape(shape + (2,)), (input_field * sign).reshape(shape + (2,))

    def f(self, x: ArrayLike, *, include_damping: bool = True) -> NDArray[np.float64]:
        """Drift f(x) = (x3, x4, M⁻¹(−h − φ − B q̇)), paper coordinates, (..., 4).

        ``include_damping=False`` drops −B q̇ (the paper's model has no damping).
        """
        x = np.asarray(x, dtype=float)
        drift, _ = self._dynamics(x, include_damping=include_damping)
        return np.concatenate([x[..., 2:4], drift], axis=-1)

    def g(self, x: ArrayLike) -> NDArray[np.float64]:
        """Input field g(x) = (0, 0, M⁻¹ (0, 1)) for the paper's elbow torque u, (..., 4)."""
        x = np.asarray(x, dtype=float)
        _, input_field = self._dynamics(x, include_damping=False)
        return np.concatenate([np.zeros_like(input_field), input_field], axis=-1)

    def xdot(self, x: ArrayLike, u: ArrayLike, *, include_damping: bool = True) -> NDArray[np.float64]:
        """ẋ = f(x) + g(x) u, u of shape (...) (the paper's elbow torque)."""
        x = np.asarray(x, dtype=float)
        drift, input_field = self._dynamics(x, include_damping=include_damping)
        accelerations = drift + input_field * np.asarray(u, dtype=float)[..., None]
        return np.concatenate([x[..., 2:4], accelerations], axis=-1)

    def xdot_jacobian(self, x: ArrayLike, u: ArrayLike, *, include_damping: bool = True) -> NDArray[np.float64]:
        """∂ẋ/∂x (..., 4, 4) from ``computeABADerivatives`` (outputs copied: they alias ``data``).

        With the damping torque −B v folded into τ, ∂q̈/∂q is Pinocchio's ddq_dq at that τ and
        ∂q̈/∂v = ddq_dv − M⁻¹ B.
        """
        x = np.asarray(x, dtype=float)
        angles, rates, shape = self._map_states(x)
        torques = np.broadcast_to(np.asarray(u, dtype=float), shape).reshape(-1)
        sign = self._sign
        signs = sign[:, None] * sign[None, :]
        damping = np.diag(self.damping) if include_damping else np.zeros((2, 2))
        out = np.zeros((len(angles), 4, 4))
        for index, (a, r, torque) in enumerate(zip(angles, rates, torques)):
            q = self.configuration_urdf(a)
            tau = np.array([0.0, sign[1] * torque]) - damping @ r
            d_dq, d_dv, d_dtau = (
                np.array(block, copy=True)
                for block in self._pinocchio.computeABADerivatives(self.model, self.data, q, r, tau)
            )
            inverse_mass = np.triu(d_dtau) + np.triu(d_dtau, 1).T
            out[index, 0:2, 2:4] = np.eye(2)
            out[index, 2:4, 0:2] = d_dq * signs
            out[index, 2:4, 2:4] = (d_dv - inverse_mass @ damping) * signs
        return out.reshape(shape + (4, 4))

    def potential_energy(self, q: ArrayLike) -> NDArray[np.float64]:
        """V(q) [J] relative to the shoulder's height, paper angles (..., 2) → (...)."""
        angles, shape = self._map_configurations(q)
        # Pinocchio's V = −Σ m g·p_com with world positions; measured from the shoulder instead,
        # V = −Σ m g·(p_com − p_shoulder), as the derivation measures heights.
        shoulder_term = sum(self.geometry.masses) * float(np.dot(self.geometry.gravity, self.geometry.shoulder))
        values = []
        for a in angles:
            energy = self._pinocchio.computePotentialEnergy(self.model, self.data, self.configuration_urdf(a))
            values.append(float(energy) + shoulder_term)
        return np.array(values).reshape(shape)

    def kinetic_energy(self, x: ArrayLike) -> NDArray[np.float64]:
        """T [J] at paper states (..., 4) → (...)."""
        angles, rates, shape = self._map_states(x)
        values = [
            float(self._pinocchio.computeKineticEnergy(self.model, self.data, self.configuration_urdf(a), r))
            for a, r in zip(angles, rates)
        ]
        return np.array(values).reshape(shape)

    def centres_of_mass(self, q: ArrayLike) -> NDArray[np.float64]:
        """World positions of the two links' centres of mass, (..., 2, 3), at paper angles."""
        angles, shape = self._map_configurations(q)
        out = np.empty((len(angles), 2, 3))
        for index, a in enumerate(angles):
            self._pinocchio.forwardKinematics(self.model, self.data, self.configuration_urdf(a))
            for link, joint in enumerate((1, 2)):
                out[index, link] = self.data.oMi[joint].act(np.array(self.model.inertias[joint].lever))
        return out.reshape(shape + (2, 3))

    # -- identification ------------------------------------------------------------------------------

    def lumped_fit(self, x: ArrayLike | None = None) -> LumpedFit:
        """c1–c5 by least squares at paper states x (N, 4) (default: :func:`identification_states`)."""
        x = identification_states() if x is None else np.asarray(x, dtype=float).reshape(-1, 4)
        return fit_lumped_constants(
            x, self.mass_matrix(x[:, :2]), self.bias(x), self.gravity(x[:, :2]), gravity=self.gravity_magnitude
        )

    @cached_property
    def identified_lumped(self) -> LumpedFit:
        """:meth:`lumped_fit` on the default identification states (computed once)."""
        return self.lumped_fit()

    @cached_property
    def params(self) -> AcrobotParams:
        """Physical parameters read from the links (SI units).

        m_i and I_i (about the centre of mass and the joint axis) from the bodies' inertias; l1 the
        in-plane shoulder-to-elbow distance; lc_i the in-plane distance from the proximal joint to
        the centre of mass; g the in-plane gravity; b1, b2 the URDF damping. ``l2`` does not enter
        the dynamics and is not determined by them: it is set to 2 lc2 (a uniform rod, as
        :meth:`AcrobotParams.drake_default` does), or to l1 if lc2 = 0.
        """
        geometry = self.geometry
        lc2 = float(np.linalg.norm(geometry.centre2_in_plane))
        try:
            return AcrobotParams(
                m1=geometry.masses[0],
                m2=geometry.masses[1],
                l1=float(np.linalg.norm(geometry.joint_line)),
                l2=2.0 * lc2 if lc2 > 0 else float(np.linalg.norm(geometry.joint_line)),
                lc1=float(np.linalg.norm(geometry.centre1_in_plane)),
                lc2=lc2,
                I1=geometry.axis_inertias[0],
                I2=geometry.axis_inertias[1],
                g=self.gravity_magnitude,
                b1=self.damping[0],
                b2=self.damping[1],
            )
        except InputError as error:
            raise InputError(f"{self.urdf_path}: the identified parameters are invalid: {error}") from None

    @cached_property
    def model_class(self) -> ModelClassVerdict:
        """The verdict on the paper's model class (see :class:`ModelClassVerdict`)."""
        geometry = self.geometry
        tolerance = MODEL_CLASS_TOLERANCE
        fit = self.identified_lumped
        departure = {
            "gravity_tilt_rad": geometry.gravity_tilt(),
            "link1_centre_angle_rad": geometry.link1_centre_angle(),
            "link1_centre_offset_m": geometry.link1_centre_offset(),
            "lumped_structure_residual": max(fit.residual.values()),
        }
        reasons = []
        if departure["gravity_tilt_rad"] > tolerance:
            reasons.append(
                f"the plane of motion is not vertical: the joint axis is {departure['gravity_tilt_rad']:.3g} rad "
                "off the horizontal"
            )
        if abs(departure["link1_centre_angle_rad"]) > tolerance:
            reasons.append(
                f"link 1's centre of mass is {departure['link1_centre_offset_m']:.3g} m "
                f"({departure['link1_centre_angle_rad']:.3g} rad) off its joint-to-joint line"
            )
        if departure["lumped_structure_residual"] > tolerance:
            reasons.append(
                "c1-c5 do not reproduce Pinocchio's M, h, phi (relative residual "
                f"{departure['lumped_structure_residual']:.3g})"
            )
        axes_angle = float(
            math.atan2(np.linalg.norm(np.cross(geometry.axis, geometry.elbow_axis)), abs(np.dot(geometry.axis, geometry.elbow_axis)))
        )
        details: dict[str, object] = {
            "joint_axes_angle_rad": axes_angle,
            "link2_centre_angle_at_zero_rad": geometry.link2_centre_angle(),
            "link2_note": "link 2's axis is defined by its centre of mass; its angle at elbow angle 0 is "
            "absorbed into the joint angle map's offset, not a departure",
            "along_axis_offsets_m": geometry.along_axis_offsets(),
            "along_axis_note": "offsets along the joint axis and products of inertia do not enter planar dynamics",
            "elbow_actuation": self.elbow_actuation,
            "joints": list(geometry.joint_names),
        }
        return ModelClassVerdict(
            fits=not reasons, tolerance=tolerance, departure=departure, details=details, reasons=tuple(reasons)
        )

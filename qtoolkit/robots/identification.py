r"""What the paper assumes, identified from a URDF loaded in Pinocchio: geometry, c1–c5, model class.

* :func:`identify_planar_geometry` reads the two links at zero joint angles and the
  :class:`~qtoolkit.core.conventions.JointAngleMap` between the URDF's joint angles and the
  paper's (x1, x2) (:meth:`PlanarGeometry.joint_angle_map`);
* :func:`params_from_geometry` gives the physical :class:`~qtoolkit.core.params.AcrobotParams`;
* :func:`fit_lumped_constants` identifies c1–c5 by least squares on M and φ over sample states,
  h as a check;
* :func:`model_class_verdict` says whether the robot belongs to the paper's model class
  (:class:`ModelClassVerdict`).

:class:`qtoolkit.robots.pinocchio_acrobot.PinocchioAcrobot` puts these together for one URDF.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.conventions import JointAngleMap, wrap_angle
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams, LumpedConstants
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter

__all__ = [
    "COINCIDENT_AXES_DISTANCE", "IDENTIFICATION_RATE_SCALE", "IDENTIFICATION_SAMPLES", "IDENTIFICATION_SEED",
    "MODEL_CLASS_TOLERANCE", "NON_ROTATING_AXIS_NORM", "LumpedFit", "ModelClassVerdict", "PlanarGeometry",
    "fit_lumped_constants", "identification_states", "identify_planar_geometry", "model_class_verdict",
    "params_from_geometry"
]

#: Angles [rad] and relative residuals below which a departure from the paper's model class
#: counts as none: joint axes this far from parallel are refused, a tilt of the plane of motion,
#: a centre of mass off its link's axis or a misfit of c1–c5 this small is no departure. A
#: departure of ε changes the dynamics by a relative ~ε, so this is also the cross-check's
#: verdict threshold on relative errors.
MODEL_CLASS_TOLERANCE = 1e-9
#: Norm of the angular part of a joint's world Jacobian column below which the joint does not
#: rotate: the column is a unit vector for a revolute joint and zero for a prismatic one, so this
#: only absorbs rounding.
NON_ROTATING_AXIS_NORM = 1e-12
#: In-plane shoulder–elbow distance [m] below which the two joint axes coincide (l1 = 0): the
#: rounding of placements of metre size.
COINCIDENT_AXES_DISTANCE = 1e-12
#: The seed of the states on which c1–c5 are identified: fixed, so that identification is
#: repeatable and independent of any user seed.
IDENTIFICATION_SEED = 20240611
#: Samples on which c1–c5 are identified when a model is loaded.
IDENTIFICATION_SAMPLES = 64
#: Standard deviation [rad/s] of the identification states' rates (normal, mean 0).
IDENTIFICATION_RATE_SCALE = 3.0


# -- geometry ------------------------------------------------------------------------------------


def _unit(vector: NDArray[np.float64]) -> NDArray[np.float64]:
    return vector / np.linalg.norm(vector)


def _in_plane(vector: NDArray[np.float64], axis: NDArray[np.float64]) -> NDArray[np.float64]:
    return vector - np.dot(vector, axis) * axis


def _signed_angle(start: NDArray[np.float64], end: NDArray[np.float64], axis: NDArray[np.float64]) -> float:
    """Angle [rad] from ``start`` to ``end`` (both ⟂ axis), positive about ``axis``."""
    return float(math.atan2(np.dot(axis, np.cross(start, end)), np.dot(start, end)))


def _angle_between_axes(first: NDArray[np.float64], second: NDArray[np.float64]) -> float:
    """Angle [rad] between two lines (unit vectors, either sense), in [0, π/2]."""
    return float(math.atan2(np.linalg.norm(np.cross(first, second)), abs(np.dot(first, second))))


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

    def joint_axes_angle(self) -> float:
        """Angle [rad] between the shoulder and elbow axes."""
        return _angle_between_axes(self.axis, self.elbow_axis)

    def _angle_from_joint_line(self, centre: NDArray[np.float64]) -> float:
        if np.linalg.norm(centre) == 0.0:
            return 0.0
        return _signed_angle(_unit(self.joint_line), _unit(centre), self.axis)

    def link1_centre_angle(self) -> float:
        """Signed angle [rad] from link 1's joint-to-joint line to its centre of mass (0 if at the joint)."""
        return self._angle_from_joint_line(self.centre1_in_plane)

    def link1_centre_offset(self) -> float:
        """Distance [m] of link 1's centre of mass from its joint-to-joint line, in the plane."""
        line = _unit(self.joint_line)
        return float(abs(np.dot(self.axis, np.cross(line, self.centre1_in_plane))))

    def link2_centre_angle(self) -> float:
        """Signed angle [rad] from link 1's joint line to link 2's centre of mass, at elbow angle 0."""
        return self._angle_from_joint_line(self.centre2_in_plane)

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
        offset1 = float(wrap_angle(-_signed_angle(self.upward, _unit(self.joint_line), self.axis)))
        offset2 = float(wrap_angle(-self.elbow_sign * self.link2_centre_angle()))
        return JointAngleMap(sign=(1.0, self.elbow_sign), offset=(offset1, offset2))


def identify_planar_geometry(adapter: PinocchioAdapter, path: Path) -> PlanarGeometry:
    """Read the geometry of a Pinocchio model (two joints in series) at zero joint angles.

    Raises :class:`InputError` (naming ``path``) when the model is not a planar two-link arm
    with positive masses and moments of inertia about the joint axis.
    """
    import pinocchio

    model = adapter.model
    if model.nv != 2 or model.njoints != 3:
        raise InputError(f"{path}: expected a model with two one-degree-of-freedom joints, got nv = {model.nv}")
    if model.parents[2] != 1:
        raise InputError(
            f"{path}: joints {model.names[1]!r} and {model.names[2]!r} are not in series "
            "(the elbow must move with link 1)"
        )
    placements = adapter.joint_placements(adapter.neutral)
    rotation_axes = adapter.joint_rotation_axes(adapter.neutral)
    axes = []
    for joint in (1, 2):
        if np.linalg.norm(rotation_axes[joint]) < NON_ROTATING_AXIS_NORM:
            raise InputError(f"{path}: joint {model.names[joint]!r} does not rotate")
        axes.append(_unit(rotation_axes[joint]))
    angle_between = _angle_between_axes(axes[0], axes[1])
    if angle_between > MODEL_CLASS_TOLERANCE:
        raise InputError(
            f"{path}: joint axes are not parallel ({angle_between:.6g} rad between "
            f"{model.names[1]!r} axis {np.round(axes[0], 6).tolist()} and {model.names[2]!r} axis "
            f"{np.round(axes[1], 6).tolist()}); qtoolkit needs a planar acrobot"
        )
    axis = axes[0]
    gravity = np.array(model.gravity.linear, dtype=float)
    in_plane_gravity = _in_plane(gravity, axis)
    if np.linalg.norm(in_plane_gravity) == 0.0:
        raise InputError(f"{path}: gravity has no component in the plane of motion")
    centres, masses, inertias, links = [], [], [], []
    for joint in (1, 2):
        body = model.inertias[joint]
        placement = placements[joint]
        if body.mass <= 0:
            raise InputError(
                f"{path}: the body moved by joint {model.names[joint]!r} has non-positive mass ({body.mass} kg)"
            )
        centres.append(np.array(placement.act(np.array(body.lever)), dtype=float))
        axis_local = placement.rotation.T @ axis
        moment = float(axis_local @ np.array(body.inertia) @ axis_local)
        if moment <= 0:
            raise InputError(
                f"{path}: the body moved by joint {model.names[joint]!r} has non-positive "
                f"moment of inertia about its centre of mass and the joint axis ({moment} kg·m²)"
            )
        masses.append(float(body.mass))
        inertias.append(moment)
        frame_names = [
            frame.name for frame in model.frames if frame.parentJoint == joint and frame.type == pinocchio.FrameType.BODY
        ]
        links.append(frame_names[0] if frame_names else model.names[joint])
    geometry = PlanarGeometry(
        axis=axis, elbow_axis=axes[1], gravity=gravity, upward=-_unit(in_plane_gravity),
        shoulder=np.array(placements[1].translation, dtype=float),
        elbow=np.array(placements[2].translation, dtype=float), centre1=centres[0], centre2=centres[1],
        masses=(masses[0], masses[1]), axis_inertias=(inertias[0], inertias[1]),
        joint_names=(str(model.names[1]), str(model.names[2])), link_names=(links[0], links[1]),
    )
    if np.linalg.norm(geometry.joint_line) < COINCIDENT_AXES_DISTANCE:
        raise InputError(f"{path}: the elbow axis coincides with the shoulder axis (l1 = 0)")
    return geometry


def params_from_geometry(
    geometry: PlanarGeometry, *, damping: tuple[float, float], path: Path
) -> AcrobotParams:
    """Physical parameters of the links (SI units).

    m_i and I_i (about the centre of mass and the joint axis) from the bodies' inertias; l1 the
    in-plane shoulder-to-elbow distance; lc_i the in-plane distance from the proximal joint to
    the centre of mass; g the in-plane gravity; b1, b2 the URDF damping. ``l2`` does not enter
    the dynamics and is not determined by them: it is set to 2 lc2 (a uniform rod, as
    :meth:`AcrobotParams.drake_default` does), or to l1 if lc2 = 0.
    """
    lc2 = float(np.linalg.norm(geometry.centre2_in_plane))
    l1 = float(np.linalg.norm(geometry.joint_line))
    try:
        return AcrobotParams(
            m1=geometry.masses[0], m2=geometry.masses[1], l1=l1, l2=2.0 * lc2 if lc2 > 0 else l1,
            lc1=float(np.linalg.norm(geometry.centre1_in_plane)), lc2=lc2, I1=geometry.axis_inertias[0],
            I2=geometry.axis_inertias[1], g=geometry.in_plane_gravity, b1=damping[0], b2=damping[1],
        )
    except InputError as error:
        raise InputError(f"{path}: the identified parameters are invalid: {error}") from None


# -- c1–c5 by least squares -------------------------------------------------------------------------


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


def _lumped_design_rows(x: NDArray[np.float64], gravity: float) -> dict[str, NDArray[np.float64]]:
    """Regressors of M (c1–c3), φ (c4, c5) and h (c3) at paper states x (N, 4).

    ``"M"`` and ``"phi"`` have shape (N, entries, constants), so that ``A @ c`` gives the stacked
    entries; ``"h"`` (N, 2) is h / c3.
    """
    x1, x2, x3, x4 = (x[:, i] for i in range(4))
    ones, zeros = np.ones_like(x1), np.zeros_like(x1)
    cos2, sin2 = np.cos(x2), np.sin(x2)
    mass = np.stack([
        np.stack([ones, ones, 2 * cos2], axis=-1),  # M11 = c1 + c2 + 2 c3 cos x2
        np.stack([zeros, ones, cos2], axis=-1),  # M12 = c2 + c3 cos x2
        np.stack([zeros, ones, zeros], axis=-1),  # M22 = c2
    ], axis=1)
    gravity_rows = np.stack([
        np.stack([-gravity * np.sin(x1), -gravity * np.sin(x1 + x2)], axis=-1),
        np.stack([zeros, -gravity * np.sin(x1 + x2)], axis=-1),
    ], axis=1)
    bias = np.stack([-sin2 * (2 * x3 * x4 + x4**2), sin2 * x3**2], axis=-1)  # h = c3 · bias
    return {"M": mass, "phi": gravity_rows, "h": bias}


def _relative_residual(fitted: NDArray, reference: NDArray) -> float:
    scale = float(np.max(np.abs(reference)))
    difference = float(np.max(np.abs(fitted - reference)))
    return difference / scale if scale > 0 else difference


def fit_lumped_constants(
    x: NDArray[np.float64], mass_matrix: NDArray[np.float64], bias: NDArray[np.float64],
    gravity_torque: NDArray[np.float64], *, gravity: float,
) -> LumpedFit:
    """Least-squares c1–c5 from M (N, 2, 2), h (N, 2), φ (N, 2) at paper states x (N, 4)."""
    rows = _lumped_design_rows(x, gravity)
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


def identification_states(samples: int = IDENTIFICATION_SAMPLES) -> NDArray[np.float64]:
    """Seeded paper states for identification (:func:`qtoolkit.core.sampling.sample_paper_states`):
    angles uniform in [−π, π), rates normal (0, :data:`IDENTIFICATION_RATE_SCALE`)."""
    states, _ = sample_paper_states(
        samples, seed=IDENTIFICATION_SEED, rate_scale=IDENTIFICATION_RATE_SCALE, rates="normal"
    )
    return states


# -- the paper's model class -------------------------------------------------------------------------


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


def model_class_verdict(geometry: PlanarGeometry, fit: LumpedFit, *, elbow_actuation: str) -> ModelClassVerdict:
    """The verdict on the paper's model class, from the geometry and the c1–c5 fit (see :class:`ModelClassVerdict`)."""
    tolerance = MODEL_CLASS_TOLERANCE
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
        reasons.append(f"c1-c5 do not reproduce Pinocchio's M, h, phi (relative residual "
                       f"{departure['lumped_structure_residual']:.3g})")
    details: dict[str, object] = {
        "joint_axes_angle_rad": geometry.joint_axes_angle(),
        "link2_centre_angle_at_zero_rad": geometry.link2_centre_angle(),
        "link2_note": "link 2's axis is defined by its centre of mass; its angle at elbow angle 0 is "
        "absorbed into the joint angle map's offset, not a departure",
        "along_axis_offsets_m": geometry.along_axis_offsets(),
        "along_axis_note": "offsets along the joint axis and products of inertia do not enter planar dynamics",
        "elbow_actuation": elbow_actuation,
        "joints": list(geometry.joint_names),
    }
    return ModelClassVerdict(
        fits=not reasons, tolerance=tolerance, departure=departure, details=details, reasons=tuple(reasons)
    )

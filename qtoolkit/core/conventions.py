r"""The three angle conventions, and the only place where one is converted into another.

::

              paper x1 = 0, Drake θ1 = π            x1 > 0, θ1 > π (rotation about +y, the
                    (upright)                       joint axis, shown as counter-clockwise
                       o  tip                       with +x to the right: positive x1 tips
                       |                            the arm towards +x)
                       |  link 2                          o
                       |                                 /   x2 is the elbow angle, relative
                       o  elbow                         / x2  to link 1, in every convention
                       |                               o
                       |  link 1                      /  x1, from the upward vertical
           ------------o------------  shoulder       o------------
                       |                             |
                       |  θ1, from the downward      :  q1 = x1 + π/2 in the paper is
                       |  vertical (Drake)           :  measured from the horizontal
                    (hanging: x1 = π, θ1 = 0)

Three conventions meet in this project:

``paper``
    The paper's state ``x = (x1, x2, x3, x4) = (q1 - π/2, q2, q̇1, q̇2)``: x1 is the shoulder
    angle from the *upward* vertical (the paper's q1 is measured from the horizontal), x2 the
    elbow angle relative to link 1, x3 and x4 their rates. Upright is x = 0, hanging is
    x = (π, 0, 0, 0). Every state that a qtoolkit function takes or returns is in this
    convention unless its name says otherwise.
``bundled URDF``
    The joint angles of ``urdf/acrobot_table1.urdf`` *are* the paper's (x1, x2) (joint axes
    +y, links along +z at zero, so zero is upright). The Pinocchio bridge verifies this
    numerically; other URDFs get a :class:`JointAngleMap` identified from their geometry.
``drake``
    Drake's ``AcrobotPlant`` state ``(θ1, θ2, θ̇1, θ̇2)`` with θ1 from the *downward* vertical,
    so upright is θ = (π, 0) and hanging is θ = (0, 0). Drake's ``Acrobot.urdf`` has the same
    joint angles. Both rotate about +y, as the bundled URDF does, so θ1 = x1 + π, θ2 = x2.

Angles are never wrapped implicitly: :func:`wrap_angle` is called by name where wrapping is
wanted (for example the ``wrapped`` angle treatment of the controller).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError

__all__ = [
    "BUNDLED_URDF_MAP", "DRAKE_THETA_MAP", "DerivationJointMap", "JointAngleMap", "PAPER_HANGING", "PAPER_UPRIGHT",
    "as_paper_state", "drake_theta_to_paper", "drake_theta_to_paper_any_scalar",
    "joint_state_to_drake_theta_affine", "joint_state_to_paper_affine", "paper_to_drake_theta",
    "paper_to_joint_state_affine", "paper_to_q1_from_horizontal", "q1_from_horizontal_to_paper", "wrap_angle",
    "wrap_angle_any_scalar", "wrap_paper_angles", "wrap_paper_angles_any_scalar"
]

#: Paper state of the upright equilibrium and of the hanging (open-loop stable) equilibrium.
PAPER_UPRIGHT = np.zeros(4)
PAPER_HANGING = np.array([np.pi, 0.0, 0.0, 0.0])


def as_paper_state(x: ArrayLike, *, name: str = "x") -> NDArray[np.float64]:
    """Validate a state in the paper's convention: finite, last axis of length 4."""
    array = np.asarray(x, dtype=float)
    if array.ndim == 0 or array.shape[-1] != 4:
        raise InputError(f"{name} must have 4 components (x1, x2, x3, x4) in the paper's convention, "
                         f"got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name} must be finite, got {array.tolist()}")
    return array


def paper_to_q1_from_horizontal(x1: ArrayLike) -> NDArray[np.float64]:
    """The paper's q1 (from the horizontal) from x1 (from the upward vertical): q1 = x1 + π/2."""
    return np.asarray(x1, dtype=float) + np.pi / 2


def q1_from_horizontal_to_paper(q1: ArrayLike) -> NDArray[np.float64]:
    """x1 = q1 − π/2."""
    return np.asarray(q1, dtype=float) - np.pi / 2


def paper_to_drake_theta(x: ArrayLike) -> NDArray[np.float64]:
    """Drake's state (θ1, θ2, θ̇1, θ̇2) from the paper's x: θ1 = x1 + π, the rest unchanged."""
    theta = np.array(x, dtype=float, copy=True)
    theta[..., 0] += np.pi
    return theta


def drake_theta_to_paper(theta: ArrayLike) -> NDArray[np.float64]:
    """The paper's x from Drake's state: x1 = θ1 − π (not wrapped)."""
    x = np.array(theta, dtype=float, copy=True)
    x[..., 0] -= np.pi
    return x


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Wrap to the half-open interval (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(angle, dtype=float), 2.0 * np.pi)


def wrap_paper_angles(x: ArrayLike) -> NDArray[np.float64]:
    """The paper's state with x1 and x2 wrapped to (−π, π] and the rates untouched."""
    wrapped = np.array(x, dtype=float, copy=True)
    wrapped[..., :2] = wrap_angle(wrapped[..., :2])
    return wrapped


@dataclass(frozen=True)
class JointAngleMap:
    """Affine map between the paper's angles and a URDF's joint angles.

    ``q_urdf_i = sign_i * x_i + offset_i`` and ``v_urdf_i = sign_i * x_{i+2}`` for i = 1, 2,
    where ``sign_i`` is ±1 (a joint axis pointing the other way) and ``offset_i`` [rad] is the
    joint angle at which the paper's angle is zero.
    """

    sign: tuple[float, float] = (1.0, 1.0)
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if any(s not in (1.0, -1.0) for s in self.sign):
            raise InputError(f"JointAngleMap.sign must be ±1, got {self.sign}")

    def paper_to_urdf(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """URDF joint angles and rates ``(q, v)``, each of shape (..., 2), from paper x."""
        x = np.asarray(x, dtype=float)
        sign = np.asarray(self.sign)
        return sign * x[..., :2] + np.asarray(self.offset), sign * x[..., 2:4]

    def urdf_to_paper(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Paper x, shape (..., 4), from URDF joint angles q and rates v."""
        sign = np.asarray(self.sign)
        angles = (np.asarray(q, dtype=float) - np.asarray(self.offset)) * sign
        rates = np.asarray(v, dtype=float) * sign
        return np.concatenate([angles, rates], axis=-1)

    @property
    def sign_matrix(self) -> NDArray[np.float64]:
        """S with dq_urdf = S dx_angles: generalized forces transform as τ_paper = S τ_urdf."""
        return np.diag(np.asarray(self.sign, dtype=float))


#: The bundled URDF's joint angles are the paper's angles.
BUNDLED_URDF_MAP = JointAngleMap(sign=(1.0, 1.0), offset=(0.0, 0.0))
#: Drake's AcrobotPlant and Acrobot.urdf: θ1 = x1 + π, θ2 = x2.
DRAKE_THETA_MAP = JointAngleMap(sign=(1.0, 1.0), offset=(np.pi, 0.0))


# -- Affine and scalar-generic forms (added for Drake diagrams, where states may be AutoDiffXd) --


def joint_state_to_paper_affine(joint_map: JointAngleMap) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, b) with ``x_paper = A s + b`` for a joint state ``s = (q1, q2, v1, v2)``.

    The same map as :meth:`JointAngleMap.urdf_to_paper`, written as a matrix and an offset so
    that Drake systems (``AffineSystem``) and non-float scalars (``AutoDiffXd``) can apply it:
    ``A = diag(sign1, sign2, sign1, sign2)``, ``b = −A (offset1, offset2, 0, 0)``.
    """
    matrix, offset = paper_to_joint_state_affine(joint_map)
    return matrix, -matrix @ offset


def paper_to_joint_state_affine(joint_map: JointAngleMap) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, b) with ``s = A x_paper + b``, the inverse of :func:`joint_state_to_paper_affine`."""
    sign = np.asarray(joint_map.sign, dtype=float)
    matrix = np.diag(np.concatenate([sign, sign]))  # its own inverse: entries are ±1
    offset = np.concatenate([np.asarray(joint_map.offset, dtype=float), np.zeros(2)])
    return matrix, offset


def joint_state_to_drake_theta_affine(joint_map: JointAngleMap) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, b) with ``θ = A s + b``: a URDF joint state to Drake's AcrobotPlant state θ.

    Composes ``s → x_paper`` (``joint_map``) with ``x_paper → θ`` (:data:`DRAKE_THETA_MAP`).
    """
    to_paper, to_paper_offset = joint_state_to_paper_affine(joint_map)
    to_theta, to_theta_offset = paper_to_joint_state_affine(DRAKE_THETA_MAP)
    return to_theta @ to_paper, to_theta @ to_paper_offset + to_theta_offset


_DRAKE_THETA_TO_PAPER = joint_state_to_paper_affine(DRAKE_THETA_MAP)
_DRAKE_THETA_TO_PAPER_OBJECT = (_DRAKE_THETA_TO_PAPER[0].astype(object), _DRAKE_THETA_TO_PAPER[1])


def drake_theta_to_paper_any_scalar(theta) -> NDArray:
    """:func:`drake_theta_to_paper` for a length-4 vector of any Drake scalar (float, AutoDiffXd).

    Returns an object array when the entries are not floats; x1 = θ1 − π, the rest unchanged.
    """
    state = np.asarray(theta)
    if state.dtype != object:
        matrix, offset = _DRAKE_THETA_TO_PAPER
        return matrix @ state.astype(float) + offset
    matrix, offset = _DRAKE_THETA_TO_PAPER_OBJECT
    return matrix @ state + offset


def wrap_angle_any_scalar(angle):
    """:func:`wrap_angle` for one scalar of any Drake type, to (−π, π].

    The multiple of 2π to add is chosen from the angle's *value*, so an ``AutoDiffXd`` keeps its
    derivatives (the wrap has slope 1 wherever it is continuous).
    """
    if isinstance(angle, (float, int, np.floating, np.integer)):
        return float(wrap_angle(angle))
    value = float(angle.value()) if hasattr(angle, "value") else float(angle)  # AutoDiffXd has .value()
    return angle + (float(wrap_angle(value)) - value)


def wrap_paper_angles_any_scalar(x) -> NDArray:
    """:func:`wrap_paper_angles` for a length-4 vector of any Drake scalar (object array out)."""
    state = np.array(x, dtype=object, copy=True)
    state[0] = wrap_angle_any_scalar(state[0])
    state[1] = wrap_angle_any_scalar(state[1])
    return state


# -- a derivation file's own coordinates -----------------------------------------------------------


@dataclass(frozen=True)
class DerivationJointMap:
    """Affine map from a derivation file's coordinates q to a robot's joint coordinates.

    ``q_joint = matrix @ q + offset`` and ``v_joint = matrix @ v`` (the derivation's rates are the
    time derivatives of its coordinates). ``matrix`` (n, n) is constant and invertible: a sign per
    joint, or for example absolute link angles against relative joint angles. Generalized forces
    map by the transpose, τ_q = matrixᵀ τ_joint, so that power is the same in both coordinates.
    This is the only place where a derivation's coordinates and a robot's are converted.
    """

    matrix: tuple[tuple[float, ...], ...]
    offset: tuple[float, ...]

    def __post_init__(self) -> None:
        matrix = np.asarray(self.matrix, dtype=float)
        n = len(self.offset)
        if matrix.shape != (n, n) or not np.all(np.isfinite(matrix)) or not np.all(np.isfinite(self.offset)):
            raise InputError(f"a joint map needs a finite {n}×{n} matrix and {n} offsets, got {self.matrix}, {self.offset}")
        if abs(np.linalg.det(matrix)) < 1e-12:
            raise InputError(f"the joint map's matrix {self.matrix} is singular: the coordinates do not determine the joints")

    @classmethod
    def diagonal(cls, signs, offsets) -> "DerivationJointMap":
        """``q_joint_i = sign_i q_i + offset_i``."""
        n = len(signs)
        return cls(tuple(tuple(float(signs[i]) if i == j else 0.0 for j in range(n)) for i in range(n)),
                   tuple(float(offset) for offset in offsets))

    @property
    def a(self) -> NDArray[np.float64]:
        return np.asarray(self.matrix, dtype=float)

    @property
    def inverse(self) -> NDArray[np.float64]:
        return np.linalg.inv(self.a)

    def joint_to_derivation(self, q_joint: ArrayLike, v_joint: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, v) of the derivation, each (..., n), from joint coordinates and rates."""
        inverse = self.inverse
        q = (np.asarray(q_joint, dtype=float) - np.asarray(self.offset)) @ inverse.T
        return q, np.asarray(v_joint, dtype=float) @ inverse.T

    def derivation_to_joint(self, q: ArrayLike, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint coordinates and rates, each (..., n), from the derivation's (q, v)."""
        a = self.a
        return np.asarray(q, dtype=float) @ a.T + np.asarray(self.offset), np.asarray(v, dtype=float) @ a.T

    def describe(self, coordinates: tuple[str, ...], joints: tuple[str, ...]) -> list[str]:
        """One readable equation per joint, e.g. ``shoulder = -theta1 + pi/2``."""
        lines = []
        for row, joint in zip(self.a, joints):
            terms = []
            for coefficient, name in zip(row, coordinates):
                if coefficient == 0.0:
                    continue
                magnitude = "" if abs(coefficient) == 1.0 else f"{abs(coefficient):g}*"
                terms.append(("-" if coefficient < 0 else "+") + f" {magnitude}{name}")
            offset = self.offset[len(lines)]
            if offset != 0.0:
                terms.append(("-" if offset < 0 else "+") + f" {_angle_text(abs(offset))}")
            text = " ".join(terms).removeprefix("+ ")
            lines.append(f"{joint} = {text.replace('- ', '-', 1) if text.startswith('- ') else text}")
        return lines


def _angle_text(value: float) -> str:
    """π multiples by name (π, π/2, 3π/2 …), other values as numbers."""
    for numerator in range(1, 9):
        for denominator in (1, 2, 4):
            if abs(value - numerator * np.pi / denominator) < 1e-12:
                head = "pi" if numerator == 1 else f"{numerator}*pi"
                return head if denominator == 1 else f"{head}/{denominator}"
    return f"{value:.12g}"

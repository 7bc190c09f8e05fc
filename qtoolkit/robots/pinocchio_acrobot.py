r"""A planar two-link acrobot loaded from URDF into Pinocchio, evaluated in the paper's coordinates.

:class:`PinocchioAcrobot` loads any planar two-link serial URDF whose elbow is the one actuated
revolute (or continuous) joint: the bundled ``urdf/acrobot_table1.urdf``, Drake's
``examples/acrobot/Acrobot.urdf`` and example-robot-data's double pendulums (the robots of
:mod:`qtoolkit.robots.registry`). From the loaded model it gives M(q), h(q, q̇), φ(q), f(x) and
g(x) in the paper's convention, and what :mod:`qtoolkit.robots.identification` identifies: the
joint angle map, the physical parameters, c1–c5 and the model-class verdict.

Pinocchio is reached only through :class:`qtoolkit.robots.pinocchio_adapter.PinocchioAdapter`
(its pitfalls are described there). Pinocchio does not apply the URDF's damping: f adds −B q̇
itself where asked (``include_damping=True``).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.identification import (
    LumpedFit, ModelClassVerdict, fit_lumped_constants, identification_states, identify_planar_geometry,
    model_class_verdict, params_from_geometry,
)
from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model
from qtoolkit.robots.urdf_io import UrdfDocument, parse_urdf_text, read_urdf, transmission_joint_names

__all__ = ["ACROBOT_JOINT_TYPES", "PinocchioAcrobot"]

#: The URDF joint types an acrobot's shoulder and elbow may have.
ACROBOT_JOINT_TYPES = ("revolute", "continuous")


def _check_two_revolute_joints(document: UrdfDocument) -> None:
    movable = [joint for joint in document.root.findall("joint") if joint.get("type") != "fixed"]
    described = ", ".join(f"{joint.get('name')!r} ({joint.get('type')})" for joint in movable) or "none"
    wrong_type = [joint for joint in movable if joint.get("type") not in ACROBOT_JOINT_TYPES]
    if wrong_type or len(movable) != 2:
        raise InputError(
            f"{document.path}: qtoolkit needs exactly two revolute or continuous joints (shoulder, "
            f"elbow) and otherwise fixed joints; found movable joints: {described}"
        )


class PinocchioAcrobot:
    """A planar two-link URDF loaded in Pinocchio, evaluated in the paper's coordinates.

    Use :meth:`from_urdf` or :meth:`from_urdf_text`. Every state-taking method takes the paper's
    convention (x of shape (..., 4), q = (x1, x2) of shape (..., 2)) and converts with
    :attr:`angle_map`; methods whose name ends in ``_urdf`` take the URDF's joint angles and
    rates. Pinocchio evaluates one state at a time; the loops are over leading axes.

    Attributes
    ----------
    document : UrdfDocument
        The URDF as read.
    adapter : PinocchioAdapter
        The Pinocchio model (fixed base, gravity (0, 0, −9.81) m/s²; ``model.damping`` holds the
        URDF damping) and its data; ``model`` and ``data`` are its own.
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
        self.document = document
        self.robot_name = robot_name
        _check_two_revolute_joints(document)
        self.adapter = PinocchioAdapter(build_pinocchio_model(document))
        self.model, self.data = self.adapter.model, self.adapter.data
        self.geometry = identify_planar_geometry(self.adapter, document.path)
        actuated = transmission_joint_names(document)
        elbow_name = self.geometry.joint_names[1]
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

    # -- constructors -----------------------------------------------------------------------------

    @classmethod
    def from_urdf(cls, path: str | Path, *, robot_name: str | None = None) -> PinocchioAcrobot:
        """Load a URDF file (read safely by :func:`qtoolkit.robots.urdf_io.read_urdf`)."""
        return cls(read_urdf(path), robot_name=robot_name)

    @classmethod
    def from_urdf_text(cls, text: str, *, source: str = "<generated>") -> PinocchioAcrobot:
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
        return self.adapter.integrate_from_neutral(angles)

    def mass_matrix_urdf(self, angles: ArrayLike) -> NDArray[np.float64]:
        """M in URDF joint coordinates."""
        return self.adapter.mass_matrix(self.configuration_urdf(angles))

    def gravity_urdf(self, angles: ArrayLike) -> NDArray[np.float64]:
        """φ = +∂V/∂q in URDF joint coordinates."""
        return self.adapter.gravity_torque(self.configuration_urdf(angles))

    def bias_urdf(self, angles: ArrayLike, rates: ArrayLike) -> NDArray[np.float64]:
        """h: centrifugal and Coriolis torques, URDF coordinates."""
        return self.adapter.bias(self.configuration_urdf(angles), rates)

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

    def _dynamics(self, x: ArrayLike, *, include_damping: bool) -> tuple[NDArray, NDArray]:
        """(drift accelerations, input accelerations) in paper coordinates, each (..., 2)."""
        x = np.asarray(x, dtype=float)
        angles, rates, shape = self._map_states(x)
        sign = self._sign
        drift = np.empty((len(angles), 2))
        input_field = np.empty((len(angles), 2))
        for index, (a, r) in enumerate(zip(angles, rates)):
            q = self.configuration_urdf(a)
            mass = self.adapter.mass_matrix(q)
            torque = -self.adapter.nonlinear_effects(q, r)
            if include_damping:
                torque = torque - np.asarray(self.damping) * r
            drift[index] = np.linalg.solve(mass, torque)
            input_field[index] = np.linalg.solve(mass, np.array([0.0, sign[1]]))
        return (drift * sign).reshape(shape + (2,)), (input_field * sign).reshape(shape + (2,))

    def f(self, x: ArrayLike, *, include_damping: bool = True) -> NDArray[np.float64]:
        """Drift f(x) = (x3, x4, M⁻¹(−h − φ − B q̇)), paper coordinates, (..., 4); ``include_damping=False``
        drops −B q̇ (the paper's model has no damping)."""
        x = np.asarray(x, dtype=float)
        drift, _ = self._dynamics(x, include_damping=include_damping)
        return np.concatenate([x[..., 2:4], drift], axis=-1)

    def g(self, x: ArrayLike) -> NDArray[np.float64]:
        """Input field g(x) = (0, 0, M⁻¹ (0, 1)) for the paper's elbow torque u, (..., 4)."""
        x = np.asarray(x, dtype=float)
        _, input_field = self._dynamics(x, include_damping=False)
        return np.concatenate([np.zeros_like(input_field), input_field], axis=-1)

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
        """Physical parameters read from the links (SI units; see
        :func:`qtoolkit.robots.identification.params_from_geometry`)."""
        return params_from_geometry(self.geometry, damping=self.damping, path=self.urdf_path)

    @cached_property
    def model_class(self) -> ModelClassVerdict:
        """The verdict on the paper's model class (see :class:`ModelClassVerdict`)."""
        return model_class_verdict(self.geometry, self.identified_lumped, elbow_actuation=self.elbow_actuation)

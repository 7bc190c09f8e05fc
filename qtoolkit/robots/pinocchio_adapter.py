r"""The one adapter to Pinocchio: building a model from a URDF, and its dynamics algorithms.

Every Pinocchio model of qtoolkit is built by :func:`build_pinocchio_model` and evaluated
through :class:`PinocchioAdapter`, whose methods are one-line delegations that handle the
binding's pitfalls once (each one is tested in ``tests/test_pinocchio_adapter.py``):

* ``crba`` computes M(q). The C++ algorithm fills only the upper triangle; pin's Python binding
  symmetrises before returning. The adapter symmetrises from the upper triangle itself, so it
  does not depend on which one it gets; likewise for M⁻¹ (``computeMinverse`` and the third
  output of ``computeABADerivatives``).
* ``computeGeneralizedGravity`` returns +∂V/∂q, i.e. φ of M v̇ + h + φ = τ (Drake's
  ``CalcGravityGeneralizedForces`` has the opposite sign); ``rnea(q, v, 0)`` = h + φ, so
  h = rnea(q, v, 0) − φ.
* ``<dynamics damping>`` is parsed into ``model.damping`` but *not* applied by ``rnea``/``aba``;
  callers fold −D v into τ themselves.
* the derivative algorithms (``computeABADerivatives`` …) return arrays that alias ``data``: the
  next call overwrites them. The adapter returns copies, as it does of every output.
* continuous joints have nq = 2 (cos θ, sin θ); :meth:`PinocchioAdapter.integrate_from_neutral`
  turns joint angles into a configuration.

q is Pinocchio's configuration vector (nq entries), v and τ have nv entries.
"""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.robots.urdf_io import UrdfDocument, validate_urdf, with_world_link

__all__ = ["PinocchioAdapter", "build_pinocchio_model", "symmetrised_from_upper"]


def symmetrised_from_upper(matrix: ArrayLike) -> NDArray[np.float64]:
    """A copy of ``matrix`` whose lower triangle is its upper triangle mirrored."""
    upper = np.triu(np.array(matrix, dtype=float, copy=True))
    return upper + np.triu(upper, 1).T


@contextmanager
def _native_stderr_captured():
    """Capture what C++ code (urdfdom's console_bridge) writes to file descriptor 2.

    urdfdom reports *why* a URDF is invalid only on stderr, and Pinocchio then raises a generic
    ValueError; capturing lets the adapter put the reason in one InputError line instead.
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


def build_pinocchio_model(document: UrdfDocument, *, gravity: float | None = None):
    """``pinocchio.Model`` of a URDF document: fixed base, an implicit ``world`` link added in memory.

    The document's inertias are checked first (:func:`qtoolkit.robots.urdf_io.validate_urdf`).
    ``gravity`` [m/s²] along −z replaces Pinocchio's default (9.81 m/s²) when given. Raises
    :class:`InputError` with urdfdom's own reason when the URDF is rejected.
    """
    import pinocchio

    validate_urdf(document)
    text = with_world_link(document)
    try:
        with _native_stderr_captured() as messages:
            model = pinocchio.buildModelFromXML(text)
    except (ValueError, RuntimeError) as error:
        lines = [line.strip() for line in "".join(messages).splitlines() if line.strip().startswith("Error:")]
        reason = lines[0].removeprefix("Error:").strip() if lines else " ".join(str(error).split())
        raise InputError(f"Pinocchio could not build a model from {document.path}: {reason}") from None
    if gravity is not None:
        model.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
    return model


class PinocchioAdapter:
    """One Pinocchio model and its data, evaluated one configuration at a time; outputs are copies.

    Attributes
    ----------
    model : pinocchio.Model
    data : pinocchio.Data
        Workspace of every algorithm (overwritten by each call).
    neutral : (nq,) ndarray
        The configuration at zero joint angles.
    """

    def __init__(self, model) -> None:
        import pinocchio

        self._pinocchio = pinocchio
        self.model = model
        self.data = model.createData()
        self.neutral = np.array(pinocchio.neutral(model))

    def integrate_from_neutral(self, angles: ArrayLike) -> NDArray[np.float64]:
        """The configuration q (nq) reached from :attr:`neutral` by joint displacements ``angles`` (nv)."""
        return np.array(self._pinocchio.integrate(self.model, self.neutral, np.asarray(angles, dtype=float)))

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q) from ``crba``, symmetrised from its upper triangle."""
        return symmetrised_from_upper(self._pinocchio.crba(self.model, self.data, q))

    def inverse_mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q)⁻¹ from ``computeMinverse``, symmetrised from its upper triangle."""
        return symmetrised_from_upper(self._pinocchio.computeMinverse(self.model, self.data, q))

    def gravity_torque(self, q: ArrayLike) -> NDArray[np.float64]:
        """φ(q) = +∂V/∂q (``computeGeneralizedGravity``)."""
        return np.array(self._pinocchio.computeGeneralizedGravity(self.model, self.data, q), copy=True)

    def bias(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """h(q, v) = rnea(q, v, 0) − φ(q): the centrifugal and Coriolis torques."""
        acceleration = np.zeros(self.model.nv)
        total = np.array(self._pinocchio.rnea(self.model, self.data, q, np.asarray(v, dtype=float), acceleration))
        return total - self.gravity_torque(q)

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """h(q, v) + φ(q) (``nonLinearEffects``)."""
        return np.array(self._pinocchio.nonLinearEffects(self.model, self.data, q, v), copy=True)

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """v̇ = M⁻¹(τ − h − φ) (``aba``; no damping, see the module docstring)."""
        return np.array(self._pinocchio.aba(self.model, self.data, q, v, tau), copy=True)

    def forward_dynamics_derivatives(
        self, q: ArrayLike, v: ArrayLike, tau: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(∂v̇/∂q, ∂v̇/∂v, M⁻¹) from ``computeABADerivatives``: copies, M⁻¹ symmetrised."""
        d_dq, d_dv, inverse_mass = self._pinocchio.computeABADerivatives(self.model, self.data, q, v, tau)
        return np.array(d_dq, copy=True), np.array(d_dv, copy=True), symmetrised_from_upper(inverse_mass)

    def joint_placements(self, q: ArrayLike) -> list:
        """World placements ``oMi`` of every joint frame at q (forward kinematics; copies)."""
        self._pinocchio.forwardKinematics(self.model, self.data, q)
        return [self._pinocchio.SE3(placement) for placement in self.data.oMi]

    def joint_rotation_axes(self, q: ArrayLike) -> list[NDArray[np.float64]]:
        """World angular-velocity direction of each joint at q (unnormalised; index 0 is the universe)."""
        pinocchio = self._pinocchio
        pinocchio.computeJointJacobians(self.model, self.data, q)
        axes = [np.zeros(3)]
        for joint in range(1, self.model.njoints):
            jacobian = pinocchio.getJointJacobian(self.model, self.data, joint, pinocchio.ReferenceFrame.WORLD)
            axes.append(np.array(jacobian[3:, self.model.joints[joint].idx_v], dtype=float))
        return axes

"""The derived acrobot model, compiled: the toolkit's reference dynamics in the paper's coordinates.

:class:`AcrobotModel` evaluates the equations of :func:`qtoolkit.model.derivation.derive_physical` for
one :class:`~qtoolkit.core.params.AcrobotParams`. Every method takes the paper's convention (see
:mod:`qtoolkit.core.conventions`) and is vectorised over leading axes: a state ``x`` has shape
``(..., 4)``, a configuration ``q`` shape ``(..., 2)``, an input ``u`` shape ``(...)``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core import notation
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_expressions, compile_matrix

__all__ = ["AcrobotModel"]

_STATE = notation.STATE
_ARGUMENTS = (*_STATE, *derivation.PHYSICAL_PARAMETERS)


@lru_cache(maxsize=None)
def _compiled() -> dict[str, object]:
    """Compile the physical derivation once per process."""
    symbolic = derivation.derive_physical()
    mass_rate = sp.Matrix(
        2, 2, lambda i, j: sp.diff(symbolic.mass_matrix[i, j], notation.x1) * notation.x3
        + sp.diff(symbolic.mass_matrix[i, j], notation.x2) * notation.x4
    )
    return {
        "mass_matrix": compile_matrix(symbolic.mass_matrix, _ARGUMENTS),
        "mass_matrix_rate": compile_matrix(mass_rate, _ARGUMENTS),
        "coriolis_matrix": compile_matrix(symbolic.coriolis_matrix, _ARGUMENTS),
        **{
            name: compile_expressions(list(getattr(symbolic, name)), _ARGUMENTS)
            for name in ("bias", "gravity", "damping", "f", "g")
        },
        "energy": compile_expressions([symbolic.kinetic_energy, symbolic.potential_energy], _ARGUMENTS),
    }


class AcrobotModel:
    """The toolkit's derived acrobot dynamics ẋ = f(x) + g(x) u for given parameters.

    Damping ``b1, b2`` of the parameters is included in :meth:`f` (as −D q̇ on the right-hand
    side of M q̈ + h + φ = τ − D q̇, D = diag(b1, b2)); :meth:`bias` is h alone, as Pinocchio and
    the paper define it.

    Parameters
    ----------
    params : AcrobotParams
        Physical parameters, SI units.
    """

    def __init__(self, params: AcrobotParams) -> None:
        if not isinstance(params, AcrobotParams):
            raise TypeError(f"AcrobotModel needs AcrobotParams, got {type(params).__name__}")
        self.params = params
        self._functions = _compiled()
        self._parameter_values = tuple(
            getattr(params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS
        )

    def __repr__(self) -> str:
        return f"AcrobotModel({self.params!r})"

    def _state_call(self, name: str, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (4,):
            raise ValueError(f"{name} takes paper states of shape (..., 4), got {x.shape}")
        return self._functions[name](*np.moveaxis(x, -1, 0), *self._parameter_values)

    def _configuration_call(self, name: str, q: ArrayLike) -> NDArray[np.float64]:
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (2,):
            raise ValueError(f"{name} takes paper configurations (x1, x2) of shape (..., 2), got {q.shape}")
        zeros = np.zeros(q.shape[:-1])
        return self._functions[name](q[..., 0], q[..., 1], zeros, zeros, *self._parameter_values)

    # -- the terms of M q̈ + h + φ = τ − D q̇ ------------------------------------------------

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """M(q), shape (..., 2, 2), for paper angles q = (x1, x2)."""
        return self._configuration_call("mass_matrix", q)

    def mass_matrix_rate(self, x: ArrayLike) -> NDArray[np.float64]:
        """Ṁ = Σ_k ∂M/∂q_k q̇_k, shape (..., 2, 2)."""
        return self._state_call("mass_matrix_rate", x)

    def coriolis_matrix(self, x: ArrayLike) -> NDArray[np.float64]:
        """C(q, q̇) from Christoffel symbols, with h = C q̇ and Ṁ − 2C skew; shape (..., 2, 2)."""
        return self._state_call("coriolis_matrix", x)

    def bias(self, x: ArrayLike) -> NDArray[np.float64]:
        """h(q, q̇), the centrifugal and Coriolis torques (no gravity, no damping); (..., 2)."""
        return self._state_call("bias", x)

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """φ(q) = ∂V/∂q, shape (..., 2)."""
        return self._configuration_call("gravity", q)

    def damping_torque(self, x: ArrayLike) -> NDArray[np.float64]:
        """D q̇ = (b1 x3, b2 x4), the torque that damping *subtracts*; shape (..., 2)."""
        return self._state_call("damping", x)

    # -- the input-affine form ------------------------------------------------------------------

    def f(self, x: ArrayLike) -> NDArray[np.float64]:
        """Drift vector field f(x), shape (..., 4)."""
        return self._state_call("f", x)

    def g(self, x: ArrayLike) -> NDArray[np.float64]:
        """Input vector field g(x), shape (..., 4)."""
        return self._state_call("g", x)

    def xdot(self, x: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """ẋ = f(x) + g(x) u; u of shape (...) broadcasting with x's leading axes."""
        return self.f(x) + self.g(x) * np.asarray(u, dtype=float)[..., None]

    # -- energy ----------------------------------------------------------------------------------

    def kinetic_energy(self, x: ArrayLike) -> NDArray[np.float64]:
        """T = ½ q̇ᵀ M(q) q̇ [J], shape (...)."""
        return self._state_call("energy", x)[..., 0]

    def potential_energy(self, q: ArrayLike) -> NDArray[np.float64]:
        """V(q) [J], zero at the shoulder height; shape (...)."""
        return self._configuration_call("energy", q)[..., 1]

    def total_energy(self, x: ArrayLike) -> NDArray[np.float64]:
        """T + V [J], shape (...)."""
        energies = self._state_call("energy", x)
        return energies[..., 0] + energies[..., 1]

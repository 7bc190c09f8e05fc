r"""Truncated multivariate Taylor polynomials ("jets"): exact derivatives without finite differences.

A jet of order K in n variables at a point x0 is the Taylor polynomial of a function F,

.. math::

    F(x_0 + \delta) = \sum_{|\alpha| \le K} c_\alpha\, \delta^\alpha + O(|\delta|^{K+1}),
    \qquad c_\alpha = \frac{\partial^\alpha F(x_0)}{\alpha!}.

Sums and products of jets, elementary functions of jets and solutions of linear systems with
jet coefficients are again jets, computed exactly up to rounding (no step size, no truncation
error below order K). :mod:`qtoolkit.lie.brackets` brackets vector fields given as jets;
:mod:`qtoolkit.robots.rigid_body_fields` builds the jets of a URDF model's f and g.

Storage: the coefficients of all monomials of total degree ≤ K, in graded order (degree 0, then
degree 1 in variable order, then degree 2, ...), on the last axis of an array; leading axes are
free (sample points, vector components, matrix entries) and broadcast like numpy arrays. Because
the order is graded, the jet of order K − 1 is a prefix of the jet of order K, so truncation is
slicing and a derivative (which loses one order) is a gather into that prefix.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Jet", "MonomialBasis", "compose", "cos", "matmul", "monomial_basis", "reciprocal", "sin", "solve",
    "stack"
]


@dataclass(frozen=True)
class MonomialBasis:
    """The monomials δ^α, |α| ≤ order, in ``variables`` variables, graded, with their tables.

    ``exponents[m]`` is α of monomial m; there are C(variables + k, k) monomials of degree ≤ k.
    ``product_tables[k]`` = (left, right, scatter): every pair of monomials whose product has
    degree ≤ k, and the 0/1 matrix that adds each pair's product into its monomial. ``derivative_tables[i]`` = (source, factor) such that
    the coefficient of δ^β in ∂F/∂δ_i is ``factor * c[source]`` for every β of degree ≤ order − 1.
    """

    variables: int
    order: int
    exponents: NDArray[np.int64]
    product_tables: tuple[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]], ...]
    derivative_tables: tuple[tuple[NDArray[np.int64], NDArray[np.float64]], ...]


@lru_cache(maxsize=None)
def monomial_basis(variables: int, order: int) -> MonomialBasis:
    """The (cached) graded monomial basis and its product and derivative tables."""
    if variables < 1 or order < 0:
        raise ValueError(f"a jet needs ≥ 1 variable and order ≥ 0, got {variables}, {order}")
    exponents: list[tuple[int, ...]] = []
    for degree in range(order + 1):
        for chosen in combinations_with_replacement(range(variables), degree):
            exponent = [0] * variables
            for variable in chosen:
                exponent[variable] += 1
            exponents.append(tuple(exponent))
    position = {exponent: index for index, exponent in enumerate(exponents)}
    product_tables = []
    for limit in range(order + 1):
        left, right, target = [], [], []
        count = math.comb(variables + limit, limit)
        for i in range(count):
            for j in range(count):
                product = tuple(a + b for a, b in zip(exponents[i], exponents[j]))
                if sum(product) <= limit:
                    left.append(i)
                    right.append(j)
                    target.append(position[product])
        scatter = np.zeros((len(target), count))
        scatter[np.arange(len(target)), target] = 1.0
        product_tables.append((np.array(left), np.array(right), scatter))
    derivative_tables = []
    lower = math.comb(variables + order - 1, order - 1) if order >= 1 else 0
    for variable in range(variables):
        source, factor = [], []
        for beta in exponents[:lower]:
            raised = list(beta)
            raised[variable] += 1
            source.append(position[tuple(raised)])
            factor.append(float(raised[variable]))
        derivative_tables.append((np.array(source, dtype=np.int64), np.array(factor)))
    return MonomialBasis(
        variables=variables, order=order, exponents=np.array(exponents, dtype=np.int64),
        product_tables=tuple(product_tables), derivative_tables=tuple(derivative_tables),
    )


class Jet:
    """An array of jets: ``coefficients`` of shape ``shape + (number of monomials,)``.

    Arithmetic (``+ - *``, division by numbers) acts elementwise on the leading axes and
    broadcasts like numpy; a product of jets of orders K1 and K2 has order min(K1, K2).
    Plain numbers and arrays act as constant jets.

    Parameters
    ----------
    coefficients : array_like
        Taylor coefficients c_α on the last axis, graded order (see :class:`MonomialBasis`).
    variables : int
        Number of variables n.
    order : int
        Truncation order K; the last axis must have length C(n + K, K).
    """

    __slots__ = ("coefficients", "variables", "order")
    __array_priority__ = 100  # so that ndarray * Jet defers to Jet.__rmul__

    def __init__(self, coefficients: ArrayLike, *, variables: int, order: int) -> None:
        coefficients = np.asarray(coefficients, dtype=float)
        expected = math.comb(variables + order, order)
        if coefficients.shape[-1:] != (expected,):
            raise ValueError(f"a jet of order {order} in {variables} variables has {expected} coefficients, "
                             f"got shape {coefficients.shape}")
        self.coefficients = coefficients
        self.variables = variables
        self.order = order

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def constant(cls, value: ArrayLike, *, variables: int, order: int) -> "Jet":
        """The constant jet of ``value`` (any shape)."""
        value = np.asarray(value, dtype=float)
        coefficients = np.zeros(value.shape + (math.comb(variables + order, order),))
        coefficients[..., 0] = value
        return cls(coefficients, variables=variables, order=order)

    @classmethod
    def point(cls, x0: ArrayLike, *, order: int) -> "Jet":
        """The jets of all coordinates at points ``x0`` of shape (..., n): shape (..., n)."""
        x0 = np.asarray(x0, dtype=float)
        variables = x0.shape[-1]
        jet = cls.constant(x0, variables=variables, order=order)
        if order >= 1:
            jet.coefficients[..., np.arange(variables), 1 + np.arange(variables)] = 1.0
        return jet

    # -- views ---------------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the leading (element) axes."""
        return self.coefficients.shape[:-1]

    @property
    def value(self) -> NDArray[np.float64]:
        """F(x0): the constant coefficient."""
        return self.coefficients[..., 0]

    @property
    def gradient(self) -> NDArray[np.float64]:
        """∂F/∂x at x0, shape ``shape + (n,)`` (needs order ≥ 1)."""
        if self.order < 1:
            raise ValueError("a jet of order 0 has no gradient")
        return self.coefficients[..., 1 : 1 + self.variables]

    def __getitem__(self, key) -> "Jet":
        if not isinstance(key, tuple):
            key = (key,)
        return Jet(self.coefficients[key + (slice(None),)], variables=self.variables, order=self.order)

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"Jet(shape={self.shape}, variables={self.variables}, order={self.order})"

    def truncate(self, order: int) -> "Jet":
        """The same jet to a lower order."""
        if order > self.order:
            raise ValueError(f"cannot raise a jet of order {self.order} to order {order}")
        size = math.comb(self.variables + order, order)
        return Jet(self.coefficients[..., :size], variables=self.variables, order=order)

    # -- arithmetic ----------------------------------------------------------------------------

    def _coerce(self, other) -> "Jet":
        if isinstance(other, Jet):
            if other.variables != self.variables:
                raise ValueError("jets in different numbers of variables")
            return other
        return Jet.constant(other, variables=self.variables, order=self.order)

    def __add__(self, other) -> "Jet":
        other = self._coerce(other)
        order = min(self.order, other.order)
        a, b = self.truncate(order), other.truncate(order)
        return Jet(a.coefficients + b.coefficients, variables=self.variables, order=order)

    __radd__ = __add__

    def __neg__(self) -> "Jet":
        return Jet(-self.coefficients, variables=self.variables, order=self.order)

    def __sub__(self, other) -> "Jet":
        return self + (-self._coerce(other))

    def __rsub__(self, other) -> "Jet":
        return self._coerce(other) - self

    def __mul__(self, other) -> "Jet":
        if not isinstance(other, Jet):
            factor = np.asarray(other, dtype=float)[..., None]
            return Jet(self.coefficients * factor, variables=self.variables, order=self.order)
        order = min(self.order, other.order)
        left, right, scatter = monomial_basis(self.variables, order).product_tables[order]
        size = math.comb(self.variables + order, order)
        products = self.coefficients[..., :size][..., left] * other.coefficients[..., :size][..., right]
        # Several pairs land on one monomial: a 0/1 matrix adds them (faster than np.add.at).
        return Jet(products @ scatter, variables=self.variables, order=order)

    __rmul__ = __mul__

    def __truediv__(self, other) -> "Jet":
        if isinstance(other, Jet):
            return self * reciprocal(other)
        return self * (1.0 / np.asarray(other, dtype=float))

    def __rtruediv__(self, other) -> "Jet":
        return self._coerce(other) * reciprocal(self)

    # -- calculus ------------------------------------------------------------------------------

    def derivative(self, index: int) -> "Jet":
        """∂F/∂x_index as a jet of order K − 1."""
        if self.order < 1:
            raise ValueError("a jet of order 0 cannot be differentiated")
        source, factor = monomial_basis(self.variables, self.order).derivative_tables[index]
        return Jet(self.coefficients[..., source] * factor, variables=self.variables, order=self.order - 1)

    def jacobian(self) -> "Jet":
        """∂F/∂x for a jet array of shape (..., m): shape (..., m, n), order K − 1."""
        return stack([self.derivative(index) for index in range(self.variables)], axis=-1)

    def sum(self, axis: int) -> "Jet":
        """Sum over a leading axis."""
        ndim = len(self.shape)
        return Jet(self.coefficients.sum(axis=axis % ndim), variables=self.variables, order=self.order)


def stack(jets: Sequence[Jet], axis: int = 0) -> Jet:
    """Stack jets (same variables) along a new leading axis, at their lowest common order."""
    order = min(jet.order for jet in jets)
    variables = jets[0].variables
    arrays = [jet.truncate(order).coefficients for jet in jets]
    shape = np.broadcast_shapes(*(array.shape for array in arrays))
    arrays = [np.broadcast_to(array, shape) for array in arrays]
    ndim = len(shape) - 1
    position = axis % (ndim + 1) if axis < 0 else axis
    return Jet(np.stack(arrays, axis=position), variables=variables, order=order)


def compose(jet: Jet, derivatives: Callable[[NDArray[np.float64], int], NDArray[np.float64]]) -> Jet:
    r"""φ(F) for a scalar function φ given by its derivatives at F(x0).

    ``derivatives(value, m)`` returns φ^{(m)}(value). With d = F − F(x0), which has no constant
    term (so d^{K+1} = 0),

    .. math:: \phi(F) = \sum_{m=0}^{K} \frac{\phi^{(m)}(F(x_0))}{m!}\, d^m.
    """
    value = jet.value
    nilpotent = jet - value
    result = Jet.constant(derivatives(value, 0), variables=jet.variables, order=jet.order)
    power = Jet.constant(np.ones_like(value), variables=jet.variables, order=jet.order)
    for m in range(1, jet.order + 1):
        power = power * nilpotent
        result = result + power * (derivatives(value, m) / math.factorial(m))
    return result


def sin(jet: Jet) -> Jet:
    """sin F."""
    return compose(jet, lambda value, m: np.sin(value + m * np.pi / 2))


def cos(jet: Jet) -> Jet:
    """cos F."""
    return compose(jet, lambda value, m: np.cos(value + m * np.pi / 2))


def reciprocal(jet: Jet) -> Jet:
    """1 / F (F(x0) ≠ 0)."""
    return compose(jet, lambda value, m: (-1.0) ** m * math.factorial(m) / value ** (m + 1))


def matmul(matrix: Jet, vector: Jet) -> Jet:
    """Σ_j A_ij x_j for a jet matrix (..., r, c) and a jet vector (..., c): shape (..., r)."""
    return (matrix * vector[..., None, :]).sum(axis=-1)


def solve(matrix: Jet, rhs: Jet) -> Jet:
    r"""The jet of A(x)^{-1} b(x), for A (..., r, r) with A(x0) invertible and b (..., r).

    With A = A0 + N, N without constant term, the fixed point of
    y ← A0^{-1} (b − N y) gains one exact order per iteration, so K + 1 iterations give the
    exact jet of order K (the map is nilpotent on the truncated polynomials).
    """
    order = min(matrix.order, rhs.order)
    matrix, rhs = matrix.truncate(order), rhs.truncate(order)
    a0 = matrix.value
    nilpotent = matrix - a0

    def apply_inverse(jet: Jet) -> Jet:
        # A0^{-1} acts on every Taylor coefficient alike: solve with the coefficients as columns.
        coefficients = np.linalg.solve(a0, jet.coefficients)
        return Jet(coefficients, variables=jet.variables, order=jet.order)

    solution = apply_inverse(rhs)
    for _ in range(order):
        solution = apply_inverse(rhs - matmul(nilpotent, solution))
    return solution

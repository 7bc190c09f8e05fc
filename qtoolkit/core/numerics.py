"""Small numerical helpers shared by every stage: exact rationals of floats, central differences."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

__all__ = ["central_difference_jacobian", "decimal_rational", "exact_rational", "rk4_steps"]


def exact_rational(value: float) -> sp.Rational:
    """The float ``value`` as the exact binary rational it stores (0.1 → 3602879701896397/2**55):
    sympy arithmetic on it is exact, and agrees with the float computation up to its rounding."""
    return sp.Rational(float(value))


def decimal_rational(value: float) -> sp.Rational:
    """The rational of a float's shortest decimal form (0.083 → 83/1000): for parameters given in
    decimal, such as Table I, whose exact results (eigenvalues −10/9, say) are then readable."""
    return sp.Rational(repr(float(value)))


def central_difference_jacobian(
    function: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: ArrayLike, *, step: float,
    relative: bool = False,
) -> NDArray[np.float64]:
    """∂function/∂x at ``x`` by central differences, one column per component of x.

    Column j is (F(x + h_j e_j) − F(x − h_j e_j)) / (2 h_j), with h_j = ``step``, or, when
    ``relative``, h_j = step · max(1, |x_j|). The truncation error is O(h²) times the third
    derivative; the rounding error O(ε/h).
    """
    x = np.asarray(x, dtype=float)
    columns = []
    for index in range(x.size):
        offset = np.zeros_like(x)
        offset[index] = step * max(1.0, abs(x[index])) if relative else step
        columns.append((np.asarray(function(x + offset)) - np.asarray(function(x - offset))) / (2.0 * offset[index]))
    return np.column_stack(columns)


def rk4_steps(rates: Callable[[NDArray[np.float64]], NDArray[np.float64]], x: ArrayLike, *, step: float,
              steps: int) -> NDArray[np.float64]:
    """``steps`` classical RK4 steps of ẋ = rates(x) from ``x`` (any leading axes: numpy-vectorised
    over runs), in plain numpy: the reference the batch kernel is tested and benchmarked against."""
    x = np.array(x, dtype=float)
    for _ in range(steps):
        k1 = rates(x)
        k2 = rates(x + step / 2 * k1)
        k3 = rates(x + step / 2 * k2)
        k4 = rates(x + step * k3)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x

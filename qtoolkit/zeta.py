r"""ζ(z2) = ∫ (c2 + c3 cos z2)/(c1 + c2 + 2 c3 cos z2) dz2, the antiderivative of the second reduction.

With A = c1 + c2 > B = 2 c3 > 0 (true for every positive-definite inertia matrix, since
c1 + c2 ≥ 2√(c1 c2) > 2 c3), the integrand is ½ + ((c2 − c1)/2)/(A + B cos z), hence

.. math::

    \zeta(z) = \frac{z}{2} + \frac{c_2 - c_1}{2\sqrt{A^2 - B^2}}\, w(z), \qquad
    \tan\frac{w}{2} = r \tan\frac{z}{2}, \quad r = \sqrt{\frac{A - B}{A + B}}.

Two branches of w, both with ζ(0) = 0:

``principal``
    w = 2 arctan(r tan(z/2)), the closed form "with tan(z2/2)" that a reader of the paper would
    implement. It is only piecewise continuous: it jumps at z = (2n + 1)π, where tan(z/2) is
    infinite.
``continuous``
    w = z + 2 arctan((r − 1) sin z / ((1 + r) + (1 − r) cos z)), the same function on (−π, π)
    continued analytically to the whole real line; the denominator is ≥ 2r > 0, so this form is
    smooth everywhere. ζ(z + 2π) − ζ(z) = π + π (c2 − c1)/√(A² − B²) for every z.

The formulas are the toolkit's; :mod:`tests.test_zeta` and the ``zeta`` check of
``qtoolkit equations`` verify them against the integrand and against quadrature.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

Branch = Literal["continuous", "principal"]
BRANCHES: tuple[Branch, ...] = ("continuous", "principal")


def zeta_integrand(z: sp.Expr, c1: sp.Expr, c2: sp.Expr, c3: sp.Expr) -> sp.Expr:
    """(c2 + c3 cos z)/(c1 + c2 + 2 c3 cos z), the integrand of ζ (= M12/M11)."""
    return (c2 + c3 * sp.cos(z)) / (c1 + c2 + 2 * c3 * sp.cos(z))


def zeta_expression(z: sp.Expr, c1: sp.Expr, c2: sp.Expr, c3: sp.Expr, *, branch: Branch) -> sp.Expr:
    """ζ(z) as a sympy expression in elementary functions, on the named branch."""
    a = c1 + c2
    b = 2 * c3
    root = sp.sqrt(a**2 - b**2)
    ratio = sp.sqrt((a - b) / (a + b))
    if branch == "principal":
        w = 2 * sp.atan(ratio * sp.tan(z / 2))
    elif branch == "continuous":
        w = z + 2 * sp.atan((ratio - 1) * sp.sin(z) / ((1 + ratio) + (1 - ratio) * sp.cos(z)))
    else:
        raise ValueError(f"unknown ζ branch {branch!r}; expected one of {BRANCHES}")
    return z / 2 + (c2 - c1) / (2 * root) * w


def zeta_period_increment(c1: float, c2: float, c3: float) -> float:
    """ζ(z + 2π) − ζ(z) = π + π (c2 − c1)/√((c1 + c2)² − 4 c3²) for the continuous branch."""
    _check_constants(c1, c2, c3)
    return float(np.pi + np.pi * (c2 - c1) / np.sqrt((c1 + c2) ** 2 - 4 * c3**2))


def _check_constants(c1: float, c2: float, c3: float) -> None:
    if not (c1 > 0 and c2 > 0 and c1 + c2 > 2 * abs(c3)):
        raise ValueError(
            f"ζ needs c1, c2 > 0 and c1 + c2 > 2|c3| (M11 > 0), got c1={c1}, c2={c2}, c3={c3}"
        )


def zeta(z: ArrayLike, c1: float, c2: float, c3: float, *, branch: Branch) -> NDArray[np.float64]:
    """ζ(z) evaluated numerically on the named branch (vectorised over z)."""
    _check_constants(c1, c2, c3)
    z = np.asarray(z, dtype=float)
    a, b = c1 + c2, 2.0 * c3
    root = np.sqrt(a * a - b * b)
    ratio = np.sqrt((a - b) / (a + b))
    if branch == "principal":
        w = 2.0 * np.arctan(ratio * np.tan(z / 2.0))
    elif branch == "continuous":
        w = z + 2.0 * np.arctan((ratio - 1.0) * np.sin(z) / ((1.0 + ratio) + (1.0 - ratio) * np.cos(z)))
    else:
        raise ValueError(f"unknown ζ branch {branch!r}; expected one of {BRANCHES}")
    return z / 2.0 + (c2 - c1) / (2.0 * root) * w


def zeta_derivative(z: ArrayLike, c1: float, c2: float, c3: float) -> NDArray[np.float64]:
    """dζ/dz, the integrand (the same on both branches wherever the principal one is smooth)."""
    z = np.asarray(z, dtype=float)
    return (c2 + c3 * np.cos(z)) / (c1 + c2 + 2.0 * c3 * np.cos(z))

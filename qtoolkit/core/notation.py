"""The paper's notation as sympy symbols: the one place every symbolic module takes them from.

Both the transcription of the paper (:mod:`qtoolkit.paper`) and the toolkit's own derivation
(:mod:`qtoolkit.model`, :mod:`qtoolkit.method`) are written in these symbols, so that the two can
be compared expression by expression without either importing the other.

* state x = (x1, x2, x3, x4) in the paper's convention (:mod:`qtoolkit.core.conventions`), input u;
* physical parameters m1, m2, l1, lc1, lc2, I1, I2 (I about the centre of mass), gravity g,
  joint damping b1, b2; the lumped constants c1–c5 of Section II;
* the quotient coordinates z1–z4 (first reduction) and y1–y3 (second reduction) of Section III-A;
* the gains k1–k4 and the unknown y3d of Section III-B;
* ζ as the sympy function :class:`Zeta`, whose derivative is its integrand.
"""

from __future__ import annotations

import sympy as sp

__all__ = [
    "DAMPING", "GAINS", "LUMPED", "PHYSICAL", "STATE", "Y", "Z", "Zeta", "I1", "I2", "b1", "b2", "c1", "c2",
    "c3", "c4", "c5", "g", "k1", "k2", "k3", "k4", "l1", "lc1", "lc2", "m1", "m2", "u", "x1", "x2", "x3",
    "x4", "y1", "y2", "y3", "y3d", "z1", "z2", "z3", "z4", "zeta_integrand", "zeta_of"
]

x1, x2, x3, x4 = STATE = sp.symbols("x1 x2 x3 x4", real=True)
u = sp.Symbol("u", real=True)
m1, m2, l1, lc1, lc2, I1, I2 = PHYSICAL = sp.symbols("m1 m2 l1 lc1 lc2 I1 I2", positive=True)
g = sp.Symbol("g", positive=True)
b1, b2 = DAMPING = sp.symbols("b1 b2", nonnegative=True)
c1, c2, c3, c4, c5 = LUMPED = sp.symbols("c1 c2 c3 c4 c5", positive=True)

z1, z2, z3, z4 = Z = sp.symbols("z1 z2 z3 z4", real=True)
y1, y2, y3 = Y = sp.symbols("y1 y2 y3", real=True)

k1, k2, k3, k4 = GAINS = sp.symbols("k1 k2 k3 k4", positive=True)
#: y3d as the unknown of the printed equation for ė1 (Section III-B).
y3d = sp.Symbol("y3d", real=True)


def zeta_integrand(z: sp.Expr, c1: sp.Expr, c2: sp.Expr, c3: sp.Expr) -> sp.Expr:
    """dζ/dz = (c2 + c3 cos z)/(c1 + c2 + 2 c3 cos z)."""
    return (c2 + c3 * sp.cos(z)) / (c1 + c2 + 2 * c3 * sp.cos(z))


class Zeta(sp.Function):
    """ζ(z; c1, c2, c3) = ∫_0^z (c2 + c3 cos s)/(c1 + c2 + 2 c3 cos s) ds, as a sympy function.

    Its derivative with respect to z is the integrand; derivatives with respect to the
    constants are not needed by the sweep and are refused.
    """

    nargs = 4

    def fdiff(self, argindex: int = 1) -> sp.Expr:
        if argindex != 1:
            raise NotImplementedError("ζ is only differentiated with respect to its angle")
        z, a, b, c = self.args
        return zeta_integrand(z, a, b, c)

    @classmethod
    def eval(cls, z, a, b, c):  # noqa: D102 - sympy hook
        return sp.Integer(0) if z == 0 else None

    def _latex(self, printer) -> str:
        """ζ(z), as the paper writes it (the constants are implied)."""
        return r"\zeta\left(" + printer._print(self.args[0]) + r"\right)"


def zeta_of(angle: sp.Expr) -> sp.Expr:
    """ζ(angle) with the acrobot's constants c1, c2, c3."""
    return Zeta(angle, c1, c2, c3)

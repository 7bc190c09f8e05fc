"""Section III-B, "Backward sweep", as printed: y2d, e1, the equation for y3d, and y3d.

Symbols are those of :mod:`qtoolkit.core.notation`: y1, y2, y3, z4, c1…c5, g, the gains k1…k4 and
the unknown y3d; ζ is :class:`qtoolkit.core.notation.Zeta`.
"""

from __future__ import annotations

import sympy as sp

from qtoolkit.core.notation import c1, c2, c3, c4, c5, g, k1, k2, y1, y2, y3d, zeta_of

__all__ = [
    "Y2D_AS_PRINTED", "E1_AS_PRINTED", "E1_RATE_EQUATION_AS_PRINTED", "Y3D_AS_PRINTED",
    "ERROR_DYNAMICS_AS_PRINTED"
]

#: "y2d ≜ −k1 y1, with k1 any positive gain, stabilizes y1".
Y2D_AS_PRINTED = -k1 * y1

#: "e1 = y2 − y2d = y2 + k1 y1".
E1_AS_PRINTED = y2 + k1 * y1

#: The printed equation for y3d, "−k2 e1 = y2/(c1 + c2 + 2 c3 cos y3d)
#: + k1 [g (c4 sin(y1 + ζ(y3d)) + c5 sin(y1 + ζ(y3d) + y3d))]", as (left side, right side).
E1_RATE_EQUATION_AS_PRINTED = (
    -k2 * E1_AS_PRINTED,
    y2 / (c1 + c2 + 2 * c3 * sp.cos(y3d))
    + k1 * (g * (c4 * sp.sin(y1 + zeta_of(y3d)) + c5 * sp.sin(y1 + zeta_of(y3d) + y3d))),
)

_DENOMINATOR = (c2 * c4 + c3 * (c4 - c5) - c1 * c5) * g

#: The printed linearised solution:
#: y3d = (c1 + c2 + 2c3)(c4 g + c5 g + k1 k2)/((c2 c4 + c3 (c4 − c5) − c1 c5) g) · y1
#:     + (k1 + (c1 + c2 + 2c3) k2)/((c2 c4 + c3 (c4 − c5) − c1 c5) g) · y2.
Y3D_AS_PRINTED = (c1 + c2 + 2 * c3) * (c4 * g + c5 * g + k1 * k2) / _DENOMINATOR * y1 + (
    k1 + (c1 + c2 + 2 * c3) * k2
) / _DENOMINATOR * y2

#: "e2 = y3 − y3d ... assigning ė2 = −k3 e2 (using (15))", "e3 = z4 − z4d ... ė3 = −k4 e3".
ERROR_DYNAMICS_AS_PRINTED = "ė1 = −k2 e1, ė2 = −k3 e2, ė3 = −k4 e3 (each by Corollary 1, eq. (15))"

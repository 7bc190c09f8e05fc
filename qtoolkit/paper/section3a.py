"""Section III-A, "Forward sweep", as printed: Φ (4), (6), (7), (8), the second subsidiary system,
Φ_z and its inverse, ζ, (9), (10), (11), and y1, y2 in the original variables.

Each expression is typed from the paper term by term, in the symbols of :mod:`qtoolkit.core.notation`
(x1…x4, u, c1…c5, the gravity g, z1…z4, y1…y3, and ζ as the sympy function
:class:`qtoolkit.core.notation.Zeta`, whose derivative is the printed integrand). Nothing here is
corrected: :mod:`qtoolkit.checks.equations` compares these transcriptions with the toolkit's own sweep
and with the dynamics.

Two notational points of the paper are kept visible rather than resolved:

* The paper writes y1 and y2 "in the original state space" with q1, q2, q̇1, q̇2, while the sweep
  itself runs in x = (q1 − π/2, q2, q̇1, q̇2). :data:`Y1_AS_PRINTED_IN_Q` is the printed form in q;
  :data:`Y1_AS_PRINTED` substitutes **q1 = x1 + π/2**, q2 = x2 (:data:`Q_IN_PAPER_STATE`), as the
  paper's definition of x says.
* The printed ż4 equation (7) has no formula of its own: f_z4 and g_z4 are "the 4th elements of
  f_z(z) and g_z(z) defined in (5)", kept here as undefined functions.
"""

from __future__ import annotations

import sympy as sp

from qtoolkit.core.notation import c1, c2, c3, c4, c5, g, u, x1, x2, x3, x4, y1, y2, y3, z1, z2, z3, z4, zeta_of

__all__ = [
    "SOURCE", "g3_symbol", "g4_symbol", "dx1", "dx2", "dx3", "dx4", "EQ3_SUBSIDIARY_AS_PRINTED",
    "PSI_FIRST_AS_PRINTED", "EQ4_PHI_AS_PRINTED", "EQ4_RANK_AS_PRINTED", "EQ5_INPUT_CLAIM", "EQ6_AS_PRINTED",
    "EQ6_AFFINE_CLAIM", "f_z4_function", "g_z4_function", "z4_rate_symbol", "EQ7_AS_PRINTED",
    "EQ7_DEFINITION", "EQ8_FHAT_AS_PRINTED", "EQ8_GHAT_AS_PRINTED", "dz1", "dz2", "dz3",
    "SUBSIDIARY_SECOND_AS_PRINTED", "SUBSIDIARY_SECOND_ODES_AS_PRINTED", "PHI_Z_AS_PRINTED",
    "PHI_Z_INVERSE_AS_PRINTED", "ZETA_INTEGRAND_AS_PRINTED", "ZETA_SINGULARITY_CLAIM", "EQ9_AS_PRINTED",
    "EQ10_AS_PRINTED", "EQ9_10_NOT_AFFINE_CLAIM", "EQ11_AS_PRINTED", "q1", "q2", "q1_rate", "q2_rate",
    "Q_IN_PAPER_STATE", "Y1_AS_PRINTED_IN_Q", "Y2_AS_PRINTED_IN_Q", "Y1_AS_PRINTED", "Y2_AS_PRINTED",
    "FEEDBACK_FORM_CLAIM", "EQUATIONS_AS_PRINTED"
]

SOURCE = "Section III-A, Forward sweep"

# -- the first reduction ---------------------------------------------------------------------

#: The printed first-step subsidiary system "dx1/0 = dx2/0 = dx3/g3 = dx4/g4", as its members
#: (numerator, denominator), with g3, g4 the symbols of Section II.
g3_symbol, g4_symbol = sp.symbols("g3 g4")
dx1, dx2, dx3, dx4 = sp.symbols("dx1 dx2 dx3 dx4")
EQ3_SUBSIDIARY_AS_PRINTED: tuple[tuple[sp.Expr, sp.Expr], ...] = (
    (dx1, sp.Integer(0)),
    (dx2, sp.Integer(0)),
    (dx3, g3_symbol),
    (dx4, g4_symbol),
)

#: "let us choose ψ(x) = x3 to satisfy (2)".
PSI_FIRST_AS_PRINTED: sp.Expr = x3

#: Eq. (4): Φ(x) = (x1, x2, (c1 + c2 + 2 c3 cos x2) x3 + (c2 + c3 cos x2) x4, x3).
EQ4_PHI_AS_PRINTED = sp.Matrix(
    [x1, x2, (c1 + c2 + 2 * c3 * sp.cos(x2)) * x3 + (c2 + c3 * sp.cos(x2)) * x4, x3]
)

#: "rank(∂Φ(x)/∂x) = 4".
EQ4_RANK_AS_PRINTED = 4

#: "By construction of Φ(x), the first 3 components of g_z(z) are zero, i.e. g_z(z) = (0, 0, 0, *)ᵀ."
EQ5_INPUT_CLAIM = "the first 3 components of g_z(z) are zero, g_z(z) = (0, 0, 0, *)ᵀ"

#: Eq. (6): (ż1, ż2, ż3) = (z4, (−z3 + (c1 + c2 + 2 c3 cos z2) z4)/(c2 + c3 cos z2),
#: g (c4 sin z1 + c5 sin(z1 + z2))).
EQ6_AS_PRINTED = sp.Matrix(
    [
        z4,
        (-z3 + (c1 + c2 + 2 * c3 * sp.cos(z2)) * z4) / (c2 + c3 * sp.cos(z2)),
        g * (c4 * sp.sin(z1) + c5 * sp.sin(z1 + z2)),
    ]
)

#: "Note that (6) is affine in z4 even though f3 and f4 contain quadratic terms in x3 and x4."
EQ6_AFFINE_CLAIM = "(6) is affine in z4 even though f3 and f4 contain quadratic terms in x3 and x4"

#: Eq. (7): ż4 = f_z4(z) + g_z4(z) u, "with f_z4(z) and g_z4(z) the 4th elements of f_z(z) and
#: g_z(z) defined in (5)" — no formula is printed, so f_z4 and g_z4 stay undefined functions.
f_z4_function = sp.Function("f_z4")
g_z4_function = sp.Function("g_z4")
z4_rate_symbol = sp.Symbol("zdot4")
EQ7_AS_PRINTED = sp.Eq(z4_rate_symbol, f_z4_function(z1, z2, z3, z4) + g_z4_function(z1, z2, z3, z4) * u)
EQ7_DEFINITION = "f_z4(z) and g_z4(z) the 4th elements of f_z(z) and g_z(z) defined in (5)"

#: Eq. (8), the drift f̂_z(ẑ) = (0, −z3/(c2 + c3 cos z2), g (c4 sin z1 + c5 sin(z1 + z2))).
EQ8_FHAT_AS_PRINTED = sp.Matrix(
    [0, -z3 / (c2 + c3 * sp.cos(z2)), g * (c4 * sp.sin(z1) + c5 * sp.sin(z1 + z2))]
)

#: Eq. (8), the input field ĝ_z(ẑ) = (1, (c1 + c2 + 2 c3 cos z2)/(c2 + c3 cos z2), 0).
EQ8_GHAT_AS_PRINTED = sp.Matrix([1, (c1 + c2 + 2 * c3 * sp.cos(z2)) / (c2 + c3 * sp.cos(z2)), 0])

# -- the second reduction --------------------------------------------------------------------

dz1, dz2, dz3 = sp.symbols("dz1 dz2 dz3")

#: The printed Lagrange subsidiary system for ĝ_z,
#: "dz1/1 = (c2 + c3 cos z2) dz2/(c1 + c2 + 2 c3 cos z2) = dz3/0", as its three members
#: (numerator, denominator).
SUBSIDIARY_SECOND_AS_PRINTED: tuple[tuple[sp.Expr, sp.Expr], ...] = (
    (dz1, sp.Integer(1)),
    ((c2 + c3 * sp.cos(z2)) * dz2, c1 + c2 + 2 * c3 * sp.cos(z2)),
    (dz3, sp.Integer(0)),
)

#: "which yields the following set of differential equations to be solved:
#: dz1 = (c2 + c3 cos z2) dz2/(c1 + c2 + 2 c3 cos z2), dz3 = 0".
SUBSIDIARY_SECOND_ODES_AS_PRINTED: tuple[sp.Eq, ...] = (
    sp.Eq(dz1, (c2 + c3 * sp.cos(z2)) * dz2 / (c1 + c2 + 2 * c3 * sp.cos(z2))),
    sp.Eq(dz3, 0),
)

#: Φ_z(ẑ) = (z1 − ζ(z2), z3, z2).
PHI_Z_AS_PRINTED = sp.Matrix([z1 - zeta_of(z2), z3, z2])

#: ẑ = Φ_z⁻¹(y) = (y1 + ζ(y3), y3, y2).
PHI_Z_INVERSE_AS_PRINTED = sp.Matrix([y1 + zeta_of(y3), y3, y2])

#: ζ(z2) = ∫ (c2 + c3 cos z2)/(c1 + c2 + 2 c3 cos z2) dz2: the printed integrand.
ZETA_INTEGRAND_AS_PRINTED: sp.Expr = (c2 + c3 * sp.cos(z2)) / (c1 + c2 + 2 * c3 * sp.cos(z2))

#: Section III-B: "Due to the presence of tan(x2/2) in ζ(x2), the other two equilibrium points
#: become singularity points, where ζ(x2) is no longer defined." (the equilibria with x2 = π).
ZETA_SINGULARITY_CLAIM = (
    "due to the presence of tan(x2/2) in ζ(x2), the other two equilibrium points "
    "[(0, π, 0, 0) and (π, π, 0, 0)] become singularity points, where ζ(x2) is no longer defined"
)

#: Eq. (9): ẏ1 = y2/(c1 + c2 + 2 c3 cos y3).
EQ9_AS_PRINTED: sp.Expr = y2 / (c1 + c2 + 2 * c3 * sp.cos(y3))

#: Eq. (10): ẏ2 = g (c4 sin(y1 + ζ(y3)) + c5 sin(y1 + ζ(y3) + y3)).
EQ10_AS_PRINTED: sp.Expr = g * (c4 * sp.sin(y1 + zeta_of(y3)) + c5 * sp.sin(y1 + zeta_of(y3) + y3))

#: "Since equations (9) and (10) are not affine in y3, Property (ii) is not satisfied."
EQ9_10_NOT_AFFINE_CLAIM = "equations (9) and (10) are not affine in y3"

#: Eq. (11): ẏ3 = y2/(c2 + c3 cos y3) + (c1 + c2 + 2 c3 cos y3)/(c2 + c3 cos y3) z4.
EQ11_AS_PRINTED: sp.Expr = y2 / (c2 + c3 * sp.cos(y3)) + (c1 + c2 + 2 * c3 * sp.cos(y3)) / (
    c2 + c3 * sp.cos(y3)
) * z4

# -- y1, y2 "expressed using the original state space" ------------------------------------------

q1, q2, q1_rate, q2_rate = sp.symbols("q1 q2 qdot1 qdot2", real=True)

#: The paper's x = (q1 − π/2, q2, q̇1, q̇2), solved for q: q1 = x1 + π/2, q2 = x2, q̇ = (x3, x4).
Q_IN_PAPER_STATE: dict[sp.Symbol, sp.Expr] = {q1: x1 + sp.pi / 2, q2: x2, q1_rate: x3, q2_rate: x4}

#: "y1 = q1 − ζ(q2)", in the paper's q.
Y1_AS_PRINTED_IN_Q: sp.Expr = q1 - zeta_of(q2)
#: "y2 = (c1 + c2 + 2 c3 cos(q2)) q̇1 + (c2 + c3 cos(q2)) q̇2", in the paper's q.
Y2_AS_PRINTED_IN_Q: sp.Expr = (c1 + c2 + 2 * c3 * sp.cos(q2)) * q1_rate + (c2 + c3 * sp.cos(q2)) * q2_rate

#: y1 as printed, in the paper's x (q1 = x1 + π/2 substituted): x1 + π/2 − ζ(x2).
Y1_AS_PRINTED: sp.Expr = Y1_AS_PRINTED_IN_Q.subs(Q_IN_PAPER_STATE, simultaneous=True)
#: y2 as printed, in the paper's x.
Y2_AS_PRINTED: sp.Expr = Y2_AS_PRINTED_IN_Q.subs(Q_IN_PAPER_STATE, simultaneous=True)

#: "Equations (9), (10), (11) and (7) represent an alternate feedback form of the acrobot equations."
FEEDBACK_FORM_CLAIM = "equations (9), (10), (11) and (7) represent an alternate feedback form"

#: The printed expressions by name, for tables.
EQUATIONS_AS_PRINTED: dict[str, object] = {
    "eq4": EQ4_PHI_AS_PRINTED, "eq6": EQ6_AS_PRINTED, "eq7": EQ7_AS_PRINTED, "eq8_fhat": EQ8_FHAT_AS_PRINTED,
    "eq8_ghat": EQ8_GHAT_AS_PRINTED, "subsidiary_second": SUBSIDIARY_SECOND_AS_PRINTED,
    "phi_z": PHI_Z_AS_PRINTED, "phi_z_inverse": PHI_Z_INVERSE_AS_PRINTED,
    "zeta_integrand": ZETA_INTEGRAND_AS_PRINTED, "eq9": EQ9_AS_PRINTED, "eq10": EQ10_AS_PRINTED,
    "eq11": EQ11_AS_PRINTED, "y1": Y1_AS_PRINTED, "y2": Y2_AS_PRINTED,
}

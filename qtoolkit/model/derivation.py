"""The toolkit's own equations of motion of the acrobot, derived from the Lagrangian with sympy.

Nothing here is typed in from the paper. Coordinates are the paper's (see
:mod:`qtoolkit.core.conventions`): x1 is the shoulder angle from the upward vertical, x2 the elbow
angle, x3 and x4 their rates. In the vertical plane (horizontal X, vertical Z, gravity −Z) the
centres of mass are

.. math::

    p_{c1} = l_{c1} (\\sin x_1, \\cos x_1), \\qquad
    p_{c2} = l_1 (\\sin x_1, \\cos x_1) + l_{c2} (\\sin(x_1 + x_2), \\cos(x_1 + x_2)),

each link turning with angular rate x3 resp. x3 + x4. The Euler–Lagrange equations give

.. math::

    M(q)\\ddot q + h(q, \\dot q) + \\phi(q) = \\tau - B \\dot q, \\qquad \\tau = (0, u),

with h the centrifugal and Coriolis terms, φ = ∂V/∂q and B = diag(b1, b2) viscous damping.

Two derivations are provided: in the physical parameters (m1, m2, l1, lc1, lc2, I1, I2, g, b1,
b2), and in the lumped constants c1–c5 that the toolkit *identifies* from the first one by
coefficient matching (:func:`identify_lumped_constants`). The second is what the quotient
sweep manipulates symbolically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from qtoolkit.model.cache import persistent

from qtoolkit.core.notation import (
    I1, I2, b1, b2, c1, c2, c3, c4, c5, g, l1, lc1, lc2, m1, m2, x1, x2, x3, x4,
)

#: Parameter symbols of the physical derivation, in the order the compiled functions take them.
PHYSICAL_PARAMETERS = (m1, m2, l1, lc1, lc2, I1, I2, g, b1, b2)
#: Parameter symbols of the lumped derivation.
LUMPED_PARAMETERS = (c1, c2, c3, c4, c5, g, b1, b2)


@dataclass(frozen=True)
class SymbolicAcrobot:
    """Equations of motion in the paper's coordinates, as sympy matrices.

    ``mass_matrix`` is M(q) (2×2); ``bias`` is h(q, q̇) (centrifugal and Coriolis only);
    ``coriolis_matrix`` is C(q, q̇) with h = C q̇ built from Christoffel symbols (so that
    Ṁ − 2C is skew-symmetric); ``gravity`` is φ(q) = ∂V/∂q; ``damping`` is B q̇; ``f`` and
    ``g`` are the drift and input vector fields of ẋ = f(x) + g(x) u (4×1), damping included.
    """

    parameters: tuple[sp.Symbol, ...]
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    mass_matrix: sp.Matrix
    coriolis_matrix: sp.Matrix
    bias: sp.Matrix
    gravity: sp.Matrix
    damping: sp.Matrix
    f: sp.Matrix
    g: sp.Matrix


def euler_lagrange(
    kinetic_energy: sp.Expr, potential_energy: sp.Expr, parameters: tuple[sp.Symbol, ...]
) -> SymbolicAcrobot:
    """Form M, C, h, φ, f and g from T(q, q̇) and V(q) for q = (x1, x2), q̇ = (x3, x4).

    Only cheap rewriting (expansion, collection of the determinant) is applied: a full
    ``sympy.simplify`` of the physical accelerations costs ~15 s and the compiled code does not
    need it (``lambdify`` eliminates common subexpressions).
    """
    q = sp.Matrix([x1, x2])
    qd = sp.Matrix([x3, x4])
    mass = sp.hessian(kinetic_energy, qd).applyfunc(sp.expand)
    # Christoffel symbols of the first kind: C_ij = Σ_k Γ_ijk q̇_k.
    coriolis = sp.zeros(2, 2)
    for i in range(2):
        for j in range(2):
            coriolis[i, j] = sp.expand(
                sum(
                    sp.Rational(1, 2)
                    * (sp.diff(mass[i, j], q[k]) + sp.diff(mass[i, k], q[j]) - sp.diff(mass[j, k], q[i]))
                    * qd[k]
                    for k in range(2)
                )
            )
    bias = (coriolis * qd).applyfunc(sp.expand)
    gravity = sp.Matrix([sp.expand(sp.diff(potential_energy, qi)) for qi in q])
    damping = sp.Matrix([b1 * x3, b2 * x4])
    determinant = sp.factor(sp.expand(mass.det()).subs(sp.sin(x2) ** 2, 1 - sp.cos(x2) ** 2))
    adjugate = mass.adjugate()
    accelerations = (adjugate * (-bias - gravity - damping)).applyfunc(sp.expand) / determinant
    input_accelerations = (adjugate * sp.Matrix([0, 1])) / determinant
    f = sp.Matrix([x3, x4, accelerations[0], accelerations[1]])
    g_field = sp.Matrix([0, 0, input_accelerations[0], input_accelerations[1]])
    return SymbolicAcrobot(
        parameters=parameters,
        kinetic_energy=kinetic_energy,
        potential_energy=potential_energy,
        mass_matrix=mass,
        coriolis_matrix=coriolis,
        bias=bias,
        gravity=gravity,
        damping=damping,
        f=f,
        g=g_field,
    )


def centre_of_mass_positions() -> tuple[sp.Matrix, sp.Matrix]:
    """(horizontal, vertical) positions of the two centres of mass in the paper's angles.

    The shoulder is the origin; link 1 points up at x1 = 0 and turns towards +horizontal for
    x1 > 0 (rotation about the joint axis +y, as in the bundled URDF).
    """
    centre1 = sp.Matrix([lc1 * sp.sin(x1), lc1 * sp.cos(x1)])
    centre2 = sp.Matrix([l1 * sp.sin(x1), l1 * sp.cos(x1)]) + sp.Matrix(
        [lc2 * sp.sin(x1 + x2), lc2 * sp.cos(x1 + x2)]
    )
    return centre1, centre2


def _reduce_trigonometry(expression: sp.Expr) -> sp.Expr:
    """Rewrite a polynomial in sines and cosines of x1, x2 (and of their sum) canonically.

    Expanding the angle sums and replacing sin² by 1 − cos² gives a normal form in which the
    identities of the kinetic energy cancel; a tenth of the time ``sympy.trigsimp`` takes here.
    """
    expanded = sp.expand(sp.expand_trig(expression))
    for angle in (x1, x2):
        expanded = sp.expand(expanded.subs(sp.sin(angle) ** 2, 1 - sp.cos(angle) ** 2))
    return expanded


@lru_cache(maxsize=None)
@persistent("derive_physical")
def derive_physical() -> SymbolicAcrobot:
    """The Lagrangian derivation in the physical parameters (two rigid links, point joints)."""
    centre1, centre2 = centre_of_mass_positions()

    def time_derivative(vector: sp.Matrix) -> sp.Matrix:
        return vector.diff(x1) * x3 + vector.diff(x2) * x4

    v1 = time_derivative(centre1)
    v2 = time_derivative(centre2)
    kinetic = sp.Rational(1, 2) * (
        m1 * (v1.T * v1)[0] + I1 * x3**2 + m2 * (v2.T * v2)[0] + I2 * (x3 + x4) ** 2
    )
    kinetic = _reduce_trigonometry(kinetic)
    potential = g * (m1 * centre1[1] + m2 * centre2[1])
    return euler_lagrange(kinetic, sp.expand(potential), PHYSICAL_PARAMETERS)


@lru_cache(maxsize=None)
def identify_lumped_constants() -> dict[sp.Symbol, sp.Expr]:
    """c1–c5 in the physical parameters, identified from the physical derivation.

    M22 = c2, M12 = c2 + c3 cos x2, M11 = c1 + c2 + 2 c3 cos x2 and
    V = g (c4 cos x1 + c5 cos(x1 + x2)); each constant is read off as a coefficient, and
    :func:`lumped_structure_residual` confirms that the structure leaves nothing over.
    """
    physical = derive_physical()
    mass = physical.mass_matrix.applyfunc(sp.expand)
    constant2 = mass[1, 1]
    constant3 = mass[0, 1].coeff(sp.cos(x2))
    constant1 = sp.expand(mass[0, 0] - constant2 - 2 * constant3 * sp.cos(x2))
    potential = sp.expand(sp.expand_trig(physical.potential_energy) / g)
    # Separate cos x1 and cos(x1 + x2) by evaluating the potential at two configurations.
    constant4 = sp.simplify(potential.subs({x1: 0, x2: sp.pi / 2}))
    constant5 = sp.simplify(potential.subs({x1: 0, x2: 0}) - constant4)
    return {c1: constant1, c2: constant2, c3: constant3, c4: constant4, c5: constant5}


def lumped_mass_matrix() -> sp.Matrix:
    """M(q) written with c1–c3 (the structure that :func:`identify_lumped_constants` reads)."""
    return sp.Matrix(
        [
            [c1 + c2 + 2 * c3 * sp.cos(x2), c2 + c3 * sp.cos(x2)],
            [c2 + c3 * sp.cos(x2), c2],
        ]
    )


def lumped_potential_energy() -> sp.Expr:
    """V(q) = g (c4 cos x1 + c5 cos(x1 + x2))."""
    return g * (c4 * sp.cos(x1) + c5 * sp.cos(x1 + x2))


def lumped_structure_residual() -> tuple[sp.Matrix, sp.Expr]:
    """(M_physical − M_lumped(c), V_physical − V_lumped(c)) with c identified; both simplify to 0."""
    constants = identify_lumped_constants()
    physical = derive_physical()
    mass_residual = (physical.mass_matrix - lumped_mass_matrix().subs(constants)).applyfunc(
        lambda entry: sp.simplify(sp.expand(entry))
    )
    potential_residual = sp.simplify(
        sp.expand_trig(physical.potential_energy - lumped_potential_energy().subs(constants))
    )
    return mass_residual, potential_residual


@lru_cache(maxsize=None)
@persistent("derive_lumped")
def derive_lumped() -> SymbolicAcrobot:
    """The Euler–Lagrange equations of the lumped Lagrangian T = ½ q̇ᵀM(q)q̇ with M and V in c1–c5."""
    qd = sp.Matrix([x3, x4])
    kinetic = sp.expand(sp.Rational(1, 2) * (qd.T * lumped_mass_matrix() * qd)[0])
    return euler_lagrange(kinetic, lumped_potential_energy(), LUMPED_PARAMETERS)

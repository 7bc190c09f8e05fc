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

    M(q)\\ddot q + h(q, \\dot q) + \\phi(q) = B u - D \\dot q, \\qquad B = (0, 1)^T,

with h the centrifugal and Coriolis terms, φ = ∂V/∂q, B the actuation of the elbow and
D = diag(b1, b2) viscous damping. :func:`euler_lagrange` forms these equations for any
Lagrangian; :mod:`qtoolkit.model.systems` uses it for the pendubot and the cart-pole too.

Two derivations are provided: in the physical parameters (m1, m2, l1, lc1, lc2, I1, I2, g, b1,
b2), and in the lumped constants c1–c5 that the toolkit *identifies* from the first one by
coefficient matching (:func:`identify_lumped_constants`). The second is what the quotient
sweep manipulates symbolically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from qtoolkit.core.notation import I1, I2, b1, b2, c1, c2, c3, c4, c5, g, l1, lc1, lc2, m1, m2, x1, x2, x3, x4
from qtoolkit.model.cache import persistent

__all__ = [
    "ACROBOT_DAMPING", "ELBOW_ACTUATED", "LUMPED_PARAMETERS", "PHYSICAL_PARAMETERS", "LagrangianSystem",
    "centre_of_mass_positions", "derive_lumped", "derive_physical", "euler_lagrange",
    "identify_lumped_constants", "lumped_mass_matrix", "lumped_potential_energy"
]

#: Parameter symbols of the physical derivation, in the order the compiled functions take them.
PHYSICAL_PARAMETERS = (m1, m2, l1, lc1, lc2, I1, I2, g, b1, b2)
#: Parameter symbols of the lumped derivation.
LUMPED_PARAMETERS = (c1, c2, c3, c4, c5, g, b1, b2)


@dataclass(frozen=True)
class LagrangianSystem:
    """Euler–Lagrange equations M q̈ + h + φ = B u − D q̇ and their input-affine form, as sympy matrices.

    ``mass_matrix`` is M(q); ``bias`` is h(q, q̇) (centrifugal and Coriolis only);
    ``coriolis_matrix`` is C(q, q̇) with h = C q̇ built from Christoffel symbols (so that
    Ṁ − 2C is skew-symmetric); ``gravity`` is φ(q) = ∂V/∂q; ``damping`` is D q̇, the torque that
    damping subtracts; ``input_matrix`` is B; ``f`` and ``g`` are the drift and input vector
    fields of ẋ = f(x) + g(x) u for x = (q, q̇), damping included. ``parameters`` are the symbols
    the expressions take besides the state.
    """

    parameters: tuple[sp.Symbol, ...]
    kinetic_energy: sp.Expr
    potential_energy: sp.Expr
    mass_matrix: sp.Matrix
    coriolis_matrix: sp.Matrix
    bias: sp.Matrix
    gravity: sp.Matrix
    damping: sp.Matrix
    input_matrix: sp.Matrix
    f: sp.Matrix
    g: sp.Matrix


def euler_lagrange(
    kinetic_energy: sp.Expr, potential_energy: sp.Expr, *, parameters: tuple[sp.Symbol, ...],
    input_matrix: sp.Matrix, damping: sp.Matrix | None = None,
    coordinates: tuple[sp.Symbol, ...] = (x1, x2), velocities: tuple[sp.Symbol, ...] = (x3, x4),
) -> LagrangianSystem:
    """M, C, h, φ, f and g from T(q, q̇), V(q), the actuation column B and the damping torque D q̇.

    .. math::

        C_{ij} = \\sum_k \\Gamma_{ijk} \\dot q_k, \\quad
        \\Gamma_{ijk} = \\tfrac12 (\\partial_k M_{ij} + \\partial_j M_{ik} - \\partial_i M_{jk}), \\qquad
        f = \\begin{pmatrix} \\dot q \\\\ M^{-1}(-h - \\phi - D\\dot q) \\end{pmatrix}, \\quad
        g = \\begin{pmatrix} 0 \\\\ M^{-1} B \\end{pmatrix},

    with M⁻¹ = adj M / det M, for any number of degrees of freedom (``damping`` None: none).
    Only cheap rewriting (expansion, sin² = 1 − cos² in the determinant) is applied: a full
    ``sympy.simplify`` of the accelerations is slow and the compiled code does not need it
    (``lambdify`` eliminates common subexpressions).
    """
    q = sp.Matrix(coordinates)
    qd = sp.Matrix(velocities)
    n = len(coordinates)
    mass = sp.hessian(kinetic_energy, qd).applyfunc(sp.expand)
    coriolis = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            coriolis[i, j] = sp.expand(
                sum(
                    sp.Rational(1, 2)
                    * (sp.diff(mass[i, j], q[k]) + sp.diff(mass[i, k], q[j]) - sp.diff(mass[j, k], q[i]))
                    * qd[k]
                    for k in range(n)
                )
            )
    bias = (coriolis * qd).applyfunc(sp.expand)
    gravity = sp.Matrix([sp.expand(sp.diff(potential_energy, coordinate)) for coordinate in q])
    damping = sp.zeros(n, 1) if damping is None else damping
    pythagoras = {sp.sin(coordinate) ** 2: 1 - sp.cos(coordinate) ** 2 for coordinate in coordinates}
    determinant = sp.factor(sp.expand(mass.det()).subs(pythagoras))
    adjugate = mass.adjugate()
    accelerations = (adjugate * (-bias - gravity - damping)).applyfunc(sp.expand) / determinant
    input_accelerations = (adjugate * input_matrix).applyfunc(sp.expand) / determinant
    return LagrangianSystem(
        parameters=parameters, kinetic_energy=kinetic_energy, potential_energy=potential_energy,
        mass_matrix=mass, coriolis_matrix=coriolis, bias=bias, gravity=gravity, damping=damping,
        input_matrix=input_matrix, f=sp.Matrix([*velocities, *accelerations]),
        g=sp.Matrix([*([0] * n), *input_accelerations]),
    )


#: The acrobot's actuation: the elbow torque u, τ = B u = (0, u).
ELBOW_ACTUATED = sp.Matrix([0, 1])
#: The acrobot's joint damping torque D q̇ = (b1 x3, b2 x4).
ACROBOT_DAMPING = sp.Matrix([b1 * x3, b2 * x4])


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
    identities of the kinetic energy cancel, much more cheaply than ``sympy.trigsimp``.
    """
    expanded = sp.expand(sp.expand_trig(expression))
    for angle in (x1, x2):
        expanded = sp.expand(expanded.subs(sp.sin(angle) ** 2, 1 - sp.cos(angle) ** 2))
    return expanded


@lru_cache(maxsize=None)
@persistent("derive_physical")
def derive_physical() -> LagrangianSystem:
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
    return euler_lagrange(
        kinetic, sp.expand(potential), parameters=PHYSICAL_PARAMETERS, input_matrix=ELBOW_ACTUATED,
        damping=ACROBOT_DAMPING,
    )


@lru_cache(maxsize=None)
def identify_lumped_constants() -> dict[sp.Symbol, sp.Expr]:
    """c1–c5 in the physical parameters, identified from the physical derivation.

    M22 = c2, M12 = c2 + c3 cos x2, M11 = c1 + c2 + 2 c3 cos x2 and
    V = g (c4 cos x1 + c5 cos(x1 + x2)); each constant is read off as a coefficient (the tests
    confirm that this structure leaves nothing over).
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
    return sp.Matrix([[c1 + c2 + 2 * c3 * sp.cos(x2), c2 + c3 * sp.cos(x2)],
                      [c2 + c3 * sp.cos(x2), c2]])


def lumped_potential_energy() -> sp.Expr:
    """V(q) = g (c4 cos x1 + c5 cos(x1 + x2))."""
    return g * (c4 * sp.cos(x1) + c5 * sp.cos(x1 + x2))


@lru_cache(maxsize=None)
@persistent("derive_lumped")
def derive_lumped() -> LagrangianSystem:
    """The Euler–Lagrange equations of the lumped Lagrangian T = ½ q̇ᵀM(q)q̇ with M and V in c1–c5."""
    qd = sp.Matrix([x3, x4])
    kinetic = sp.expand(sp.Rational(1, 2) * (qd.T * lumped_mass_matrix() * qd)[0])
    return euler_lagrange(
        kinetic, lumped_potential_energy(), parameters=LUMPED_PARAMETERS, input_matrix=ELBOW_ACTUATED,
        damping=ACROBOT_DAMPING,
    )

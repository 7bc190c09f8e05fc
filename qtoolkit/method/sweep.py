"""The quotient method's forward sweep (Section III-A), recomputed from the dynamics with sympy.

Nothing here is typed in from the paper: each reduction step solves the Lagrange subsidiary
system of the current input vector field, applies the Jacobian of the resulting
diffeomorphism, and projects. The choices the method leaves free — which first integral
represents each invariant, and the complementing coordinate ψ of condition (2) — are explicit
arguments, defaulting to the choices the paper's text announces (ψ = x3, then ψ = z2).

The sweep is done on the toolkit's lumped model (:func:`qtoolkit.model.derivation.derive_lumped`)
*without damping* (b1 = b2 = 0), the paper's premise.

Symbols: x1…x4 (paper state), z1…z4 (after the first reduction), y1…y3 (after the second),
c1…c5 and g. ζ is the sympy function :class:`Zeta`, whose derivative is its integrand, so that
every expression stays exact; :mod:`qtoolkit.method.zeta` gives its closed forms for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from qtoolkit.core.notation import STATE, Y, Z, b1, b2, c1, c2, c3, x3, x4, z1, z2, z3, z4, zeta_integrand, zeta_of
from qtoolkit.model import derivation
from qtoolkit.model.cache import persistent

__all__ = [
    "FirstReduction", "ForwardSweep", "SecondReduction", "SubsidiarySolution", "first_reduction",
    "forward_sweep", "second_reduction", "solve_subsidiary_system", "tidy", "undamped_lumped_fields"
]


@dataclass(frozen=True)
class SubsidiarySolution:
    """First integrals of the Lagrange subsidiary system dx_1/g_1 = … = dx_r/g_r.

    ``invariants`` are r − 1 independent functions with (∂φ/∂x) g = 0; ``steps`` records, per
    invariant, how it was found (for reports).
    """

    invariants: tuple[sp.Expr, ...]
    steps: tuple[str, ...]


def solve_subsidiary_system(
    field: sp.Matrix, states: tuple[sp.Symbol, ...], *, independent: sp.Symbol
) -> SubsidiarySolution:
    """Solve dx_1/g_1 = … = dx_r/g_r with ``independent`` as the independent variable.

    A state whose component of ``field`` is identically zero is itself an invariant
    (dx_i = 0). For every other dependent state x_j the equation dx_j/d(independent) = ρ with
    ρ = g_j/g_independent is solved: if ρ does not involve x_j or the independent variable it
    integrates to x_j − ρ·independent (cleared of denominators); if ρ depends on the
    independent variable only, to x_j − ∫ρ, the antiderivative recognised as ±ζ where it is ζ's
    integrand; otherwise sympy's ``dsolve`` is asked.
    """
    invariants: list[sp.Expr] = []
    steps: list[str] = []
    k = states.index(independent)
    for j, state in enumerate(states):
        if j == k:
            continue
        component = sp.simplify(field[j])
        if component == 0:
            invariants.append(state)
            steps.append(f"d{state} = 0  ⇒  {state} = const")
            continue
        ratio = sp.simplify(component / field[k])
        free = ratio.free_symbols & set(states)
        if not free & {state, independent}:
            first_integral = sp.numer(sp.together(state - ratio * independent))
            invariants.append(sp.expand(first_integral))
            steps.append(
                f"d{state}/d{independent} = {ratio} (constant along the curve)  ⇒  "
                f"{state} − ({ratio})·{independent} = const"
            )
        elif free <= {independent}:
            antiderivative = _antiderivative(ratio, independent)
            invariants.append(state - antiderivative)
            steps.append(f"d{state}/d{independent} = {ratio}  ⇒  {state} − ({antiderivative}) = const")
        else:
            function = sp.Function("X")(independent)
            solution = sp.dsolve(sp.Eq(function.diff(independent), ratio.subs(state, function)))
            constant = sp.solve(sp.Eq(solution.lhs.subs(function, state), solution.rhs), sp.Symbol("C1"))
            invariants.append(constant[0])
            steps.append(f"dsolve: {solution}")
    return SubsidiarySolution(invariants=tuple(invariants), steps=tuple(steps))


def _antiderivative(ratio: sp.Expr, variable: sp.Symbol) -> sp.Expr:
    """∫ ratio d(variable), as ±ζ(variable) when ratio is ± ζ's integrand, else by sympy."""
    integrand = zeta_integrand(variable, c1, c2, c3)
    for sign in (1, -1):
        if sp.simplify(ratio - sign * integrand) == 0:
            return sign * zeta_of(variable)
    return sp.integrate(ratio, variable)


def _inverse(
    phi: sp.Matrix, new: tuple[sp.Symbol, ...], old: tuple[sp.Symbol, ...], name: str
) -> dict[sp.Symbol, sp.Expr]:
    """The old coordinates in the new ones, from new = phi(old); ArithmeticError unless unique."""
    solutions = sp.solve(list(sp.Matrix(new) - phi), list(old), dict=True)
    if len(solutions) != 1:
        raise ArithmeticError(f"{name} is not invertible uniquely: {solutions}")
    return {symbol: sp.simplify(expr) for symbol, expr in solutions[0].items()}


def _jacobian_transform(
    phi: sp.Matrix, inverse: dict[sp.Symbol, sp.Expr], field: sp.Matrix, states: tuple[sp.Symbol, ...]
) -> sp.Matrix:
    """(∂Φ/∂x · field) evaluated at x = Φ⁻¹(new coordinates), simplified."""
    transformed = phi.jacobian(sp.Matrix(states)) * field
    return transformed.subs(inverse).applyfunc(tidy)


def tidy(expression: sp.Expr) -> sp.Expr:
    """Cancel and factor a rational function of the states, sines and cosines.

    Much cheaper than ``sympy.simplify`` (whose trigonometric search is slow) and enough here:
    all expressions are rational in the states, sin and cos of the angles.
    """
    return sp.factor(sp.cancel(sp.together(expression)))


@dataclass(frozen=True)
class FirstReduction:
    """The first step, on ẋ = f(x) + g(x) u (r = 4), eqs. (3)–(8).

    ``phi`` is Φ(x) (z = Φ(x)); ``inverse`` maps x-symbols to expressions in z; ``f_z``, ``g_z``
    are the transformed fields of (5); ``quotient_drift`` f̂_z and ``quotient_input`` ĝ_z the
    projected quotient dynamics (8), ż_hat = f̂_z + ĝ_z z4, with the residual of that affine
    split in ``affine_residual`` (zero when Property (ii) holds); ``z4_drift`` and
    ``z4_input`` the last row of (5), eq. (7): ż4 = f_z4 + g_z4 u.
    """

    subsidiary: SubsidiarySolution
    phi: sp.Matrix
    inverse: dict[sp.Symbol, sp.Expr]
    f_z: sp.Matrix
    g_z: sp.Matrix
    quotient_drift: sp.Matrix
    quotient_input: sp.Matrix
    affine_residual: sp.Matrix
    z4_drift: sp.Expr
    z4_input: sp.Expr


@dataclass(frozen=True)
class SecondReduction:
    """The second step, on the quotient system (8) with z4 as input, eqs. (9)–(11).

    ``phi_z`` is Φ_z(ẑ) (y = Φ_z(ẑ)); ``inverse`` maps z1, z2, z3 to expressions in y;
    ``reduced`` is (ẏ1, ẏ2) as functions of (y1, y2, y3) — the system (9)–(10) with y3 as its
    input; ``y3_drift`` and ``y3_input`` give ẏ3 = y3_drift + y3_input · z4, eq. (11).
    ``y_in_x`` gives y1, y2, y3 in the original state x.
    """

    subsidiary: SubsidiarySolution
    phi_z: sp.Matrix
    inverse: dict[sp.Symbol, sp.Expr]
    reduced: sp.Matrix
    y3_drift: sp.Expr
    y3_input: sp.Expr
    y_in_x: sp.Matrix


@dataclass(frozen=True)
class ForwardSweep:
    """Both reductions, and the resulting feedback form in w = (y1, y2, y3, z4)."""

    first: FirstReduction
    second: SecondReduction

    @property
    def w_in_x(self) -> sp.Matrix:
        """(y1, y2, y3, z4) in the paper's x."""
        return sp.Matrix([*self.second.y_in_x, self.first.phi[3]])


def undamped_lumped_fields() -> tuple[sp.Matrix, sp.Matrix]:
    """f(x), g(x) of the toolkit's lumped model with b1 = b2 = 0 (the paper's premise)."""
    model = derivation.derive_lumped()
    no_damping = {b1: 0, b2: 0}
    return model.f.subs(no_damping), model.g.subs(no_damping)


def first_reduction(*, psi: sp.Expr = x3) -> FirstReduction:
    """Reduce ẋ = f + g u along g: solve (3) with x4 independent, complement with ψ (default x3)."""
    f, g = undamped_lumped_fields()
    subsidiary = solve_subsidiary_system(g, STATE, independent=x4)
    phi = sp.Matrix([*subsidiary.invariants, psi])
    if phi.jacobian(sp.Matrix(STATE)).rank(simplify=True) != 4:
        raise ArithmeticError("the first diffeomorphism is not of rank 4")
    inverse = _inverse(phi, Z, STATE, "Φ")
    f_z = _jacobian_transform(phi, inverse, f, STATE)
    g_z = _jacobian_transform(phi, inverse, g, STATE)
    projected = f_z[:3, 0]
    quotient_input = projected.diff(z4).applyfunc(sp.simplify)
    quotient_drift = projected.subs(z4, 0).applyfunc(sp.simplify)
    affine_residual = (projected - quotient_drift - quotient_input * z4).applyfunc(sp.simplify)
    return FirstReduction(
        subsidiary=subsidiary, phi=phi, inverse=inverse, f_z=f_z, g_z=g_z, quotient_drift=quotient_drift,
        quotient_input=quotient_input, affine_residual=affine_residual, z4_drift=f_z[3], z4_input=g_z[3],
    )


def second_reduction(first: FirstReduction, *, psi: sp.Expr = z2) -> SecondReduction:
    """Reduce ż_hat = f̂_z + ĝ_z z4 along ĝ_z: z2 independent, complement with ψ (default z2)."""
    states = (z1, z2, z3)
    subsidiary = solve_subsidiary_system(first.quotient_input, states, independent=z2)
    phi_z = sp.Matrix([*subsidiary.invariants, psi])
    inverse = _inverse(phi_z, Y, states, "Φ_z")
    jacobian = phi_z.jacobian(sp.Matrix(states))
    full = (jacobian * (first.quotient_drift + first.quotient_input * z4)).subs(inverse)
    full = full.applyfunc(lambda entry: sp.simplify(sp.expand(entry)))
    reduced = full[:2, 0]
    y3_rate = sp.expand(full[2])
    y3_input = sp.simplify(y3_rate.coeff(z4))
    y3_drift = sp.simplify(y3_rate - y3_input * z4)
    z_in_x = first.phi[:3, 0]
    y_in_x = phi_z.subs(dict(zip(states, z_in_x)), simultaneous=True).applyfunc(sp.expand)
    return SecondReduction(
        subsidiary=subsidiary, phi_z=phi_z, inverse=inverse, reduced=reduced, y3_drift=y3_drift,
        y3_input=y3_input, y_in_x=y_in_x,
    )


@lru_cache(maxsize=None)
@persistent("forward_sweep")
def forward_sweep() -> ForwardSweep:
    """The whole forward sweep with the paper's choices of ψ (cached on disk)."""
    first = first_reduction()
    return ForwardSweep(first=first, second=second_reduction(first))

r"""The closed loop linearised symbolically at the upright, its characteristic polynomial in closed form,
and the gain placement that inverts it.

The closed loop ẋ = F(x) = f(x) + g(x) u(x) of the plant with the quotient law is linearised at
the upright x = 0 (where u = 0): A = ∂f/∂x(0) + g(0) ∇u(0). ∇u(0) is obtained from the symbolic
law ``backward_sweep().law_in_x`` by a first-order walk over its expression tree
(:func:`first_order_expansion`: value and gradient at the point for every sub-expression, each
cancelled as a rational function of c1…c5, k1…k4, g), so no huge derivative is ever formed.

For the undamped plant (the paper's premise) the characteristic polynomial factors as

.. math::

    \det(sI - A) = \left(s + \frac{k_1}{c_1 + c_2 + 2c_3}\right)(s + k_2)(s + k_3)(s + k_4),

one factor per design step (y1 relaxes at k1/M11(0), then e1, e2, e3 at k2, k3, k4), which is
what :func:`place_gains` inverts.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike

from qtoolkit.core import notation
from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.notation import GAINS, b1, b2, c1, c2, c3, c4, c5, g
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import backward_sweep
from qtoolkit.model import derivation
from qtoolkit.model.cache import persistent

__all__ = [
    "PLACEMENT_DIGITS", "STATES", "SymbolicLinearization", "first_order_expansion", "place_gains", "s",
    "symbolic_linearization"
]

#: The Laplace variable of the characteristic polynomial.
s = sp.Symbol("s")
STATES = notation.STATE
#: Digits of a requested eigenvalue when it is substituted into a factor to solve for its gain:
#: beyond double precision, so that the solve adds no rounding of its own.
PLACEMENT_DIGITS = 30


def first_order_expansion(
    expression: sp.Expr, point: dict[sp.Symbol, sp.Expr], variables: tuple[sp.Symbol, ...] = STATES
) -> tuple[sp.Expr, tuple[sp.Expr, ...]]:
    """Value and gradient of ``expression`` at ``point`` (exact), by forward differentiation.

    Every sub-expression is evaluated to its (value, gradient) at the point and cancelled; a
    function node F(a1, …) contributes Σ_i ∂_iF(a(point)) ∇a_i with sympy's ``fdiff`` (so
    :class:`qtoolkit.core.notation.Zeta`, whose derivative is its integrand, is handled like sin).
    """
    count = len(variables)
    zero = (sp.Integer(0),) * count
    memo: dict[sp.Expr, tuple[sp.Expr, tuple[sp.Expr, ...]]] = {}
    variable_set = set(variables)

    def walk(node: sp.Expr) -> tuple[sp.Expr, tuple[sp.Expr, ...]]:
        if node in memo:
            return memo[node]
        if node.is_Symbol and node in variable_set:
            index = variables.index(node)
            result = (point[node], tuple(sp.Integer(int(j == index)) for j in range(count)))
        elif not (node.free_symbols & variable_set):
            result = (node, zero)
        elif node.is_Add:
            parts = [walk(argument) for argument in node.args]
            result = (
                sp.Add(*(value for value, _ in parts)),
                tuple(sp.Add(*(gradient[j] for _, gradient in parts)) for j in range(count)),
            )
        elif node.is_Mul:
            parts = [walk(argument) for argument in node.args]
            values = [value for value, _ in parts]
            gradient = []
            for j in range(count):
                terms = [
                    sp.Mul(*values[:i], part_gradient[j], *values[i + 1 :])
                    for i, (_, part_gradient) in enumerate(parts)
                    if part_gradient[j] != 0
                ]
                gradient.append(sp.Add(*terms))
            result = (sp.Mul(*values), tuple(gradient))
        elif node.is_Pow:
            base, exponent = node.args
            if exponent.free_symbols & variable_set:
                raise NotImplementedError(f"variable exponent in {node}")
            base_value, base_gradient = walk(base)
            slope = exponent * base_value ** (exponent - 1)
            result = (base_value**exponent, tuple(slope * entry if entry != 0 else entry for entry in base_gradient))
        elif isinstance(node, sp.Function):
            parts = [walk(argument) for argument in node.args]
            values = [value for value, _ in parts]
            placeholders = sp.symbols(f"a0:{len(node.args)}", real=True)
            generic = node.func(*placeholders)
            gradient = list(zero)
            for i, (_, part_gradient) in enumerate(parts):
                if any(entry != 0 for entry in part_gradient):
                    slope = generic.fdiff(i + 1).subs(dict(zip(placeholders, values)), simultaneous=True)
                    gradient = [gradient[j] + slope * part_gradient[j] for j in range(count)]
            result = (node.func(*values), tuple(gradient))
        else:
            raise NotImplementedError(f"cannot expand {type(node).__name__}: {node}")
        result = (sp.cancel(result[0]), tuple(sp.cancel(entry) for entry in result[1]))
        memo[node] = result
        return result

    return walk(sp.sympify(expression))


@dataclass(frozen=True)
class SymbolicLinearization:
    """The closed loop's Jacobian at the upright, symbolic in k1…k4, c1…c5, g, b1, b2.

    ``law_gradient`` is ∇u(0); ``jacobian`` A (not simplified); ``characteristic_polynomial`` det(sI − A) of the
    undamped plant (b1 = b2 = 0), factored; ``eigenvalues`` its roots (one per factor, in the
    order of the gains they contain: eigenvalue i is set by k_i); ``gain_of_factor`` the gain each
    linear factor contains.
    """

    law_gradient: tuple[sp.Expr, ...]
    jacobian: sp.Matrix
    characteristic_polynomial: sp.Expr
    factors: tuple[sp.Expr, ...]
    eigenvalues: tuple[sp.Expr, ...]
    gain_of_factor: tuple[sp.Symbol, ...]

    def closed_form_text(self) -> str:
        """The eigenvalues as functions of the gains and constants, one line."""
        return ", ".join(f"λ{i + 1} = {sp.sstr(value)}" for i, value in enumerate(self.eigenvalues))

    def negative_for_all_positive_gains(self) -> bool:
        """Every eigenvalue negative for every positive gain and constants (Section V's local stability).

        sympy decides the sign from the symbols' assumptions (gains and c1…c5 positive).
        """
        return all(value.is_negative is True for value in self.eigenvalues)


@lru_cache(maxsize=None)
@persistent("symbolic_linearization")
def symbolic_linearization() -> SymbolicLinearization:
    """Derive A(k, c, g, b) and factor its characteristic polynomial (cached on disk)."""
    origin = {state: sp.Integer(0) for state in STATES}
    value, gradient = first_order_expansion(backward_sweep().law_in_x, origin)
    if value != 0:
        raise ComputationFailed(f"the law does not vanish at the upright: u(0) = {value}")
    model = derivation.derive_lumped()
    drift_jacobian = model.f.jacobian(sp.Matrix(STATES)).subs(origin)
    input_at_origin = model.g.subs(origin)
    jacobian = drift_jacobian + input_at_origin * sp.Matrix([gradient])
    polynomial = _characteristic_polynomial(jacobian.subs({b1: 0, b2: 0}))
    factors, eigenvalues, gains_used = _linear_factors(polynomial)
    return SymbolicLinearization(gradient, jacobian, polynomial, factors, eigenvalues, gains_used)


def _characteristic_polynomial(jacobian: sp.Matrix) -> sp.Expr:
    """det(sI − A), factored, for A = [[0, I], [A_q, A_v]] (the first two rows are ẋ1 = x3, ẋ2 = x4).

    det(sI − A) = det(s² I − s A_v − A_q) (a 2 × 2 determinant), computed in sympy's sparse
    rational-function field, where the cancellation is far cheaper than ``cancel`` on the
    expanded expression.
    """
    if jacobian[:2, :] != sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1]]):
        raise ComputationFailed("the closed-loop Jacobian is not in second-order form")
    generators = sorted(jacobian.free_symbols, key=str)
    field_of_functions, *_ = sp.field([s, *generators], sp.QQ)
    stiffness, damping = jacobian[2:, :2], jacobian[2:, 2:]
    pencil = [
        [field_of_functions.from_expr(sp.together((s**2 if i == j else 0) - s * damping[i, j] - stiffness[i, j])) for j in range(2)]
        for i in range(2)
    ]
    determinant = pencil[0][0] * pencil[1][1] - pencil[0][1] * pencil[1][0]
    return sp.factor(determinant.as_expr())


def _linear_factors(polynomial: sp.Expr) -> tuple[tuple, tuple, tuple]:
    """Split the factored polynomial into factors linear in s, each containing one gain."""
    _, factor_list = sp.factor_list(sp.numer(sp.together(polynomial)), s)
    by_gain: dict[sp.Symbol, tuple[sp.Expr, sp.Expr]] = {}
    for factor, multiplicity in factor_list:
        if not factor.has(s):
            continue
        if sp.degree(factor, s) != 1:
            raise ComputationFailed(f"the characteristic polynomial has a non-linear factor {factor}")
        gains = factor.free_symbols & set(GAINS)
        if len(gains) != 1 or multiplicity != 1:
            raise ComputationFailed(f"factor {factor} does not contain exactly one gain once")
        (gain,) = gains
        (root,) = sp.solve(factor, s)
        by_gain[gain] = (factor, sp.simplify(root))
    if set(by_gain) != set(GAINS):
        raise ComputationFailed(f"not every gain sets one eigenvalue: {sp.factor(polynomial)}")
    ordered = [by_gain[gain] for gain in GAINS]
    return tuple(f for f, _ in ordered), tuple(r for _, r in ordered), tuple(GAINS)


def place_gains(eigenvalues: ArrayLike, params: AcrobotParams) -> tuple[float, float, float, float]:
    """Gains k1…k4 that put the closed-loop eigenvalues of the design model at ``eigenvalues``.

    Eigenvalue i is assigned to the factor of the characteristic polynomial that contains k_i
    (:func:`symbolic_linearization`): λ1 = −k1/(c1 + c2 + 2c3), λ2 = −k2, λ3 = −k3, λ4 = −k4 for
    the undamped design model. Damping of ``params`` is not part of the design (the law ignores
    it); the eigenvalues of a damped plant with these gains are those of
    :func:`qtoolkit.checks.eigenvalues.compare_eigenvalues`.

    Raises
    ------
    InputError
        when a requested eigenvalue is not realisable: the structure gives each eigenvalue as a
        real, linear function of one gain, so it must be real, and positive gains make it negative.
    """
    requested = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    if requested.shape != (4,) or not np.all(np.isfinite(requested)):
        raise InputError(f"place needs four finite eigenvalues, got {np.asarray(eigenvalues).tolist()}")
    linearization = symbolic_linearization()
    constants = params.lumped_constants()
    values = {c1: constants.c1, c2: constants.c2, c3: constants.c3, c4: constants.c4, c5: constants.c5, g: params.g}
    gains = []
    for index, (target, factor, gain) in enumerate(zip(requested, linearization.factors, linearization.gain_of_factor)):
        if abs(target.imag) > 0:
            raise InputError(
                f"eigenvalue {index + 1} = {target} is complex: the closed-loop eigenvalues are "
                f"{linearization.closed_form_text()}, real for real gains"
            )
        # A gain symbol without the positivity assumption, so that sympy reports any solution.
        unknown = sp.Symbol(str(gain), real=True)
        target_value = sp.Float(target.real, PLACEMENT_DIGITS)
        solutions = sp.solve(factor.subs(values).subs(gain, unknown).subs(s, target_value), unknown)
        if len(solutions) != 1:
            raise ComputationFailed(f"factor {factor} does not determine {gain} uniquely: {solutions}")
        value = float(solutions[0])
        if not value > 0:
            raise InputError(
                f"eigenvalue {index + 1} = {target.real:g} needs {gain} = {value:g}, not a positive gain "
                f"({linearization.eigenvalues[index]} < 0 for every positive {gain})"
            )
        gains.append(value)
    return tuple(gains)

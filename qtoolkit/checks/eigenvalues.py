r"""Closed-loop eigenvalues at the upright, three ways, their accuracy, and gain placement.

The closed loop ẋ = F(x) = f(x) + g(x) u(x) of the plant with the quotient law is linearised at
the upright x = 0 (where u = 0):

1. **analytic**: A = ∂f/∂x(0) + g(0) ∇u(0), exact. ∇u(0) is obtained from the symbolic law
   ``backward_sweep().law_in_x`` by a first-order walk over its expression tree
   (:func:`first_order_expansion`: value and gradient at the point for every sub-expression,
   each cancelled as a rational function of c1…c5, k1…k4, g), so no huge derivative is ever
   formed. With exact rational parameters the eigenvalues are exact (rational roots, or
   roots of square-free factors to 30 digits).
2. **drake**: ``pydrake.systems.primitives.Linearize`` of the closed-loop diagram
   (``AcrobotPlant`` + :class:`qtoolkit.control.quotient.QuotientController` in AutoDiffXd) at
   θ = (π, 0, 0, 0).
3. **finite differences**: central differences of F on the toolkit's compiled model, step h;
   error O(h²) (truncation) + O(ε/h) (rounding), estimated by Richardson (h vs 2h).

The structure (undamped plant, the paper's premise), computed symbolically: the characteristic
polynomial factors as

.. math::

    \det(sI - A) = \left(s + \frac{k_1}{c_1 + c_2 + 2c_3}\right)(s + k_2)(s + k_3)(s + k_4),

(one factor per design step: y1 relaxes at k1/M11(0), then e1, e2, e3 at k2, k3, k4), which
is what :func:`place_gains` inverts. Repeated eigenvalues are defective here (one Jordan block
per repeated value), so a Jacobian error δ moves them by ~δ^(1/m) (m the block size); each
method's eigenvalues are reported with that sensitivity, measured by seeded random
perturbations of the exact matrix of the method's own Jacobian-error size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from numpy.typing import ArrayLike, NDArray

from qtoolkit.core import notation
from qtoolkit.model import derivation
from qtoolkit.model.cache import persistent
from qtoolkit.method.backward import AngleTreatment, backward_sweep, check_gains
from qtoolkit.core.notation import b1, b2, c1, c2, c3, c4, c5, g
from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.notation import GAINS

s = sp.Symbol("s")
STATES = notation.STATE
METHODS = ("analytic", "drake", "finite_differences")
#: Central-difference step [rad, rad/s]: near ε^(1/3) ≈ 6e-6, the step that balances the O(h²)
#: truncation against the O(ε/h) rounding error.
FINITE_DIFFERENCE_STEP = 1e-5


# -- the symbolic linearisation ------------------------------------------------------------------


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


@lru_cache(maxsize=None)
@persistent("symbolic_linearization")
def symbolic_linearization() -> SymbolicLinearization:
    """Derive A(k, c, g, b) and factor its characteristic polynomial (cached; ~20 s of CPU)."""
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
    return SymbolicLinearization(
        law_gradient=gradient,
        jacobian=jacobian,
        characteristic_polynomial=polynomial,
        factors=factors,
        eigenvalues=eigenvalues,
        gain_of_factor=gains_used,
    )


def _characteristic_polynomial(jacobian: sp.Matrix) -> sp.Expr:
    """det(sI − A), factored, for A = [[0, I], [A_q, A_v]] (the first two rows are ẋ1 = x3, ẋ2 = x4).

    det(sI − A) = det(s² I − s A_v − A_q) (a 2 × 2 determinant), computed in sympy's sparse
    rational-function field: ~10× faster than ``cancel`` on the expanded expression, which took
    minutes here.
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


# -- exact numbers for given parameters ---------------------------------------------------------


def exact_rational(value: float) -> sp.Rational:
    """The rational of a float's shortest decimal form (0.083 → 83/1000): Table I is decimal."""
    return sp.Rational(repr(float(value)))


def exact_values(params: AcrobotParams, gains: ArrayLike) -> dict[sp.Symbol, sp.Rational]:
    """k1…k4, c1…c5 (from the exact physical parameters), g, b1, b2 as exact rationals."""
    physical = {symbol: exact_rational(getattr(params, str(symbol))) for symbol in notation.PHYSICAL}
    constants = {symbol: expression.subs(physical) for symbol, expression in derivation.identify_lumped_constants().items()}
    values = dict(zip(GAINS, (exact_rational(k) for k in check_gains(gains))))
    values.update(constants)
    values.update({g: exact_rational(params.g), b1: exact_rational(params.b1), b2: exact_rational(params.b2)})
    return values


@dataclass(frozen=True)
class ExactEigenvalue:
    """One distinct eigenvalue of the exact Jacobian: value (30 digits), multiplicities, exact form."""

    value: complex
    algebraic_multiplicity: int
    geometric_multiplicity: int
    exact: str

    @property
    def largest_jordan_block(self) -> int:
        """Upper bound on the largest Jordan block (equality when there is one block)."""
        return self.algebraic_multiplicity - self.geometric_multiplicity + 1


def exact_jacobian(params: AcrobotParams, gains: ArrayLike) -> sp.Matrix:
    """A with exact rational entries for these parameters and gains.

    Every free symbol is replaced by a number, so ``xreplace`` (structural) is exact here; it
    is ~40× faster than ``subs`` on this matrix (0.02 s against 0.78 s, measured).
    """
    return symbolic_linearization().jacobian.xreplace(exact_values(params, gains)).applyfunc(sp.cancel)


def exact_eigenvalues(params: AcrobotParams, gains: ArrayLike) -> list[ExactEigenvalue]:
    """The distinct eigenvalues of the exact A with their multiplicities (sorted by real part).

    Square-free factorisation of the exact characteristic polynomial gives the algebraic
    multiplicities; the geometric multiplicity is 4 − rank(A − λI), exact for rational λ.
    """
    matrix = exact_jacobian(params, gains)
    polynomial = sp.Poly((s * sp.eye(4) - matrix).det(method="berkowitz"), s)
    results = []
    for factor, multiplicity in polynomial.sqf_list()[1]:
        for root in factor.all_roots():
            if multiplicity == 1:
                geometric = 1
            elif root.is_Rational:
                geometric = 4 - (matrix - root * sp.eye(4)).rank()
            else:
                numeric = np.array(matrix.evalf(30).tolist(), dtype=float) - complex(root.evalf(30)) * np.eye(4)
                geometric = 4 - int(np.linalg.matrix_rank(numeric, tol=1e-6))
            results.append(
                ExactEigenvalue(
                    value=complex(root.evalf(30)),
                    algebraic_multiplicity=int(multiplicity),
                    geometric_multiplicity=int(geometric),
                    exact=sp.sstr(root) if root.is_Rational else sp.sstr(root.evalf(30)),
                )
            )
    return sorted(results, key=lambda item: (item.value.real, item.value.imag))


# -- the three Jacobians ---------------------------------------------------------------------------


def analytic_jacobian(params: AcrobotParams, gains: ArrayLike) -> NDArray[np.float64]:
    """The exact A rounded to floats."""
    return np.array(exact_jacobian(params, gains).evalf(20).tolist(), dtype=float)


def drake_jacobian(params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped") -> NDArray[np.float64]:
    """A from Drake's ``Linearize`` of AcrobotPlant + QuotientController at θ = (π, 0, 0, 0).

    Drake's θ differs from the paper's x by a constant shift of θ1, so the Jacobians coincide.
    """
    from pydrake.systems.primitives import Linearize

    from qtoolkit.sim.closed_loop import build_closed_loop_diagram, plant_from_params
    from qtoolkit.control.quotient import QuotientControllerSpec

    built = build_closed_loop_diagram(
        plant=plant_from_params(params, name="linearised"),
        controller=QuotientControllerSpec(params, gains, angles=angles),
    )
    context = built.create_context()
    built.set_paper_state(context, np.zeros(4))
    linear = Linearize(built.diagram, context)
    return np.asarray(linear.A(), dtype=float)


def closed_loop_field(params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped"):
    """F(x) = f(x) + g(x) u(x) on the toolkit's compiled model, vectorised over (..., 4)."""
    from qtoolkit.method.backward import QuotientLaw
    from qtoolkit.model.dynamics import AcrobotModel

    model = AcrobotModel(params)
    law = QuotientLaw(params, gains, angles=angles)
    return lambda x: model.xdot(x, law.torque(x))


def finite_difference_jacobian(
    params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped", step: float = FINITE_DIFFERENCE_STEP
) -> tuple[NDArray[np.float64], float]:
    """Central differences of F at 0 with step h, and an error estimate ‖A_h − A_2h‖₂/3.

    Central differences have error c h² + O(h⁴) (+ rounding ~ε‖F‖/h); A_h − A_2h = −3c h², so
    a third of it estimates the error of A_h (Richardson).
    """
    field_function = closed_loop_field(params, gains, angles=angles)

    def central(h: float) -> NDArray[np.float64]:
        displacements = np.eye(4) * h
        forward = field_function(displacements)
        backward = field_function(-displacements)
        return ((forward - backward) / (2.0 * h)).T

    fine, coarse = central(step), central(2.0 * step)
    return fine, float(np.linalg.norm(fine - coarse, 2) / 3.0)


# -- accuracy of eigenvalues -------------------------------------------------------------------------


def eigenvalue_sensitivity(
    matrix: NDArray[np.float64],
    eigenvalue: complex,
    *,
    perturbation: float,
    neighbours: ArrayLike = (),
    samples: int = 64,
    seed: int = 12345,
) -> float:
    """How far the eigenvalues at ``eigenvalue`` move under perturbations E with ‖E‖₂ = perturbation.

    The largest deviation seen over ``samples`` seeded Gaussian perturbations of that norm, among
    the perturbed eigenvalues closer to ``eigenvalue`` than half the distance to the nearest of
    the other distinct eigenvalues ``neighbours``. For a Jordan block of size m it scales like
    perturbation^(1/m); for a simple eigenvalue like κ · perturbation (κ its condition number).
    """
    rng = np.random.default_rng(seed)
    others = np.asarray(neighbours, dtype=complex)
    others = others[np.abs(others - eigenvalue) > 0]
    radius = np.min(np.abs(others - eigenvalue), initial=np.inf) / 2.0
    worst = 0.0
    for _ in range(samples):
        noise = rng.standard_normal(matrix.shape)
        noise *= perturbation / np.linalg.norm(noise, 2)
        moved = np.linalg.eigvals(matrix + noise)
        near = moved[np.abs(moved - eigenvalue) < radius]
        if len(near):
            worst = max(worst, float(np.max(np.abs(near - eigenvalue))))
    return worst


@dataclass(frozen=True)
class MethodEigenvalues:
    """One method's eigenvalues, its Jacobian's error and how accurately each eigenvalue is known.

    ``jacobian_error`` is ‖A_method − A_exact‖₂ (or the method's own estimate for finite
    differences when larger); ``uncertainty[i]`` the sensitivity of the exact eigenvalue nearest
    to ``eigenvalues[i]`` under perturbations of that size; ``error[i]`` its distance from it.
    """

    method: str
    jacobian: NDArray[np.float64]
    eigenvalues: NDArray[np.complex128]
    jacobian_error: float
    error: NDArray[np.float64]
    uncertainty: NDArray[np.float64]
    note: str = ""

    def pairs(self) -> list[list[float]]:
        """[[re, im], ...] (for JSON)."""
        return [[float(value.real), float(value.imag)] for value in self.eigenvalues]


@dataclass(frozen=True)
class EigenComparison:
    """The three methods against the exact eigenvalues, for one set of parameters and gains."""

    params: AcrobotParams
    gains: tuple[float, float, float, float]
    exact: list[ExactEigenvalue]
    methods: dict[str, MethodEigenvalues]
    closed_form: str
    agree: bool
    #: per method, the mean of its eigenvalues nearest to each exact eigenvalue, [re, im]
    cluster_means: dict[str, list[list[float]]] = field(default_factory=dict)

    def summary_lines(self) -> list[str]:
        """A readable account, one line per fact."""
        lines = [f"gains k = {self.gains}", f"closed form (undamped plant): {self.closed_form}"]
        for item in self.exact:
            lines.append(
                f"exact: {item.exact} (≈ {item.value.real:.15g}{item.value.imag:+.3g}j), algebraic multiplicity "
                f"{item.algebraic_multiplicity}, geometric {item.geometric_multiplicity}"
            )
        for name, method in self.methods.items():
            values = ", ".join(f"{value.real:.10g}{value.imag:+.2g}j" for value in method.eigenvalues)
            lines.append(
                f"{name}: {values}; ‖δA‖ = {method.jacobian_error:.1e}; max error {np.max(method.error):.1e} "
                f"(sensitivity at ‖δA‖: {np.max(method.uncertainty):.1e})"
            )
        lines.append(f"methods agree within their sensitivities: {'yes' if self.agree else 'NO'}")
        return lines


def compare_eigenvalues(
    params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped", safety_factor: float = 10.0
) -> EigenComparison:
    """Eigenvalues by the three methods, each with its error and its sensitivity-based uncertainty.

    The methods agree when every eigenvalue of every method is within ``safety_factor`` times its
    sensitivity (plus 1e-12) of the exact one: a repeated eigenvalue is compared with the
    δ^(1/m) scale that its Jordan block implies, not with machine precision.
    """
    gains = check_gains(gains)
    exact = exact_eigenvalues(params, gains)
    exact_matrix = analytic_jacobian(params, gains)
    exact_values_list = np.array([item.value for item in exact])
    jacobians = {
        "analytic": (exact_matrix, np.finfo(float).eps * np.linalg.norm(exact_matrix, 2), "exact matrix rounded to double"),
        "drake": (drake_jacobian(params, gains, angles=angles), None, "pydrake Linearize (AutoDiffXd)"),
    }
    difference, estimate = finite_difference_jacobian(params, gains, angles=angles)
    jacobians["finite_differences"] = (
        difference, estimate, f"central differences, h = {FINITE_DIFFERENCE_STEP:g}, error O(h²) (Richardson estimate {estimate:.1e})"
    )
    methods = {}
    agree = True
    for name, (matrix, own_estimate, note) in jacobians.items():
        deviation = float(np.linalg.norm(matrix - exact_matrix, 2))
        error_size = max(deviation, own_estimate or 0.0, np.finfo(float).eps * np.linalg.norm(exact_matrix, 2))
        eigenvalues = np.sort_complex(np.linalg.eigvals(matrix))
        nearest = [exact_values_list[np.argmin(np.abs(exact_values_list - value))] for value in eigenvalues]
        errors = np.abs(eigenvalues - np.array(nearest))
        sensitivities = {
            value: eigenvalue_sensitivity(exact_matrix, value, perturbation=error_size, neighbours=exact_values_list)
            for value in set(nearest)
        }
        uncertainty = np.array([sensitivities[value] for value in nearest])
        agree &= bool(np.all(errors <= safety_factor * uncertainty + 1e-12))
        methods[name] = MethodEigenvalues(
            method=name, jacobian=matrix, eigenvalues=eigenvalues, jacobian_error=error_size,
            error=errors, uncertainty=uncertainty, note=note,
        )
    cluster_means = {name: _cluster_means(method.eigenvalues, exact_values_list) for name, method in methods.items()}
    return EigenComparison(
        params=params, gains=gains, exact=exact, methods=methods,
        closed_form=symbolic_linearization().closed_form_text(), agree=agree, cluster_means=cluster_means,
    )


def _cluster_means(eigenvalues: NDArray[np.complex128], exact: NDArray[np.complex128]) -> list[list[float]]:
    """Mean of the eigenvalues nearest to each exact one, as [re, im]: the mean of a cluster
    is as well conditioned as the matrix (a trace of its invariant subspace), unlike its members."""
    nearest = np.array([np.argmin(np.abs(exact - value)) for value in eigenvalues])
    means = []
    for index in range(len(exact)):
        members = eigenvalues[nearest == index]
        mean = complex(np.mean(members)) if len(members) else complex("nan")
        means.append([mean.real, mean.imag])
    return means


# -- gain design ------------------------------------------------------------------------------------


def place_gains(eigenvalues: ArrayLike, params: AcrobotParams) -> tuple[float, float, float, float]:
    """Gains k1…k4 that put the closed-loop eigenvalues of the design model at ``eigenvalues``.

    Eigenvalue i is assigned to the factor of the characteristic polynomial that contains k_i
    (:func:`symbolic_linearization`): λ1 = −k1/(c1 + c2 + 2c3), λ2 = −k2, λ3 = −k3, λ4 = −k4 for
    the undamped design model. Damping of ``params`` is not part of the design (the law ignores
    it); the eigenvalues of a damped plant with these gains are those of
    :func:`compare_eigenvalues`.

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
        solutions = sp.solve(factor.subs(values).subs(gain, unknown).subs(s, sp.Float(target.real, 30)), unknown)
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


# -- the paper's claim ----------------------------------------------------------------------------


@dataclass(frozen=True)
class EigenvalueClaimVerdict:
    """Section IV: "k = (10, 1, 1, 1) puts all four eigenvalues at −1", checked."""

    holds: bool
    printed_gains: tuple[float, ...]
    claimed: tuple[float, ...]
    computed: list[ExactEigenvalue]
    gains_for_claim: tuple[float, float, float, float]
    explanation: str
    hypotheses: dict[str, str]


def paper_eigenvalue_claim(params: AcrobotParams | None = None) -> EigenvalueClaimVerdict:
    """Compute the printed gains' eigenvalues, the gains that give the claim, and candidate causes."""
    from qtoolkit.paper.section2 import lumped_constants_as_printed
    from qtoolkit.paper.section4 import CLAIMED_EIGENVALUES, GAINS_AS_PRINTED

    params = params or AcrobotParams.table1()
    computed = exact_eigenvalues(params, GAINS_AS_PRINTED)
    claimed = np.array(CLAIMED_EIGENVALUES, dtype=complex)
    spectrum = np.concatenate([[item.value] * item.algebraic_multiplicity for item in computed])
    holds = bool(np.allclose(np.sort_complex(spectrum), np.sort_complex(claimed), rtol=0, atol=1e-12))
    needed = place_gains(CLAIMED_EIGENVALUES, params)
    linearization = symbolic_linearization()
    first = linearization.eigenvalues[0]
    toolkit_c = params.lumped_constants()
    printed_c = lumped_constants_as_printed(params)
    hypotheses = {
        "toolkit_constants": (
            f"with the toolkit's c (M11(0) = c1 + c2 + 2c3 = {toolkit_c.c1 + toolkit_c.c2 + 2 * toolkit_c.c3:.6g} kg·m²) "
            f"λ1 = −1 needs k1 = {needed[0]:.6g}"
        ),
        "printed_constants": (
            f"with the constants as printed (c2 = m1 lc2² + I2; M11(0) = "
            f"{printed_c.c1 + printed_c.c2 + 2 * printed_c.c3:.6g} kg·m²) λ1 = −1 would need k1 = "
            f"{printed_c.c1 + printed_c.c2 + 2 * printed_c.c3:.6g}"
        ),
    }
    values = ", ".join(f"{item.exact} (×{item.algebraic_multiplicity})" for item in computed)
    if params.b1 == 0 and params.b2 == 0:
        structure = (
            f"λ1 = {first} = {complex(first.subs(exact_values(params, GAINS_AS_PRINTED))).real:.6g}, "
            f"λ2..4 = −k2, −k3, −k4"
        )
    else:
        structure = (
            f"the plant's damping (b1 = {params.b1:g}, b2 = {params.b2:g} N·m·s/rad) is not in the law's design, so "
            f"the closed form {linearization.closed_form_text()} (b = 0) does not apply"
        )
    explanation = (
        f"for k = {GAINS_AS_PRINTED} the eigenvalues are {values}: {structure}. "
        f"All four at −1 for the undamped design model need k = ({', '.join(f'{k:.6g}' for k in needed)})."
    )
    return EigenvalueClaimVerdict(
        holds=holds, printed_gains=tuple(GAINS_AS_PRINTED), claimed=tuple(CLAIMED_EIGENVALUES), computed=computed,
        gains_for_claim=needed, explanation=explanation, hypotheses=hypotheses,
    )

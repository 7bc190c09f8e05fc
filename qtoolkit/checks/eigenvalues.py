r"""Closed-loop eigenvalues at the upright for given parameters and gains, three ways, and their accuracy.

The closed loop ẋ = F(x) = f(x) + g(x) u(x) is linearised at the upright x = 0 by

1. **analytic**: the symbolic A of :func:`qtoolkit.checks.linearization.symbolic_linearization`
   with exact rational parameters (:func:`exact_jacobian`), whose eigenvalues are exact
   (rational roots, or roots of square-free factors to 30 digits);
2. **drake**: ``pydrake.systems.primitives.Linearize`` of the closed-loop diagram
   (``AcrobotPlant`` + the controller of :class:`qtoolkit.control.quotient.QuotientControllerSpec`,
   a ``SymbolicVectorSystem``, in AutoDiffXd) at θ = (π, 0, 0, 0), the plant's block of A;
3. **finite differences**: central differences of F on the toolkit's compiled model, step h;
   error O(h²) (truncation) + O(ε/h) (rounding), estimated by Richardson (h vs 2h).

Repeated eigenvalues are defective here (one Jordan block per repeated value), so a Jacobian
error δ moves them by ~δ^(1/m) (m the block size); each method's eigenvalues are reported with
that sensitivity, measured by seeded random perturbations of the exact matrix of the method's own
Jacobian-error size. Also here: Section IV's claim on the printed gains' eigenvalues, and
Section III-B's on the closed loop at the hanging equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from qtoolkit.checks.linearization import place_gains, s, symbolic_linearization
from qtoolkit.control.registry import check_gain_limit
from qtoolkit.core import notation
from qtoolkit.core.conventions import PAPER_HANGING
from qtoolkit.core.errors import ComputationFailed
from qtoolkit.core.notation import GAINS, b1, b2, g
from qtoolkit.core.numerics import decimal_rational
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import AngleTreatment, QuotientLaw, check_gains
from qtoolkit.model import derivation
from qtoolkit.model.dynamics import AcrobotModel

__all__ = [
    "AGREEMENT_FLOOR", "CLAIM_TOLERANCE", "EQUILIBRIUM_RATE_TOLERANCE", "EXACT_DIGITS",
    "FINITE_DIFFERENCE_STEP", "GEOMETRIC_RANK_TOLERANCE", "METHODS", "SENSITIVITY_SAMPLES",
    "SENSITIVITY_SEED", "EigenComparison", "EigenvalueClaimVerdict", "ExactEigenvalue", "HangingClosedLoop",
    "MethodEigenvalues", "analytic_jacobian", "closed_loop_field", "compare_eigenvalues", "drake_jacobian",
    "eigenvalue_sensitivity", "exact_eigenvalues", "exact_jacobian", "exact_values",
    "finite_difference_jacobian", "hanging_closed_loop", "paper_eigenvalue_claim"
]

METHODS = ("analytic", "drake", "finite_differences")
#: Central-difference step [rad, rad/s]: near ε^(1/3) ≈ 6e-6, the step that balances the O(h²)
#: truncation against the O(ε/h) rounding error.
FINITE_DIFFERENCE_STEP = 1e-5
#: Significant digits of the exact eigenvalues' numerical values.
EXACT_DIGITS = 30
#: Rank tolerance of A − λI for an irrational exact eigenvalue λ (evaluated to
#: :data:`EXACT_DIGITS` digits, then in double): far above that rounding, far below the entries.
GEOMETRIC_RANK_TOLERANCE = 1e-6
#: Seeded Gaussian perturbations per eigenvalue in :func:`eigenvalue_sensitivity`, and their seed
#: (fixed, so that the reported sensitivities are repeatable).
SENSITIVITY_SAMPLES = 64
SENSITIVITY_SEED = 12345
#: Absolute slack [1/s] added to a method's allowed eigenvalue error: a simple eigenvalue of an
#: exactly representable matrix has a sensitivity of ~0, and rounding still moves it by ~1e-15.
AGREEMENT_FLOOR = 1e-12
#: The claimed eigenvalues hold when the exact ones equal them to this [1/s]: the exact values
#: are rational or known to :data:`EXACT_DIGITS` digits.
CLAIM_TOLERANCE = 1e-12
#: A state is an equilibrium of the closed loop when |ẋ| is below this: ẋ is computed from exact
#: expressions in double, so an equilibrium gives rounding only.
EQUILIBRIUM_RATE_TOLERANCE = 1e-9


# -- exact numbers for given parameters ---------------------------------------------------------


def exact_values(params: AcrobotParams, gains: ArrayLike) -> dict[sp.Symbol, sp.Rational]:
    """k1…k4, c1…c5 (from the exact physical parameters), g, b1, b2 as exact rationals.

    Every float is read as its shortest decimal (:func:`qtoolkit.core.numerics.decimal_rational`):
    Table I is given in decimal, and its exact eigenvalues are then readable (−10/9, say).
    """
    physical = {symbol: decimal_rational(getattr(params, str(symbol))) for symbol in notation.PHYSICAL}
    constants = {symbol: expression.subs(physical) for symbol, expression in derivation.identify_lumped_constants().items()}
    values = dict(zip(GAINS, (decimal_rational(k) for k in check_gains(gains))))
    values.update(constants)
    values.update({g: decimal_rational(params.g), b1: decimal_rational(params.b1), b2: decimal_rational(params.b2)})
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

    Every free symbol is replaced by a number, so ``xreplace`` (structural) is exact here, and
    much faster than ``subs`` on this matrix.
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
                numeric = (
                    np.array(matrix.evalf(EXACT_DIGITS).tolist(), dtype=float)
                    - complex(root.evalf(EXACT_DIGITS)) * np.eye(4)
                )
                geometric = 4 - int(np.linalg.matrix_rank(numeric, tol=GEOMETRIC_RANK_TOLERANCE))
            results.append(
                ExactEigenvalue(
                    value=complex(root.evalf(EXACT_DIGITS)),
                    algebraic_multiplicity=int(multiplicity),
                    geometric_multiplicity=int(geometric),
                    exact=sp.sstr(root) if root.is_Rational else sp.sstr(root.evalf(EXACT_DIGITS)),
                )
            )
    return sorted(results, key=lambda item: (item.value.real, item.value.imag))


# -- the three Jacobians ---------------------------------------------------------------------------


def analytic_jacobian(params: AcrobotParams, gains: ArrayLike) -> NDArray[np.float64]:
    """The exact A rounded to floats."""
    return np.array(exact_jacobian(params, gains).evalf(20).tolist(), dtype=float)


def drake_jacobian(params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped") -> NDArray[np.float64]:
    """A from Drake's ``Linearize`` of AcrobotPlant + the quotient controller at θ = (π, 0, 0, 0), the plant's block.

    Drake's θ differs from the paper's x by a constant shift of θ1, so the Jacobians coincide.
    """
    from pydrake.systems.primitives import Linearize

    from qtoolkit.control.quotient import QuotientControllerSpec
    from qtoolkit.robots.registry import plant_from_params
    from qtoolkit.sim.diagram import build_closed_loop_diagram

    plant = plant_from_params(params, name="linearised")
    controller = QuotientControllerSpec(params, gains, angles=angles)
    built = build_closed_loop_diagram(plant=plant, controller=controller)
    context = built.create_context()
    built.set_paper_state(context, np.zeros(4))
    try:
        linearised = Linearize(built.diagram, context)
    except RuntimeError as error:
        # Drake refuses when ẋ(0) is not zero to its tolerance: the law did not vanish at the
        # upright in floating point (it does exactly), which only absurd gains bring about.
        text = str(error).strip().splitlines()
        raise ComputationFailed(f"Drake's Linearize failed at the upright: {text[0] if text else type(error).__name__}") from None
    plant = built.plant_state_indices()  # the controller's constant placeholder state is not the arm's
    return np.asarray(linearised.A(), dtype=float)[np.ix_(plant, plant)]


def closed_loop_field(params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped"):
    """F(x) = f(x) + g(x) u(x) on the toolkit's compiled model, vectorised over (..., 4)."""
    model = AcrobotModel(params)
    law = QuotientLaw(params, gains, angles=angles)
    return lambda x: model.xdot(x, law.torque(x))


def finite_difference_jacobian(
    params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment = "unwrapped", step: float = FINITE_DIFFERENCE_STEP
) -> tuple[NDArray[np.float64], float]:
    """Central differences of F at 0 with step h, and an error estimate ‖A_h − A_2h‖₂/3.

    Central differences have error c h² + O(h⁴) (+ rounding ~ε‖F‖/h); A_h − A_2h = −3c h², so
    a third of it estimates the error of A_h (Richardson). The four displaced states of each side
    are evaluated as one batch of the vectorised F.
    """
    field_function = closed_loop_field(params, gains, angles=angles)

    def central(h: float) -> NDArray[np.float64]:
        displacements = np.eye(4) * h
        return ((field_function(displacements) - field_function(-displacements)) / (2.0 * h)).T

    fine, coarse = central(step), central(2.0 * step)
    return fine, float(np.linalg.norm(fine - coarse, 2) / 3.0)


# -- accuracy of eigenvalues -------------------------------------------------------------------------


def eigenvalue_sensitivity(
    matrix: NDArray[np.float64],
    eigenvalue: complex,
    *,
    perturbation: float,
    neighbours: ArrayLike = (),
    samples: int = SENSITIVITY_SAMPLES,
    seed: int = SENSITIVITY_SEED,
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
    sensitivity (plus :data:`AGREEMENT_FLOOR`) of the exact one: a repeated eigenvalue is
    compared with the δ^(1/m) scale that its Jordan block implies, not with machine precision.

    Raises
    ------
    InputError
        for gains that are not positive and finite or exceed :data:`qtoolkit.control.registry.MAX_GAIN`.
    ComputationFailed
        when a method's Jacobian cannot be computed or is not finite.
    """
    gains = check_gain_limit(gains)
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
        if not np.all(np.isfinite(matrix)):
            # LAPACK would print its own complaints and return garbage for a non-finite matrix.
            raise ComputationFailed(f"the {name} Jacobian at the upright is not finite for gains {list(gains)}")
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
        agree &= bool(np.all(errors <= safety_factor * uncertainty + AGREEMENT_FLOOR))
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


# -- the paper's claims ----------------------------------------------------------------------------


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
    holds = bool(np.allclose(np.sort_complex(spectrum), np.sort_complex(claimed), rtol=0, atol=CLAIM_TOLERANCE))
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


@dataclass(frozen=True)
class HangingClosedLoop:
    """The closed loop at the open-loop stable equilibrium x = (π, 0, 0, 0) (Section III-B's claim).

    ``torque`` [N·m] is the law's u there; ``rate`` the closed-loop ẋ; ``is_equilibrium`` whether
    |ẋ| ≤ :data:`EQUILIBRIUM_RATE_TOLERANCE`.
    """

    torque: float
    rate: NDArray[np.float64]
    is_equilibrium: bool


def hanging_closed_loop(params: AcrobotParams, gains: ArrayLike) -> HangingClosedLoop:
    """The law's torque and the closed-loop rate at the hanging equilibrium (unwrapped angles)."""
    law = QuotientLaw(params, gains, angles="unwrapped")
    torque = float(law.torque(PAPER_HANGING))
    rate = AcrobotModel(params).xdot(PAPER_HANGING, torque)
    return HangingClosedLoop(
        torque=torque, rate=rate, is_equilibrium=not np.linalg.norm(rate) > EQUILIBRIUM_RATE_TOLERANCE
    )

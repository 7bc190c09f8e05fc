r"""Section III of the paper checked equation by equation against the dynamics and the recomputed sweep.

Every printed equation (transcribed, untouched, in :mod:`qtoolkit.paper.section3a` and
:mod:`qtoolkit.paper.section3b`) is compared with the truth in two ways:

* **numerically, always**: at seeded random states x (x1, x2 uniform in (−π, π), x3, x4 uniform
  in (−2, 2) rad/s, u uniform in (−5, 5) N·m, gains k uniform in (0.5, 10)), the printed
  right-hand side is evaluated at the coordinates that its premise defines and compared with the
  rate that the chain rule gives along the toolkit's *physical* dynamics
  (:class:`qtoolkit.model.dynamics.AcrobotModel`, derived from the Lagrangian in m, l, I, g); and
* **symbolically, where sympy can decide**: printed − derived (from :mod:`qtoolkit.method.sweep` and
  :mod:`qtoolkit.method.backward`) is cancelled, factored and, below a size budget, simplified. A
  difference that reduces to 0 is ``"zero"``; one that does not and whose numeric residual is
  far from zero is ``"nonzero"``; otherwise ``"undecided"``.

The verdict of a check is decided by the numeric residual only:
``holds`` iff |printed − truth| ≤ ATOL + RTOL·|truth| at every sample (RTOL = ATOL = 1e-9: the
compiled expressions agree to ~1e-14, so this leaves five orders of magnitude for rounding while
any real discrepancy of the equations, a term or a sign, is of the size of the terms
themselves). Nothing about which equation is wrong is written here: the transcriptions come in,
verdicts come out.

Premises. The printed equations are not mutually consistent, so each check says which premise
its main verdict assumes and evaluates the other readings as well. For (9)–(11) the readings of
the coordinates are

``printed Φ_z``  y = Φ_z(ẑ) with Φ_z and Φ *as printed* (y1 = z1 − ζ(z2) = x1 − ζ(x2)) — the main one;
``printed q``    y1 = q1 − ζ(q2) and y2 as printed "in the original variables", q1 = x1 + π/2;
``toolkit``      the toolkit's derived coordinates (:attr:`qtoolkit.method.sweep.SecondReduction.y_in_x`);
``relative``     the equation re-derived from the *preceding printed* equations (e.g. (9) from the
                 printed (8) through the printed Φ_z), which shows where an error is inherited.

Where a check fails (under its main premise, or under the toolkit's coordinates), ``corrected`` is
the form the toolkit derived, with its own residual against the dynamics.

A self-consistency suite verifies the recomputed sweep itself against the dynamics;
``qtoolkit equations`` exits 1 when it fails.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from qtoolkit.core import notation
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_matrix
from qtoolkit.core.notation import c1, c2, c3, c4, c5, g, u, x1, x2, x3, x4
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper import section2, section3a, section3b
from qtoolkit.core.notation import GAINS, k1, k2, y3d
from qtoolkit.method.sweep import forward_sweep, tidy, undamped_lumped_fields
from qtoolkit.core.notation import Y, Z, Zeta, y1, y2, y3, z1, z2, z3, z4
from qtoolkit.method.zeta import ZetaFindings, zeta_derivative, zeta_expression, zeta_findings

Verdict = Literal["holds", "fails"]
SymbolicStatus = Literal["zero", "nonzero", "undecided", "not applicable"]

#: Relative and absolute tolerance of every numeric verdict (see the module docstring).
RTOL = 1e-9
ATOL = 1e-9
#: Expressions larger than this (sympy ``count_ops``) are only cancelled and factored, never
#: passed to ``sympy.simplify``, whose trigonometric search can take minutes on them.
SIMPLIFY_BUDGET = 250

X = notation.STATE
CONSTANTS = (c1, c2, c3, c4, c5, g)
_ZETA_DISPLAY = sp.Function("zeta")


# -- result types --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reading:
    """One reading of a printed equation: a premise, its verdict and the residual behind it."""

    premise: str
    verdict: Verdict
    max_residual: float
    symbolic: SymbolicStatus = "not applicable"
    note: str = ""

    def as_dict(self) -> dict:
        return {
            "premise": self.premise,
            "verdict": self.verdict,
            "max_residual": _json_float(self.max_residual),
            "symbolic": self.symbolic,
            "note": self.note,
        }


@dataclass(frozen=True)
class EquationCheck:
    """The verdict on one printed equation or claim, ready to be typeset.

    Attributes
    ----------
    id, title, source : str
        Identifier (``eq6``, ``y1``, ...), a short title, and where it is printed.
    printed : sympy object
        The transcription as printed (ζ as :class:`qtoolkit.core.notation.Zeta`).
    printed_latex : str
        ``sympy.latex`` of it (ζ shown as ζ).
    verdict : {"holds", "fails"}
        Decided by the numeric residual under ``premise``.
    max_residual : float
        The figure the verdict is decided by (see ``measure``).
    measure : str
        What ``max_residual`` measures, and when the verdict is ``holds``.
    premise : str
        The premise of the main verdict.
    symbolic : {"zero", "nonzero", "undecided", "not applicable"}
        The symbolic comparison with the toolkit's derivation, where one applies.
    readings : tuple of Reading
        The other readings (premise, verdict, residual).
    corrected, corrected_latex : sympy object or None, str or None
        The form the toolkit derived, when the printed one fails under the main premise or under
        the toolkit's own coordinates.
    corrected_residual : float or None
        The corrected form's residual against the dynamics (≈ 0 when it is right).
    corrected_premise : str or None
        The coordinates in which the corrected form holds.
    note : str
        One line: why the verdict is what it is.
    details : dict
        Further computed figures (JSON-ready), for the report.
    """

    id: str
    title: str
    source: str
    printed: object
    printed_latex: str
    verdict: Verdict
    max_residual: float
    measure: str
    premise: str
    symbolic: SymbolicStatus
    readings: tuple[Reading, ...]
    corrected: object | None
    corrected_latex: str | None
    corrected_residual: float | None
    corrected_premise: str | None
    note: str
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "id": self.id,
            "title": self.title,
            "source": self.source,
            "verdict": self.verdict,
            "max_residual": _json_float(self.max_residual),
            "measure": self.measure,
            "premise": self.premise,
            "symbolic": self.symbolic,
            "printed": display_string(self.printed),
            "printed_latex": self.printed_latex,
            "readings": [reading.as_dict() for reading in self.readings],
            "corrected": None if self.corrected is None else display_string(self.corrected),
            "corrected_latex": self.corrected_latex,
            "corrected_residual": _json_float(self.corrected_residual),
            "corrected_premise": self.corrected_premise,
            "note": self.note,
            "details": _jsonable(self.details),
        }


@dataclass(frozen=True)
class SelfCheck:
    """One self-consistency check of the toolkit's recomputed sweep."""

    name: str
    description: str
    max_residual: float
    tolerance: float
    passed: bool

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "max_residual": _json_float(self.max_residual),
            "tolerance": self.tolerance,
            "passed": self.passed,
        }


@dataclass(frozen=True)
class EquationReport:
    """All checks of Section III, and the self-consistency of the toolkit's sweep."""

    checks: tuple[EquationCheck, ...]
    self_consistency: tuple[SelfCheck, ...]
    params: AcrobotParams
    samples: int
    seed: int

    @property
    def self_consistent(self) -> bool:
        """True when every self-consistency check of the recomputed sweep passed."""
        return all(check.passed for check in self.self_consistency)

    def check(self, identifier: str) -> EquationCheck:
        """The check with the given id."""
        for check in self.checks:
            if check.id == identifier:
                return check
        raise KeyError(identifier)

    def to_dict(self) -> dict:
        """JSON-ready content: ``{"equations": [...], "self_consistency": {...}, ...}``."""
        return {
            "params": self.params.as_dict(),
            "samples": self.samples,
            "seed": self.seed,
            "tolerance": {"rtol": RTOL, "atol": ATOL},
            "equations": [check.as_dict() for check in self.checks],
            "self_consistency": {
                "passed": self.self_consistent,
                "checks": [check.as_dict() for check in self.self_consistency],
            },
        }

    def to_json(self, *, indent: int | None = 2) -> str:
        """:meth:`to_dict` as a JSON string (non-finite numbers as null)."""
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False, allow_nan=False)


# -- display ------------------------------------------------------------------------------------------


def _display(expression: object) -> object:
    """ζ shown as ζ(angle): Zeta(z, c1, c2, c3) → zeta(z)."""
    if isinstance(expression, tuple):
        return tuple(_display(item) for item in expression)
    if isinstance(expression, sp.Basic) or isinstance(expression, sp.MatrixBase):
        return expression.replace(
            lambda node: isinstance(node, Zeta), lambda node: _ZETA_DISPLAY(node.args[0])
        )
    return expression


def display_string(expression: object) -> str:
    """A one-line sympy string with ζ written zeta(·)."""
    shown = _display(expression)
    if isinstance(shown, sp.MatrixBase):
        return sp.sstr(shown.tolist())
    return sp.sstr(shown)


def display_latex(expression: object) -> str:
    """LaTeX with ζ written \\zeta(·); tuples of (numerator, denominator) become a chain of ratios."""
    shown = _display(expression)
    if isinstance(shown, tuple) and all(isinstance(item, tuple) and len(item) == 2 for item in shown):
        return " = ".join(
            rf"\frac{{{sp.latex(numerator)}}}{{{sp.latex(denominator)}}}" for numerator, denominator in shown
        )
    if isinstance(shown, tuple):
        return r",\quad ".join(sp.latex(item) for item in shown)
    return sp.latex(shown)


def _json_float(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _jsonable(value: object) -> object:
    if isinstance(value, dict):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _json_float(float(value))
    if isinstance(value, str) or value is None:
        return value
    return display_string(value)


# -- symbolic and numeric machinery ----------------------------------------------------------------


def _with_continuous_zeta(expression: sp.Expr) -> sp.Expr:
    """ζ(·) replaced by its continuous-branch closed form (smooth on ℝ)."""
    return expression.replace(
        lambda node: isinstance(node, Zeta), lambda node: zeta_expression(*node.args, branch="continuous")
    )


@lru_cache(maxsize=None)
def _compiled(expression: sp.Expr) -> tuple[tuple[sp.Symbol, ...], Callable]:
    closed = _with_continuous_zeta(sp.sympify(expression))
    symbols = tuple(sorted(closed.free_symbols, key=str))
    return symbols, sp.lambdify(symbols, closed, modules="numpy")


def evaluate(expression: sp.Expr, values: dict[sp.Symbol, object], size: int) -> NDArray[np.float64]:
    """Evaluate a scalar sympy expression (ζ on its continuous branch) on arrays of length ``size``."""
    symbols, function = _compiled(sp.sympify(expression))
    missing = [symbol for symbol in symbols if symbol not in values]
    if missing:
        raise KeyError(f"no values for {missing} in {expression}")
    with np.errstate(divide="ignore", invalid="ignore"):
        result = function(*(values[symbol] for symbol in symbols))
    return np.broadcast_to(np.asarray(result, dtype=float), (size,)).copy()


def evaluate_rows(
    expressions: Sequence[sp.Expr], values: dict[sp.Symbol, object], size: int
) -> NDArray[np.float64]:
    """Evaluate several expressions: shape (size, len(expressions))."""
    return np.stack([evaluate(expression, values, size) for expression in expressions], axis=-1)


def _cheap_normal_form(expression: sp.Expr) -> sp.Expr:
    """Expand sines and cosines of sums, then cancel: 0 for most identities met here, and cheap."""
    return sp.cancel(sp.together(sp.expand_trig(expression)))


def symbolic_status(
    differences: Sequence[sp.Expr], *, numeric_holds: bool
) -> tuple[SymbolicStatus, list[str]]:
    """Classify printed − derived symbolically; also return the reduced differences (as strings).

    Each difference is first brought to a cheap normal form (:func:`_cheap_normal_form`). If that
    is not 0 and the numeric residual already shows the difference is nonzero, no more effort is
    spent: ``"nonzero"`` (a non-vanishing sympy expression is not a proof by itself, the numeric
    residual is). If the numeric residual says zero, ``sympy.simplify`` is tried within
    :data:`SIMPLIFY_BUDGET`; what it cannot reduce stays ``"undecided"``.
    """
    reduced = []
    undecided = False
    for difference in differences:
        expression = _cheap_normal_form(sp.sympify(difference))
        if expression != 0 and numeric_holds:
            if sp.count_ops(expression) <= SIMPLIFY_BUDGET:
                expression = sp.simplify(expression)
            undecided = undecided or expression != 0
        reduced.append(expression)
    strings = [
        display_string(sp.factor(expression)) if sp.count_ops(expression) <= 60 else "(large)"
        for expression in reduced
    ]
    if all(expression == 0 for expression in reduced):
        return "zero", strings
    if not numeric_holds:
        return "nonzero", strings
    return "undecided" if undecided else "zero", strings


@dataclass(frozen=True)
class Comparison:
    """Elementwise comparison of printed and true values, shape (samples, rows)."""

    max_residual: float
    holds: bool
    row_residuals: tuple[float, ...]
    row_holds: tuple[bool, ...]
    opposite_sign_rows: tuple[int, ...]

    def failing_rows(self) -> list[int]:
        return [index + 1 for index, holds in enumerate(self.row_holds) if not holds]


def compare(printed: NDArray[np.float64], truth: NDArray[np.float64]) -> Comparison:
    """|printed − truth| ≤ ATOL + RTOL |truth| everywhere? Non-finite values fail."""
    printed = np.atleast_2d(np.asarray(printed, dtype=float).T).T
    truth = np.atleast_2d(np.asarray(truth, dtype=float).T).T
    residual = np.abs(printed - truth)
    residual = np.where(np.isfinite(residual), residual, np.inf)
    within = residual <= ATOL + RTOL * np.abs(truth)
    row_holds = tuple(bool(np.all(within[:, row])) for row in range(residual.shape[1]))
    opposite = np.abs(printed + truth) <= ATOL + RTOL * np.abs(truth)
    opposite_rows = tuple(
        row + 1
        for row in range(residual.shape[1])
        if not row_holds[row] and bool(np.all(opposite[:, row]))
    )
    return Comparison(
        max_residual=float(np.max(residual)),
        holds=all(row_holds),
        row_residuals=tuple(float(np.max(residual[:, row])) for row in range(residual.shape[1])),
        row_holds=row_holds,
        opposite_sign_rows=opposite_rows,
    )


def _verdict(holds: bool) -> Verdict:
    return "holds" if holds else "fails"


def _row_note(
    comparison: Comparison, *, names: Sequence[str] | None = None, reference: str = "the truth"
) -> str:
    """One line naming the rows that fail, and those that are exactly minus ``reference``."""
    if comparison.holds:
        return f"agrees with {reference} at every sample"

    def label(rows: Sequence[int]) -> str:
        return ", ".join(names[row - 1] if names else f"row {row}" for row in rows)

    text = (
        f"{label(comparison.failing_rows())} differ(s) from {reference} "
        f"(max residual {comparison.max_residual:.3g})"
    )
    if comparison.opposite_sign_rows:
        text += f"; {label(comparison.opposite_sign_rows)} equal(s) minus {reference} at every sample"
    return text


# -- the shared context ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Coordinates:
    """A reading of the coordinates y = (y1, y2, y3) and z4 in the paper's x."""

    key: str
    premise: str
    y_in_x: tuple[sp.Expr, sp.Expr, sp.Expr]
    z4_in_x: sp.Expr


@lru_cache(maxsize=None)
def _printed_phi_inverse() -> dict[sp.Symbol, sp.Expr]:
    """x = Φ⁻¹(z) for the *printed* Φ of eq. (4), solved by sympy."""
    solutions = sp.solve(list(sp.Matrix(Z) - section3a.EQ4_PHI_AS_PRINTED), list(X), dict=True)
    if len(solutions) != 1:
        raise ArithmeticError(f"the printed Φ is not uniquely invertible: {solutions}")
    return {symbol: sp.cancel(expression) for symbol, expression in solutions[0].items()}


@lru_cache(maxsize=None)
def _toolkit_w_inverse() -> dict[sp.Symbol, sp.Expr]:
    """x in terms of w = (y1, y2, y3, z4) for the toolkit's coordinates."""
    sweep = forward_sweep()
    return {
        symbol: expression.subs(sweep.second.inverse, simultaneous=True)
        for symbol, expression in sweep.first.inverse.items()
    }


def coordinate_readings() -> dict[str, Coordinates]:
    """The readings of y and z4 used by the checks of (9)–(11) and the backward sweep."""
    printed_phi = section3a.EQ4_PHI_AS_PRINTED
    z_hat_of_x = dict(zip((z1, z2, z3), printed_phi[:3]))
    printed_y = tuple(section3a.PHI_Z_AS_PRINTED.subs(z_hat_of_x, simultaneous=True))
    toolkit = forward_sweep()
    return {
        "printed_phi_z": Coordinates(
            key="printed_phi_z",
            premise=(
                "y = Φ_z(ẑ) and ẑ = Φ(x) as printed: y1 = z1 − ζ(z2) = x1 − ζ(x2), y2 = z3, y3 = z2, z4 = x3"
            ),
            y_in_x=printed_y,
            z4_in_x=printed_phi[3],
        ),
        "printed_q": Coordinates(
            key="printed_q",
            premise=(
                "y1 = q1 − ζ(q2), y2 as printed in the original variables, q1 = x1 + π/2; y3 = x2, z4 = x3"
            ),
            y_in_x=(section3a.Y1_AS_PRINTED, section3a.Y2_AS_PRINTED, x2),
            z4_in_x=printed_phi[3],
        ),
        "toolkit": Coordinates(
            key="toolkit",
            premise="the toolkit's derived coordinates: " + ", ".join(
                f"{name} = {display_string(expression)}"
                for name, expression in zip(("y1", "y2", "y3", "z4"), toolkit.w_in_x)
            ),
            y_in_x=tuple(toolkit.second.y_in_x),
            z4_in_x=toolkit.first.phi[3],
        ),
    }


class CheckContext:
    """Seeded samples, the compiled true dynamics and the recomputed sweeps, shared by all checks.

    Parameters
    ----------
    params : AcrobotParams
        Physical parameters; must be undamped (the paper's premise).
    samples : int
        Number of random states.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    """

    def __init__(self, params: AcrobotParams, *, samples: int, seed: int) -> None:
        from qtoolkit.model.dynamics import AcrobotModel

        _check_inputs(params, samples, seed)
        self.params = params
        self.samples = samples
        self.seed = seed
        self.constants = params.lumped_constants()
        self.constant_values: dict[sp.Symbol, float] = dict(zip(CONSTANTS, (*self.constants, params.g)))
        rng = np.random.default_rng(seed)
        angles = rng.uniform(-np.pi, np.pi, size=(samples, 2))
        rates = rng.uniform(-2.0, 2.0, size=(samples, 2))
        self.states = np.concatenate([angles, rates], axis=1)
        self.inputs = rng.uniform(-5.0, 5.0, size=samples)
        self.gains = rng.uniform(0.5, 10.0, size=(samples, 4))
        self.model = AcrobotModel(params)
        self.coordinates = coordinate_readings()
        self._quotient_split: tuple | None = None

    # values for evaluation --------------------------------------------------------------------

    def x_values(
        self, states: NDArray[np.float64] | None = None, inputs: NDArray[np.float64] | None = None
    ) -> dict:
        """Symbol → values for expressions in x (and u, the gains and the constants)."""
        states = self.states if states is None else states
        inputs = self.inputs if inputs is None else inputs
        values: dict[sp.Symbol, object] = dict(self.constant_values)
        values.update(zip(X, states.T))
        values[u] = inputs
        values.update(zip(GAINS, self.gains.T))
        return values

    def with_values(self, symbols: Sequence[sp.Symbol], columns: NDArray[np.float64]) -> dict:
        """Constants and gains plus the given symbols bound to the columns of ``columns``."""
        values: dict[sp.Symbol, object] = dict(self.constant_values)
        values.update(zip(GAINS, self.gains.T))
        values.update(zip(symbols, np.asarray(columns).T))
        values[u] = self.inputs
        return values

    def evaluate_in_x(self, expressions: Sequence[sp.Expr], states=None, inputs=None) -> NDArray[np.float64]:
        return evaluate_rows(expressions, self.x_values(states, inputs), self.samples)

    def evaluate_with(
        self, expressions: Sequence[sp.Expr], symbols: Sequence[sp.Symbol], columns
    ) -> NDArray[np.float64]:
        return evaluate_rows(expressions, self.with_values(symbols, columns), self.samples)

    # the truth -----------------------------------------------------------------------------------

    def true_xdot(self, states=None, inputs=None) -> NDArray[np.float64]:
        """ẋ = f(x) + g(x) u of the toolkit's physical model."""
        states = self.states if states is None else states
        inputs = self.inputs if inputs is None else inputs
        return self.model.xdot(states, inputs)

    def rates_along_dynamics(
        self, expressions: Sequence[sp.Expr], states=None, inputs=None
    ) -> NDArray[np.float64]:
        """d/dt of functions of x along the physical dynamics, by the chain rule: (∂h/∂x) ẋ."""
        return self.directional_along(expressions, self.true_xdot(states, inputs), states, inputs)

    def directional_along(
        self, expressions: Sequence[sp.Expr], field: NDArray[np.float64], states=None, inputs=None
    ) -> NDArray[np.float64]:
        """(∂h/∂x) v for functions h of x and a numeric vector field v (samples × 4)."""
        values = self.x_values(states, inputs)
        columns = []
        for expression in expressions:
            gradient = evaluate_rows([sp.diff(expression, state) for state in X], values, self.samples)
            columns.append(np.sum(gradient * field, axis=-1))
        return np.stack(columns, axis=-1)

    # the printed first reduction, numerically ---------------------------------------------------------

    @property
    def printed_z(self) -> NDArray[np.float64]:
        """z = Φ(x) of the printed eq. (4) at the samples."""
        return self.evaluate_in_x(list(section3a.EQ4_PHI_AS_PRINTED))

    def states_from_printed_z(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """x = Φ⁻¹(z) for the printed Φ."""
        inverse = _printed_phi_inverse()
        return self.evaluate_with([inverse[state] for state in X], Z, z)

    @property
    def true_quotient_split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(ẑ, f̂_true(ẑ), ĝ_true(ẑ)) at ẑ = Φ(x)[:3] of the printed Φ.

        The true projected rate R(ẑ, z4) = (∂Φ_{1..3}/∂x) f(x) at x = Φ⁻¹(ẑ, z4) is evaluated at
        z4 = 0 and z4 = 1: f̂ = R(ẑ, 0) and ĝ = R(ẑ, 1) − R(ẑ, 0), exact when R is affine in z4
        (which the check ``eq6_affine_in_z4`` verifies).
        """
        if self._quotient_split is not None:
            return self._quotient_split
        z = self.printed_z
        zeros = np.zeros(self.samples)
        rates = []
        for representative in (0.0, 1.0):
            shifted = z.copy()
            shifted[:, 3] = representative
            states = self.states_from_printed_z(shifted)
            rates.append(self.rates_along_dynamics(list(section3a.EQ4_PHI_AS_PRINTED[:3]), states, zeros))
        self._quotient_split = (z[:, :3], rates[0], rates[1] - rates[0])
        return self._quotient_split


def _check_inputs(params: AcrobotParams, samples: int, seed: int) -> None:
    if not isinstance(params, AcrobotParams):
        raise InputError(f"params must be AcrobotParams, got {type(params).__name__}")
    if params.b1 != 0.0 or params.b2 != 0.0:
        raise InputError(
            f"Section III assumes no damping, got b1 = {params.b1}, b2 = {params.b2}; "
            "pass params.replace(b1=0, b2=0)"
        )
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"samples must be a positive integer, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")


def _phi_equals_toolkit(printed_phi: sp.Matrix) -> bool:
    return all(tidy(entry) == 0 for entry in printed_phi - forward_sweep().first.phi)


def _corrected_fields(expression: object, residual: float | None, premise: str | None) -> dict:
    """The ``corrected*`` fields of an :class:`EquationCheck` (all None without a corrected form)."""
    if expression is None:
        return dict.fromkeys(("corrected", "corrected_latex", "corrected_residual", "corrected_premise"))
    return {
        "corrected": expression,
        "corrected_latex": display_latex(expression),
        "corrected_residual": residual,
        "corrected_premise": premise,
    }


def _lagrange_direction(
    members: Sequence[tuple[sp.Expr, sp.Expr]], differentials: Sequence[sp.Symbol]
) -> sp.Matrix:
    """The direction v of a Lagrange system dz1/d1 = … written as members (a_i dz_i, d_i):
    each member equals dt, so dz_i = d_i/a_i dt and v_i = d_i/a_i."""
    direction = []
    for (numerator, denominator), differential in zip(members, differentials):
        coefficient = sp.simplify(numerator / differential)
        if coefficient.has(differential) or coefficient == 0:
            raise ValueError(f"member {numerator}/{denominator} is not linear in {differential}")
        direction.append(sp.simplify(denominator / coefficient))
    return sp.Matrix(direction)


def _parallel_residual(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """|a × b|/(|a||b|), the sine of the angle between 3-vectors per sample."""
    cross = np.cross(a, b)
    return np.linalg.norm(cross, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))


# -- the checks of Section III-A ------------------------------------------------------------------------


def check_eq4(context: CheckContext, *, printed: sp.Matrix = section3a.EQ4_PHI_AS_PRINTED) -> EquationCheck:
    """Φ of eq. (4): its first three components annihilate g, ψ = Φ4 satisfies (2), rank ∂Φ/∂x = 4."""
    jacobian = printed.jacobian(sp.Matrix(X))
    true_g = context.model.g(context.states)
    annihilated = context.directional_along(list(printed[:3]), true_g)
    annihilation = compare(annihilated, np.zeros_like(annihilated))
    psi_rate = context.directional_along([printed[3]], true_g)[:, 0]
    jacobian_values = context.evaluate_in_x(list(jacobian)).reshape(context.samples, 4, 4)
    singular_values = np.linalg.svd(jacobian_values, compute_uv=False)
    smallest = singular_values[:, -1]
    rank_tolerance = 1e-9 * singular_values[:, 0]
    ranks = np.sum(singular_values > rank_tolerance[:, None], axis=1)
    rank_ok = bool(np.all(ranks == section3a.EQ4_RANK_AS_PRINTED))
    condition2_ok = bool(np.min(np.abs(psi_rate)) > ATOL)
    holds = annihilation.holds and rank_ok and condition2_ok

    _, lumped_g = undamped_lumped_fields()
    status, differences = symbolic_status(list(jacobian[:3, :] * lumped_g), numeric_holds=annihilation.holds)

    printed_section2 = context.directional_along(
        list(printed[:3]), context.evaluate_in_x(list(section2.G_AS_PRINTED))
    )
    relative = compare(printed_section2, np.zeros_like(printed_section2))
    toolkit_phi = forward_sweep().first.phi
    same_symbolically = _phi_equals_toolkit(printed)
    same = compare(context.evaluate_in_x(list(printed)), context.evaluate_in_x(list(toolkit_phi)))
    readings = (
        Reading(
            premise=(
                "relative to the printed Section II: the first three components annihilate the printed g = "
                "(0, 0, g3, g4)"
            ),
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
            note=_row_note(relative, names=("φ1", "φ2", "φ3"), reference="zero"),
        ),
        Reading(
            premise=(
                "the printed Φ equals the toolkit's Φ (recomputed from the Lagrange subsidiary system, ψ = "
                "x3)"
            ),
            verdict=_verdict(same.holds),
            max_residual=same.max_residual,
            symbolic="zero" if same_symbolically else ("nonzero" if not same.holds else "undecided"),
        ),
    )
    determinant = sp.factor(jacobian.det())
    note_parts = [
        (
            "φ1..φ3 annihilate g"
            if annihilation.holds
            else _row_note(annihilation, names=("φ1", "φ2", "φ3"), reference="zero")
        ),
        f"rank {sorted(set(ranks.tolist()))} at the samples (det ∂Φ/∂x = {display_string(determinant)})",
        f"min |∂ψ/∂x g| = {np.min(np.abs(psi_rate)):.3g}",
    ]
    corrected = None if holds else toolkit_phi
    corrected_residual = None
    if corrected is not None:
        corrected_residual = float(np.max(np.abs(context.directional_along(list(toolkit_phi[:3]), true_g))))
    return EquationCheck(
        id="eq4",
        title="the first diffeomorphism Φ(x)",
        source="eq. (4), Section III-A",
        printed=printed,
        printed_latex=display_latex(printed),
        verdict=_verdict(holds),
        max_residual=annihilation.max_residual,
        measure=(
            "max |∂φ_i/∂x · g(x)|, i = 1, 2, 3 (holds when ≤ tolerance, rank ∂Φ/∂x = 4 and ∂ψ/∂x · g ≠ 0 at "
            "every sample)"
        ),
        premise="g(x) of the toolkit's physical model; rank by SVD with tolerance 1e-9·σ_max",
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "the toolkit's first reduction"),
        note="; ".join(note_parts),
        details={
            "annihilation_residual": annihilation.max_residual,
            "rank_at_samples": sorted(set(ranks.tolist())),
            "min_singular_value": float(np.min(smallest)),
            "max_singular_value": float(np.max(singular_values[:, 0])),
            "jacobian_determinant": display_string(determinant),
            "min_abs_psi_rate_along_g": float(np.min(np.abs(psi_rate))),
            "symbolic_differences": differences,
        },
    )


def _true_projected_rates(context: CheckContext, printed_phi: sp.Matrix) -> NDArray[np.float64]:
    """(ż1, ż2, ż3) along the physical dynamics with z = Φ(x) of the given (printed) Φ."""
    return context.rates_along_dynamics(list(printed_phi[:3]))


def check_eq6(context: CheckContext, *, printed: sp.Matrix = section3a.EQ6_AS_PRINTED) -> EquationCheck:
    """The three quotient equations (6) against the chain rule along the true dynamics."""
    phi = section3a.EQ4_PHI_AS_PRINTED
    truth = _true_projected_rates(context, phi)
    z = context.printed_z
    printed_values = context.evaluate_with(list(printed), Z, z)
    comparison = compare(printed_values, truth)
    derived = forward_sweep().first.f_z[:3, 0]
    if _phi_equals_toolkit(phi):
        status, differences = symbolic_status(list(printed - derived), numeric_holds=comparison.holds)
    else:
        status, differences = "not applicable", []

    xdot_section2 = context.evaluate_in_x(list(section2.F_AS_PRINTED)) + context.evaluate_in_x(
        list(section2.G_AS_PRINTED)
    ) * context.inputs[:, None]
    relative_truth = context.directional_along(list(phi[:3]), xdot_section2)
    relative = compare(printed_values, relative_truth)
    readings = (
        Reading(
            premise=(
                "relative to the printed Section II: (6) re-derived as (∂Φ/∂x)(f + g u) from the printed f, "
                "g and the printed Φ"
            ),
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
            note=_row_note(relative, names=("ż1", "ż2", "ż3"), reference="the re-derived rates"),
        ),
    )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        corrected = derived
        corrected_residual = compare(context.evaluate_with(list(derived), Z, z), truth).max_residual
    return EquationCheck(
        id="eq6",
        title="the quotient dynamics (ż1, ż2, ż3)",
        source="eq. (6), Section III-A",
        printed=printed,
        printed_latex=display_latex(printed),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed − (∂Φ_{1..3}/∂x) ẋ| at random (x, u) (holds when within tolerance)",
        premise="z = Φ(x) of the printed eq. (4); ẋ from the toolkit's physical model",
        symbolic=status,
        readings=readings,
        **_corrected_fields(
            corrected, corrected_residual, "z = Φ(x) of eq. (4) (the toolkit's Φ is the printed one)"
        ),
        note=_row_note(comparison, names=("ż1", "ż2", "ż3")),
        details={
            "row_residuals": list(comparison.row_residuals),
            "failing_rows": comparison.failing_rows(),
            "rows_equal_to_minus_truth": list(comparison.opposite_sign_rows),
            "symbolic_differences": differences,
        },
    )


def check_eq6_affine_in_z4(
    context: CheckContext, *, printed: sp.Matrix = section3a.EQ6_AS_PRINTED
) -> EquationCheck:
    """The claim that the quotient dynamics (6) are affine in z4 (Property (ii)), on the true rates."""
    phi = section3a.EQ4_PHI_AS_PRINTED
    z = context.printed_z
    zeros = np.zeros(context.samples)
    representatives = (z[:, 3], z[:, 3] + 1.0, z[:, 3] - 1.7)
    rates = []
    for representative in representatives:
        shifted = z.copy()
        shifted[:, 3] = representative
        states = context.states_from_printed_z(shifted)
        rates.append(context.rates_along_dynamics(list(phi[:3]), states, zeros))
    slope_a = (rates[1] - rates[0]) / 1.0
    slope_b = (rates[0] - rates[2]) / 1.7
    comparison = compare(slope_a, slope_b)
    derived = forward_sweep().first.f_z[:3, 0]
    second = [sp.diff(entry, z4, 2) for entry in derived]
    status, differences = symbolic_status(second, numeric_holds=comparison.holds)
    printed_second = [tidy(sp.diff(entry, z4, 2)) for entry in printed]
    printed_affine = all(entry == 0 for entry in printed_second)
    drift, _ = undamped_lumped_fields()
    quadratic = [sp.Poly(sp.expand(entry), x3, x4).total_degree() for entry in drift[2:]]
    readings = (
        Reading(
            premise="the printed (6) itself: ∂²/∂z4² of each row",
            verdict=_verdict(printed_affine),
            max_residual=0.0 if printed_affine else float("inf"),
            symbolic="zero" if printed_affine else "nonzero",
        ),
    )
    return EquationCheck(
        id="eq6_affine_in_z4",
        title="(6) is affine in z4 (Property (ii) of the first reduction)",
        source="text after eq. (7), Section III-A",
        printed=section3a.EQ6_AFFINE_CLAIM,
        printed_latex=r"\text{" + section3a.EQ6_AFFINE_CLAIM + "}",
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure=(
            "max |difference of the slopes of the true (ż1, ż2, ż3) in z4 over two intervals| (affine: 0)"
        ),
        premise=(
            "true rates along the physical dynamics at fixed ẑ = Φ(x)[:3] of the printed Φ, z4 varied by +1 "
            "and −1.7"
        ),
        symbolic=status,
        readings=readings,
        **_corrected_fields(None, None, None),
        note=(
            "the true quotient rates are affine in z4 although f3, f4 have degree "
            f"{max(quadratic)} in (x3, x4)"
            if comparison.holds
            else "the true quotient rates are not affine in z4"
        ),
        details={"symbolic_second_derivatives": differences, "degree_of_f3_f4_in_rates": quadratic},
    )


def check_eq7(context: CheckContext, *, printed: sp.Eq = section3a.EQ7_AS_PRINTED) -> EquationCheck:
    """ż4 = f_z4 + g_z4 u with f_z4, g_z4 the 4th rows of (5): the input enters only there.

    The printed (7) has no formula of its own (f_z4, g_z4 are defined by (5)); ``printed`` is
    only displayed. What is checked is that (5) built from the printed Φ puts the input in the
    4th row alone, with g_z4 ≠ 0, and that this row is the true ż4.
    """
    phi = section3a.EQ4_PHI_AS_PRINTED
    inverse = _printed_phi_inverse()
    f_lumped, g_lumped = undamped_lumped_fields()
    row4 = phi[3:4, :].jacobian(sp.Matrix(X))
    f_z4 = (row4 * f_lumped)[0].subs(inverse, simultaneous=True)
    g_z4 = (row4 * g_lumped)[0].subs(inverse, simultaneous=True)
    g_z_first = [
        (phi[i:i + 1, :].jacobian(sp.Matrix(X)) * g_lumped)[0].subs(inverse, simultaneous=True)
        for i in range(3)
    ]
    z = context.printed_z
    values = context.with_values(Z, z)
    g_z4_values = evaluate(g_z4, values, context.samples)
    model_rate = evaluate(f_z4, values, context.samples) + g_z4_values * context.inputs
    truth = context.rates_along_dynamics([phi[3]])[:, 0]
    rate = compare(model_rate, truth)
    first_rows = evaluate_rows(g_z_first, values, context.samples)
    input_only = compare(first_rows, np.zeros_like(first_rows))
    condition2 = bool(np.min(np.abs(g_z4_values)) > ATOL)
    holds = rate.holds and input_only.holds and condition2
    status, differences = symbolic_status(g_z_first, numeric_holds=input_only.holds)

    section2_rate = (row4 * section2.F_AS_PRINTED)[0] + (row4 * section2.G_AS_PRINTED)[0] * u
    relative = compare(context.evaluate_in_x([section2_rate])[:, 0], truth)
    toolkit_first = forward_sweep().first
    toolkit_rate = evaluate(toolkit_first.z4_drift, values, context.samples) + evaluate(
        toolkit_first.z4_input, values, context.samples
    ) * context.inputs
    toolkit = compare(toolkit_rate, truth)
    readings = (
        Reading(
            premise="f_z4, g_z4 from the printed Section II f3, g3 (ψ = x3), against the true ẋ3",
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
        ),
        Reading(
            premise="f_z4, g_z4 of the toolkit's first reduction (sweep.py), against the true ż4",
            verdict=_verdict(toolkit.holds),
            max_residual=toolkit.max_residual,
        ),
    )
    corrected = None
    corrected_residual = None
    if not holds:
        corrected = sp.Eq(section3a.z4_rate_symbol, toolkit_first.z4_drift + toolkit_first.z4_input * u)
        corrected_residual = toolkit.max_residual
    return EquationCheck(
        id="eq7",
        title="the representative's rate ż4 = f_z4 + g_z4 u",
        source="eq. (7), Section III-A (with f_z, g_z of eq. (5))",
        printed=printed,
        printed_latex=display_latex(printed) + r"\quad\text{(" + section3a.EQ7_DEFINITION + ")}",
        verdict=_verdict(holds),
        max_residual=max(rate.max_residual, input_only.max_residual),
        measure=(
            "max of |f_z4 + g_z4 u − ż4| along the physical dynamics and |first three rows of g_z| "
            "(holds when both within tolerance and g_z4 ≠ 0)"
        ),
        premise="f_z, g_z of (5) computed from the printed Φ and the toolkit's lumped model, at z = Φ(x)",
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "the toolkit's first reduction"),
        note=(
            f"g_z = (0, 0, 0, g_z4) with min |g_z4| = {np.min(np.abs(g_z4_values)):.3g}; "
            + ("ż4 = f_z4 + g_z4 u along the dynamics" if rate.holds else "ż4 differs from f_z4 + g_z4 u")
        ),
        details={
            "g_z4": display_string(tidy(g_z4)),
            "min_abs_g_z4": float(np.min(np.abs(g_z4_values))),
            "first_rows_of_g_z_residual": input_only.max_residual,
            "rate_residual": rate.max_residual,
        },
    )


def check_eq8(
    context: CheckContext,
    *,
    drift: sp.Matrix = section3a.EQ8_FHAT_AS_PRINTED,
    input_field: sp.Matrix = section3a.EQ8_GHAT_AS_PRINTED,
    preceding: sp.Matrix = section3a.EQ6_AS_PRINTED,
) -> EquationCheck:
    """f̂_z and ĝ_z of (8) against the affine split of the true quotient rates."""
    z_hat, true_drift, true_input = context.true_quotient_split
    values_symbols = (z1, z2, z3)
    printed_drift = context.evaluate_with(list(drift), values_symbols, z_hat)
    printed_input = context.evaluate_with(list(input_field), values_symbols, z_hat)
    comparison = compare(np.hstack([printed_drift, printed_input]), np.hstack([true_drift, true_input]))
    first = forward_sweep().first
    printed_both = sp.Matrix.hstack(drift, input_field)
    derived_both = sp.Matrix.hstack(first.quotient_drift, first.quotient_input)
    status, differences = symbolic_status(list(printed_both - derived_both), numeric_holds=comparison.holds)

    split_drift = preceding.subs(z4, 0)
    split_input = preceding.diff(z4)
    relative_values = context.evaluate_with(
        [*split_drift, *split_input], values_symbols, z_hat
    )
    relative = compare(np.hstack([printed_drift, printed_input]), relative_values)
    relative_status, _ = symbolic_status(
        list(printed_both - sp.Matrix.hstack(split_drift, split_input)), numeric_holds=relative.holds
    )
    names = ("f̂1", "f̂2", "f̂3", "ĝ1", "ĝ2", "ĝ3")
    readings = (
        Reading(
            premise="relative to the printed (6): f̂ = (6) at z4 = 0, ĝ = ∂(6)/∂z4",
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
            symbolic=relative_status,
            note=_row_note(relative, names=names, reference="the split of the printed (6)"),
        ),
    )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        corrected = derived_both
        derived_values = context.evaluate_with(
            [*first.quotient_drift, *first.quotient_input], values_symbols, z_hat
        )
        corrected_residual = compare(derived_values, np.hstack([true_drift, true_input])).max_residual
    return EquationCheck(
        id="eq8",
        title="the quotient drift f̂_z and input field ĝ_z",
        source="eq. (8), Section III-A",
        printed=printed_both,
        printed_latex=rf"\hat f_z = {display_latex(drift)},\quad \hat g_z = {display_latex(input_field)}",
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed − true| over the six entries (columns f̂_z, ĝ_z)",
        premise=(
            "ẑ = Φ(x)[:3] of the printed Φ; true split f̂ = R(ẑ, 0), ĝ = R(ẑ, 1) − R(ẑ, 0) of the true "
            "projected rates R"
        ),
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "ẑ of eq. (4); columns (f̂_z, ĝ_z)"),
        note=_row_note(comparison, names=names),
        details={
            "entry_residuals": dict(zip(names, comparison.row_residuals)),
            "failing_entries": [names[row - 1] for row in comparison.failing_rows()],
            "entries_equal_to_minus_truth": [names[row - 1] for row in comparison.opposite_sign_rows],
            "symbolic_differences": differences,
        },
    )


def check_subsidiary_second(
    context: CheckContext,
    *,
    printed: tuple[tuple[sp.Expr, sp.Expr], ...] = section3a.SUBSIDIARY_SECOND_AS_PRINTED,
    preceding: sp.Matrix = section3a.EQ8_GHAT_AS_PRINTED,
) -> EquationCheck:
    """The printed Lagrange system for ĝ_z: is its direction that of the true ĝ_z?"""
    direction = _lagrange_direction(printed, (section3a.dz1, section3a.dz2, section3a.dz3))
    z_hat, _, true_input = context.true_quotient_split
    printed_direction = context.evaluate_with(list(direction), (z1, z2, z3), z_hat)
    sine = _parallel_residual(printed_direction, true_input)
    comparison = compare(sine[:, None], np.zeros((context.samples, 1)))
    first = forward_sweep().first
    derived_direction = (first.quotient_input / first.quotient_input[0]).applyfunc(tidy)
    status, differences = symbolic_status(list(direction - derived_direction), numeric_holds=comparison.holds)
    preceding_values = context.evaluate_with(list(preceding), (z1, z2, z3), z_hat)
    relative_sine = _parallel_residual(printed_direction, preceding_values)
    relative = compare(relative_sine[:, None], np.zeros((context.samples, 1)))
    odes = section3a.SUBSIDIARY_SECOND_ODES_AS_PRINTED
    ode_direction_z1 = sp.simplify(odes[0].rhs / section3a.dz2)
    ode_consistent = (
        tidy(ode_direction_z1 - direction[0] / direction[1]) == 0 and odes[1].rhs == 0 and direction[2] == 0
    )
    readings = (
        Reading(
            premise="relative to the printed (8): parallel to the printed ĝ_z",
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
        ),
        Reading(
            premise="the printed ODEs dz1 = … dz2, dz3 = 0 follow from the printed Lagrange system",
            verdict=_verdict(ode_consistent),
            max_residual=0.0 if ode_consistent else float("inf"),
            symbolic="zero" if ode_consistent else "nonzero",
        ),
    )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        slope = tidy(first.quotient_input[0] / first.quotient_input[1])
        corrected = sp.Tuple(sp.Eq(section3a.dz1, slope * section3a.dz2), sp.Eq(section3a.dz3, 0))
        derived_values = context.evaluate_with(list(derived_direction), (z1, z2, z3), z_hat)
        corrected_residual = float(np.max(_parallel_residual(derived_values, true_input)))
    return EquationCheck(
        id="subsidiary_second",
        title="the Lagrange subsidiary system for ĝ_z",
        source="the system after eq. (8), Section III-A",
        printed=printed,
        printed_latex=display_latex(printed),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max sin∠(printed direction, true ĝ_z) (parallel: 0)",
        premise=(
            "direction (1, d2/a2, 0) read off the printed members; true ĝ_z from the dynamics at ẑ = "
            "Φ(x)[:3]"
        ),
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "the toolkit's ĝ_z"),
        note=(
            "the printed direction is that of the true ĝ_z"
            if comparison.holds
            else "the printed direction is not parallel to the true ĝ_z"
            + ("; it is parallel to the printed ĝ_z of (8)" if relative.holds else "")
        ),
        details={"printed_direction": display_string(direction), "symbolic_differences": differences},
    )


def check_phi_z(
    context: CheckContext,
    *,
    printed: sp.Matrix = section3a.PHI_Z_AS_PRINTED,
    printed_inverse: sp.Matrix = section3a.PHI_Z_INVERSE_AS_PRINTED,
    preceding: sp.Matrix = section3a.EQ8_GHAT_AS_PRINTED,
) -> EquationCheck:
    """Φ_z: its first two components annihilate the true ĝ_z; ψ = z2 satisfies (2); the printed inverse."""
    z_hat, _, true_input = context.true_quotient_split
    states = (z1, z2, z3)
    jacobian = printed.jacobian(sp.Matrix(states))
    jacobian_values = context.evaluate_with(list(jacobian), states, z_hat).reshape(context.samples, 3, 3)
    applied = np.einsum("nij,nj->ni", jacobian_values, true_input)
    annihilation = compare(applied[:, :2], np.zeros((context.samples, 2)))
    condition2 = bool(np.min(np.abs(applied[:, 2])) > ATOL)
    singular = np.linalg.svd(jacobian_values, compute_uv=False)
    rank_ok = bool(np.all(singular[:, -1] > 1e-9 * singular[:, 0]))
    holds = annihilation.holds and condition2 and rank_ok
    first = forward_sweep().first
    status, differences = symbolic_status(
        list((jacobian * first.quotient_input)[:2, 0]), numeric_holds=annihilation.holds
    )
    preceding_values = context.evaluate_with(list(preceding), states, z_hat)
    relative_applied = np.einsum("nij,nj->ni", jacobian_values, preceding_values)[:, :2]
    relative = compare(relative_applied, np.zeros((context.samples, 2)))
    round_trip = printed.subs(dict(zip(states, printed_inverse)), simultaneous=True) - sp.Matrix(Y)
    y_values = context.evaluate_with(list(printed), states, z_hat)
    round_values = context.evaluate_with(list(round_trip), Y, y_values)
    inverse_comparison = compare(round_values, np.zeros_like(round_values))
    inverse_status, _ = symbolic_status(list(round_trip), numeric_holds=inverse_comparison.holds)
    readings = (
        Reading(
            premise="relative to the printed (8): the first two components annihilate the printed ĝ_z",
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
        ),
        Reading(
            premise="the printed Φ_z⁻¹ inverts the printed Φ_z: Φ_z(Φ_z⁻¹(y)) = y",
            verdict=_verdict(inverse_comparison.holds),
            max_residual=inverse_comparison.max_residual,
            symbolic=inverse_status,
        ),
    )
    corrected = None
    corrected_residual = None
    if not holds:
        derived = forward_sweep().second.phi_z
        corrected = derived
        derived_jacobian = context.evaluate_with(
            list(derived.jacobian(sp.Matrix(states))), states, z_hat
        ).reshape(context.samples, 3, 3)
        derived_applied = np.einsum("nij,nj->ni", derived_jacobian, true_input)[:, :2]
        corrected_residual = float(np.max(np.abs(derived_applied)))
    return EquationCheck(
        id="phi_z",
        title="the second diffeomorphism Φ_z(ẑ)",
        source="Φ_z and Φ_z⁻¹ after eq. (8), Section III-A",
        printed=printed,
        printed_latex=(
            rf"\Phi_z = {display_latex(printed)},\quad \Phi_z^{{-1}} = {display_latex(printed_inverse)}"
        ),
        verdict=_verdict(holds),
        max_residual=annihilation.max_residual,
        measure=(
            "max |∂Φ_z,i/∂ẑ · ĝ_z|, i = 1, 2, with the true ĝ_z (holds when within tolerance, rank 3 and "
            "∂ψ/∂ẑ · ĝ_z ≠ 0)"
        ),
        premise="true ĝ_z from the dynamics at ẑ = Φ(x)[:3] of the printed Φ",
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "the toolkit's second reduction"),
        note=(
            "Φ_z,1 and Φ_z,2 are invariants of the true ĝ_z"
            if annihilation.holds
            else _row_note(annihilation, names=("∂Φ_z,1/∂ẑ·ĝ_z", "∂Φ_z,2/∂ẑ·ĝ_z"), reference="zero")
        ),
        details={
            "row_residuals": list(annihilation.row_residuals),
            "min_abs_psi_rate": float(np.min(np.abs(applied[:, 2]))),
            "symbolic_differences": differences,
        },
    )


def check_zeta(
    context: CheckContext, *, printed: sp.Expr = section3a.ZETA_INTEGRAND_AS_PRINTED
) -> EquationCheck:
    """ζ's printed integrand against M12/M11 of the true mass matrix; both closed forms against quadrature."""
    angles = context.states[:, 1]
    mass = context.model.mass_matrix(context.states[:, :2])
    truth = mass[:, 0, 1] / mass[:, 0, 0]
    printed_values = evaluate(printed.subs(z2, x2), context.x_values(), context.samples)
    comparison = compare(printed_values, truth)
    status, differences = symbolic_status([printed - _derived_zeta_slope()], numeric_holds=comparison.holds)
    findings = context_zeta_findings(context)
    tolerance = ATOL
    period_error = abs(findings.period_increment - findings.period_increment_quadrature)
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        corrected = _derived_zeta_slope()
        corrected_residual = compare(
            evaluate(corrected.subs(z2, x2), context.x_values(), context.samples), truth
        ).max_residual
    readings = (
        Reading(
            premise="the continuous-branch closed form against scipy quadrature on "
            f"[−{2 * findings.periods + 1}π, {2 * findings.periods + 1}π]",
            verdict=_verdict(findings.continuous_vs_quadrature <= tolerance),
            max_residual=findings.continuous_vs_quadrature,
        ),
        Reading(
            premise="the principal-branch closed form (2 arctan(r tan(z/2))) against quadrature on (−π, π)",
            verdict=_verdict(findings.principal_vs_quadrature_in_principal_interval <= tolerance),
            max_residual=findings.principal_vs_quadrature_in_principal_interval,
        ),
        Reading(
            premise="the principal-branch closed form against quadrature on the whole interval",
            verdict=_verdict(findings.principal_vs_quadrature_whole_interval <= tolerance),
            max_residual=findings.principal_vs_quadrature_whole_interval,
            note="offset by n (Δ − π) on ((2n−1)π, (2n+1)π)",
        ),
        Reading(
            premise="ζ(z + 2π) − ζ(z) of the continuous closed form equals the quadrature over one period",
            verdict=_verdict(period_error <= tolerance),
            max_residual=period_error,
        ),
    )
    return EquationCheck(
        id="zeta",
        title="ζ(z2), its integrand, closed forms and period increment",
        source="ζ after Φ_z, Section III-A",
        printed=printed,
        printed_latex=r"\zeta'(z_2) = " + display_latex(printed),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed integrand − M12(q)/M11(q)| of the physical mass matrix at the sampled x2",
        premise=(
            "ζ' compared with M12/M11 of the physical mass matrix, the ratio |dz1/dz2| along the true ĝ_z "
            "(its sign is examined by subsidiary_second and phi_z)"
        ),
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "ζ' = −ĝ_z,1/ĝ_z,2 of the toolkit's ĝ_z"),
        note=(
            ("ζ' = M12/M11" if comparison.holds else "ζ' ≠ M12/M11")
            + f"; ζ(z + 2π) − ζ(z) = {findings.period_increment:.12g}; "
            f"principal form jumps by {findings.jump_size_formula:.6g} at z = (2n+1)π"
        ),
        details={
            "findings": findings.as_dict(),
            "sampled_angles_range": [float(np.min(angles)), float(np.max(angles))],
        },
    )


def _derived_zeta_slope() -> sp.Expr:
    """−ĝ_z,1/ĝ_z,2 of the toolkit's ĝ_z: the slope dz2/dz1 ratio the second subsidiary system integrates."""
    first = forward_sweep().first
    return tidy(-first.quotient_input[0] / first.quotient_input[1])


def context_zeta_findings(context: CheckContext) -> ZetaFindings:
    """ζ findings (cached per constants) for the context's parameters."""
    return zeta_findings(context.constants.c1, context.constants.c2, context.constants.c3)


def check_zeta_singularity(
    context: CheckContext, *, claim: str = section3a.ZETA_SINGULARITY_CLAIM
) -> EquationCheck:
    """The claim of Section III-B that ζ is undefined at the equilibria with x2 = π."""
    findings = context_zeta_findings(context)
    continuous = zeta_expression(z2, c1, c2, c3, branch="continuous")
    claim_holds = not findings.singularity_is_artefact
    readings = (
        Reading(
            premise="ζ read as the principal closed form 2 arctan(r tan(z/2)): undefined at z = (2n+1)π",
            verdict=_verdict(findings.jumps_only_at_odd_multiples_of_pi and len(findings.jumps) > 0),
            max_residual=max((abs(jump.size) for jump in findings.jumps), default=0.0),
            note="measure: the size of its jump there",
        ),
    )
    corrected = None if claim_holds else continuous
    return EquationCheck(
        id="zeta_singularity",
        title="ζ is undefined at the equilibria with x2 = π",
        source="end of Section III-B",
        printed=claim,
        printed_latex=r"\text{" + claim + "}",
        verdict=_verdict(claim_holds),
        max_residual=findings.continuous_mismatch_at_pi,
        measure=(
            "|ζ(π⁺) − ζ(π⁻)| of ζ as the integral (continuous branch, one-sided values at π ± 1e-6 "
            "corrected to first order); the claim would need it, or the integrand, to be unbounded"
        ),
        premise=(
            "ζ is the integral ∫_0^z ζ' (the printed definition), evaluated by its continuous closed form"
        ),
        symbolic="not applicable",
        readings=readings,
        **_corrected_fields(corrected, findings.continuous_vs_quadrature if corrected is not None else None,
                            "ζ on all of ℝ (continuous branch)" if corrected is not None else None),
        note=findings.statement(),
        details={
            "integrand_min": findings.integrand_min,
            "integrand_max": findings.integrand_max,
            "integrand_at_pi": findings.integrand_at_pi,
            "denominator_min": findings.denominator_min,
            "jump_size": findings.jump_size_formula,
            "jump_locations": [jump.location for jump in findings.jumps],
        },
    )


# (9), (10), (11) -----------------------------------------------------------------------------------


def _relative_second_reduction(
    drift: sp.Matrix, input_field: sp.Matrix, phi_z: sp.Matrix, phi_z_inverse: sp.Matrix
) -> sp.Matrix:
    """ẏ re-derived from printed (8) through printed Φ_z: (∂Φ_z/∂ẑ)(f̂ + ĝ z4) at ẑ = Φ_z⁻¹(y)."""
    states = (z1, z2, z3)
    rates = phi_z.jacobian(sp.Matrix(states)) * (drift + input_field * z4)
    return rates.subs(dict(zip(states, phi_z_inverse)), simultaneous=True)


def _reading_comparisons(context: CheckContext, row: int, printed: sp.Expr) -> dict[str, Comparison]:
    """Per coordinate reading: the printed rate of y_{row+1} against the chain rule along the dynamics."""
    comparisons = {}
    for key, coordinates in context.coordinates.items():
        point = np.hstack(
            [context.evaluate_in_x(list(coordinates.y_in_x)), context.evaluate_in_x([coordinates.z4_in_x])]
        )
        truth = context.rates_along_dynamics([coordinates.y_in_x[row]])
        comparisons[key] = compare(context.evaluate_with([printed], (*Y, z4), point), truth)
    return comparisons


def _reduced_check(
    context: CheckContext,
    *,
    identifier: str,
    row: int,
    printed: sp.Expr,
    title: str,
    source: str,
    derived: sp.Expr,
    companion: tuple[str, int, sp.Expr] | None = None,
) -> EquationCheck:
    """A check of (9), (10) or (11) in every reading of the coordinates; main: the toolkit's.

    The main premise is the toolkit's coordinates, the only reading in which y1 is an invariant of
    the true ĝ_z, so that a reduced system in (y1, y2) with y3 as input exists at all.
    ``companion`` = (id, row, printed expression) of the other equation of the pair (9)–(10): the
    note then says under which readings both printed equations hold.
    """
    comparisons = _reading_comparisons(context, row, printed)
    toolkit_coordinates = context.coordinates["toolkit"]
    main = comparisons["toolkit"]
    status, differences = symbolic_status([printed - derived], numeric_holds=main.holds)
    readings = [
        Reading(
            premise=context.coordinates[key].premise,
            verdict=_verdict(comparisons[key].holds),
            max_residual=comparisons[key].max_residual,
            note=_row_note(comparisons[key], names=(f"ẏ{row + 1}",)),
        )
        for key in ("printed_phi_z", "printed_q")
    ]
    relative_rates = _relative_second_reduction(
        section3a.EQ8_FHAT_AS_PRINTED,
        section3a.EQ8_GHAT_AS_PRINTED,
        section3a.PHI_Z_AS_PRINTED,
        section3a.PHI_Z_INVERSE_AS_PRINTED,
    )
    printed_coordinates = context.coordinates["printed_phi_z"]
    point = np.hstack(
        [
            context.evaluate_in_x(list(printed_coordinates.y_in_x)),
            context.evaluate_in_x([printed_coordinates.z4_in_x]),
        ]
    )
    relative = compare(
        context.evaluate_with([printed], (*Y, z4), point),
        context.evaluate_with([relative_rates[row]], (*Y, z4), point),
    )
    relative_status, relative_differences = symbolic_status(
        [printed - relative_rates[row]], numeric_holds=relative.holds
    )
    readings.append(
        Reading(
            premise="relative to the printed (8) through the printed Φ_z, Φ_z⁻¹ (no dynamics involved)",
            verdict=_verdict(relative.holds),
            max_residual=relative.max_residual,
            symbolic=relative_status,
        )
    )
    corrected = None
    corrected_residual = None
    if not main.holds:
        corrected = derived
        corrected_residual = _reading_comparisons(context, row, derived)["toolkit"].max_residual
    holding = [key for key, comparison in comparisons.items() if comparison.holds]
    note = (
        "holds in the toolkit's coordinates" if main.holds else _row_note(main, names=(f"ẏ{row + 1}",))
    ) + "; readings where it holds: " + (", ".join(holding) if holding else "none")
    details: dict = {
        "reading_verdicts": {key: _verdict(comparison.holds) for key, comparison in comparisons.items()},
        "symbolic_differences": differences,
        "relative_symbolic_difference": relative_differences,
    }
    if companion is not None:
        other_id, other_row, other_printed = companion
        other = _reading_comparisons(context, other_row, other_printed)
        both = [key for key in comparisons if comparisons[key].holds and other[key].holds]
        details["readings_where_both_hold"] = both
        note += f"; readings where the printed {identifier} and {other_id} both hold: " + (
            ", ".join(both) if both else "none"
        )
    return EquationCheck(
        id=identifier,
        title=title,
        source=source,
        printed=printed,
        printed_latex=display_latex(printed),
        verdict=_verdict(main.holds),
        max_residual=main.max_residual,
        measure=f"max |printed − ẏ{row + 1}| with ẏ{row + 1} by the chain rule along the physical dynamics",
        premise=toolkit_coordinates.premise + " (y1 an invariant of the true ĝ_z)",
        symbolic=status,
        readings=tuple(readings),
        **_corrected_fields(corrected, corrected_residual, toolkit_coordinates.premise),
        note=note,
        details=details,
    )


def check_eq9(context: CheckContext, *, printed: sp.Expr = section3a.EQ9_AS_PRINTED) -> EquationCheck:
    """ẏ1 of (9) under every reading of the coordinates."""
    return _reduced_check(
        context, identifier="eq9", row=0, printed=printed, title="ẏ1 of the reduced system",
        source="eq. (9), Section III-A", derived=forward_sweep().second.reduced[0],
        companion=("eq10", 1, section3a.EQ10_AS_PRINTED),
    )


def check_eq10(context: CheckContext, *, printed: sp.Expr = section3a.EQ10_AS_PRINTED) -> EquationCheck:
    """ẏ2 of (10) under every reading of the coordinates."""
    return _reduced_check(
        context, identifier="eq10", row=1, printed=printed, title="ẏ2 of the reduced system",
        source="eq. (10), Section III-A", derived=forward_sweep().second.reduced[1],
        companion=("eq9", 0, section3a.EQ9_AS_PRINTED),
    )


def check_eq11(context: CheckContext, *, printed: sp.Expr = section3a.EQ11_AS_PRINTED) -> EquationCheck:
    """ẏ3 of (11) under every reading of the coordinates."""
    second = forward_sweep().second
    return _reduced_check(
        context, identifier="eq11", row=2, printed=printed, title="ẏ3, the rate of the representative y3",
        source="eq. (11), Section III-A", derived=second.y3_drift + second.y3_input * z4,
    )


def check_eq9_10_not_affine_in_y3(
    context: CheckContext,
    *,
    printed: tuple[sp.Expr, sp.Expr] = (section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED),
) -> EquationCheck:
    """The claim that (9)–(10) are not affine in y3, on the true reduced rates (toolkit's coordinates)."""
    coordinates = context.coordinates["toolkit"]
    y_values = context.evaluate_in_x(list(coordinates.y_in_x))
    inverse = _toolkit_w_inverse()
    zeros = np.zeros(context.samples)
    steps = (0.0, 0.4, -0.7)
    rates = []
    for step in steps:
        w = np.column_stack([y_values[:, 0], y_values[:, 1], y_values[:, 2] + step, context.states[:, 2]])
        states = context.evaluate_with([inverse[state] for state in X], (*Y, z4), w)
        rates.append(context.rates_along_dynamics(list(coordinates.y_in_x[:2]), states, zeros))
    departure = np.abs((rates[1] - rates[0]) / 0.4 - (rates[0] - rates[2]) / 0.7)
    measure = float(np.max(departure))
    not_affine = bool(measure > ATOL + RTOL * float(np.max(np.abs(rates[0]))))
    derived = forward_sweep().second.reduced
    second_derivatives = [sp.diff(entry, y3, 2) for entry in derived]
    printed_second = [sp.diff(entry, y3, 2) for entry in printed]
    printed_values = np.stack(
        [evaluate(entry, context.with_values(Y, y_values), context.samples) for entry in printed_second],
        axis=-1,
    )
    printed_measure = float(np.max(np.abs(printed_values)))
    readings = (
        Reading(
            premise="the printed (9)–(10): max |∂²/∂y3²| at the sampled y",
            verdict=_verdict(printed_measure > ATOL),
            max_residual=printed_measure,
        ),
    )
    return EquationCheck(
        id="eq9_10_not_affine_in_y3",
        title="(9)–(10) are not affine in y3 (Property (ii) fails at the second step)",
        source="text after eq. (10), Section III-A",
        printed=section3a.EQ9_10_NOT_AFFINE_CLAIM,
        printed_latex=r"\text{" + section3a.EQ9_10_NOT_AFFINE_CLAIM + "}",
        verdict=_verdict(not_affine),
        max_residual=measure,
        measure=(
            "max |difference of the slopes in y3 of the true (ẏ1, ẏ2)| — the claim holds when it is above "
            "tolerance"
        ),
        premise=(
            "true rates along the dynamics in the toolkit's coordinates, y3 varied by +0.4 and −0.7 at fixed"
            " (y1, y2, z4)"
        ),
        symbolic="nonzero" if any(entry != 0 for entry in second_derivatives) and not_affine else "undecided",
        readings=readings,
        **_corrected_fields(None, None, None),
        note=f"the true reduced rates are {'not ' if not_affine else ''}affine in y3",
        details={"second_derivatives_in_y3": [display_string(entry) for entry in second_derivatives]},

    )


def check_y1(context: CheckContext, *, printed: sp.Expr = section3a.Y1_AS_PRINTED) -> EquationCheck:
    """y1 as printed in the original variables against the toolkit's y1(x)."""
    derived = forward_sweep().second.y_in_x[0]
    printed_values = context.evaluate_in_x([printed])
    comparison = compare(printed_values, context.evaluate_in_x([derived]))
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    main = context.coordinates["printed_phi_z"]
    internal = compare(printed_values, context.evaluate_in_x([main.y_in_x[0]]))
    internal_status, internal_differences = symbolic_status(
        [printed - main.y_in_x[0]], numeric_holds=internal.holds
    )
    q_as_x = section3a.Y1_AS_PRINTED_IN_Q.subs({section3a.q1: x1, section3a.q2: x2}, simultaneous=True)
    as_x = compare(context.evaluate_in_x([q_as_x]), context.evaluate_in_x([derived]))
    upright = evaluate(printed, {**context.constant_values, **dict(zip(X, np.zeros(4)))}, 1)[0]
    derived_upright = evaluate(derived, {**context.constant_values, **dict(zip(X, np.zeros(4)))}, 1)[0]
    readings = (
        Reading(
            premise="relative to the printed Φ_z∘Φ (y1 = z1 − ζ(z2) with z1 = x1)",
            verdict=_verdict(internal.holds),
            max_residual=internal.max_residual,
            symbolic=internal_status,
            note=f"difference {internal_differences[0]}" if not internal.holds else "",
        ),
        Reading(
            premise="q1 read as x1 (y1 = x1 − ζ(x2)), against the toolkit's y1",
            verdict=_verdict(as_x.holds),
            max_residual=as_x.max_residual,
        ),
        Reading(
            premise="y1 vanishes at the upright x = 0 (the target of y2d = −k1 y1)",
            verdict=_verdict(abs(upright) <= ATOL),
            max_residual=abs(float(upright)),
            note=f"the toolkit's y1(0) = {derived_upright:.3g}",
        ),
    )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        # The toolkit's y1 is right if it reduces the dynamics: ẏ1 = F1(y2, y3) of the derived (9).
        corrected = derived
        reduction = _reading_comparisons(context, 0, forward_sweep().second.reduced[0])
        corrected_residual = reduction["toolkit"].max_residual
    return EquationCheck(
        id="y1",
        title="y1 in the original variables",
        source="after eq. (11), Section III-A",
        printed=printed,
        printed_latex=r"y_1 = " + display_latex(section3a.Y1_AS_PRINTED_IN_Q) + r",\ q_1 = x_1 + \pi/2",
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed y1 − the toolkit's y1| at the sampled x",
        premise=(
            "q1 = x1 + π/2, q2 = x2 (the paper's definition of x); truth: the toolkit's y1 = Φ_z∘Φ "
            "recomputed"
        ),
        symbolic=status,
        readings=readings,
        **_corrected_fields(
            corrected,
            corrected_residual,
            "the toolkit's coordinates (residual: ẏ1 of this y1 against the derived (9))",
        ),
        note=(
            "equals the toolkit's y1"
            if comparison.holds
            else f"differs from the toolkit's y1 by {differences[0]}"
        ),
        details={"symbolic_difference": differences[0]},
    )


def check_y2(context: CheckContext, *, printed: sp.Expr = section3a.Y2_AS_PRINTED) -> EquationCheck:
    """y2 as printed against the generalised momentum ∂T/∂q̇1 of the physical model."""
    derived = forward_sweep().second.y_in_x[1]
    mass = context.model.mass_matrix(context.states[:, :2])
    momentum = np.einsum("nj,nj->n", mass[:, 0, :], context.states[:, 2:])
    printed_values = context.evaluate_in_x([printed])
    comparison = compare(printed_values, momentum)
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    toolkit = compare(printed_values, context.evaluate_in_x([derived]))
    readings = (
        Reading(
            premise="against the toolkit's y2(x) (sweep.py)",
            verdict=_verdict(toolkit.holds),
            max_residual=toolkit.max_residual,
            symbolic=status,
        ),
    )
    corrected = None if comparison.holds else derived
    corrected_residual = None
    if corrected is not None:
        corrected_residual = compare(context.evaluate_in_x([derived]), momentum).max_residual
    return EquationCheck(
        id="y2",
        title="y2 in the original variables",
        source="after eq. (11), Section III-A",
        printed=printed,
        printed_latex=r"y_2 = " + display_latex(section3a.Y2_AS_PRINTED_IN_Q),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed y2 − (M(q) q̇)_1| with M from the physical model",
        premise="q̇ = (x3, x4); y2 = z3 = the momentum conjugate to q1",
        symbolic=status,
        readings=readings,
        **_corrected_fields(corrected, corrected_residual, "the toolkit's coordinates"),
        note=(
            "y2 is the momentum conjugate to q1" if comparison.holds else _row_note(comparison, names=("y2",))
        ),
        details={"symbolic_differences": differences},
    )


# -- equilibria ----------------------------------------------------------------------------------------------


@lru_cache(maxsize=None)
def _equilibrium_functions():
    physical = derivation.derive_physical()
    jacobian = physical.f.jacobian(sp.Matrix(X))
    hessian = sp.hessian(physical.potential_energy, (x1, x2))
    arguments = (*X, *derivation.PHYSICAL_PARAMETERS)
    return compile_matrix(jacobian, arguments), compile_matrix(hessian, arguments)


def _wrap(angle: float) -> float:
    from qtoolkit.core.conventions import wrap_angle

    return float(wrap_angle(angle))


@lru_cache(maxsize=8)
def find_equilibria(params: AcrobotParams) -> tuple[dict, ...]:
    """The open-loop equilibria (u = 0) on the torus, from the derived model, classified.

    Symbolic: sympy solves φ(q) = 0 for the lumped model (c4, c5, g > 0); the solutions are
    wrapped to (−π, π]. Completeness is cross-checked numerically: ``scipy.optimize.root`` on the
    physical φ from an 8 × 8 grid of starts finds no other root on the torus. Each equilibrium is
    classified by the eigenvalues of the exact Jacobian ∂f/∂x (``unstable`` if one has a positive
    real part, ``asymptotically stable`` if all are negative) and, when they are marginal, by the
    Hessian of V (Lagrange–Dirichlet: a strict minimum of V in a conservative system is
    ``stable (not asymptotically)``).
    """
    from scipy.optimize import root

    from qtoolkit.model.dynamics import AcrobotModel

    lumped = derivation.derive_lumped()
    solutions = sp.solve(list(lumped.gravity), [x1, x2], dict=True)
    symbolic_points = sorted({(_wrap(float(s[x1])), _wrap(float(s[x2]))) for s in solutions})
    model = AcrobotModel(params)

    def same_point(a: tuple[float, float], b: tuple[float, float]) -> bool:
        return all(abs(_wrap(first - second)) < 1e-6 for first, second in zip(a, b))

    numeric_points: list[tuple[float, float]] = []
    grid = np.linspace(-np.pi, np.pi, 8, endpoint=False) + np.pi / 8
    for start1 in grid:
        for start2 in grid:
            result = root(lambda q: model.gravity(q), x0=[start1, start2], tol=1e-14)
            point = (_wrap(result.x[0]), _wrap(result.x[1]))
            if result.success and np.max(np.abs(model.gravity(result.x))) < 1e-9:
                if not any(same_point(point, known) for known in numeric_points):
                    numeric_points.append(point)
    jacobian_function, hessian_function = _equilibrium_functions()
    values = tuple(getattr(params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS)
    equilibria = []
    for angle1, angle2 in symbolic_points:
        state = (angle1, angle2, 0.0, 0.0)
        jacobian = jacobian_function(*state, *values)
        eigenvalues = np.linalg.eigvals(jacobian)
        hessian_eigenvalues = np.linalg.eigvalsh(hessian_function(*state, *values))
        scale = max(1.0, float(np.max(np.abs(eigenvalues))))
        if np.max(eigenvalues.real) > 1e-9 * scale:
            classification = "unstable"
        elif np.max(eigenvalues.real) < -1e-9 * scale:
            classification = "asymptotically stable"
        elif np.min(hessian_eigenvalues) > 0:
            classification = "stable (not asymptotically)"
        else:
            classification = "undetermined"
        equilibria.append(
            {
                "state": state,
                "classification": classification,
                "eigenvalues": [complex(value) for value in eigenvalues],
                "potential_hessian_eigenvalues": hessian_eigenvalues.tolist(),
                "residual": float(np.max(np.abs(model.xdot(np.array(state), 0.0)))),
                "found_numerically": any(same_point((angle1, angle2), point) for point in numeric_points),
            }
        )
    extra = [
        point for point in numeric_points if not any(same_point(point, known) for known in symbolic_points)
    ]
    if extra:
        for angle1, angle2 in extra:
            equilibria.append(
                {
                    "state": (angle1, angle2, 0.0, 0.0),
                    "classification": "undetermined",
                    "eigenvalues": [],
                    "potential_hessian_eigenvalues": [],
                    "residual": float(np.max(np.abs(model.xdot(np.array([angle1, angle2, 0.0, 0.0]), 0.0)))),
                    "found_numerically": True,
                    "missed_by_sympy": True,
                }
            )
    return tuple(equilibria)


_STABLE_CLASSES = {"asymptotically stable", "stable (not asymptotically)"}


def check_equilibria(
    context: CheckContext, *, printed: dict = section2.EQUILIBRIA_AS_PRINTED
) -> EquationCheck:
    """The four open-loop equilibria and their stability, against the derived model."""
    found = find_equilibria(context.params)

    def matching(state, candidates):
        """The first candidate at the same point of the torus (angles within 1e-9 modulo 2π)."""
        for candidate in candidates:
            if all(abs(_wrap(a - b)) < 1e-9 for a, b in zip(state[:2], candidate[:2])) and all(
                abs(a - b) < 1e-9 for a, b in zip(state[2:], candidate[2:])
            ):
                return candidate
        return None

    residual = max(
        float(np.max(np.abs(context.model.xdot(np.array(state, dtype=float), 0.0)))) for state in printed
    )
    found_states = [entry["state"] for entry in found]
    mismatches = []
    for state, label in printed.items():
        match = matching(state, found_states)
        if match is None:
            mismatches.append(f"{state} is not an equilibrium")
            continue
        entry = found[found_states.index(match)]
        stable = entry["classification"] in _STABLE_CLASSES
        if (label == "stable") != stable or entry["classification"] == "undetermined":
            mismatches.append(f"{state}: printed {label}, computed {entry['classification']}")
    for entry in found:
        if matching(entry["state"], list(printed)) is None:
            mismatches.append(f"{entry['state']} is an equilibrium the paper does not list")
    holds = not mismatches and residual <= ATOL
    # Exactly: the lumped f at the printed states (angles as multiples of π) with u = 0.
    lumped_f = derivation.derive_lumped().f.subs({notation.b1: 0, notation.b2: 0})
    exact = [
        lumped_f.subs(dict(zip(X, (sp.nsimplify(value, [sp.pi]) for value in state))), simultaneous=True)
        for state in printed
    ]
    symbolic: SymbolicStatus = "zero" if all(entry == 0 for point in exact for entry in point) else "nonzero"
    table = [
        {
            "state": list(entry["state"]),
            "computed": entry["classification"],
            "printed": printed.get(matching(entry["state"], list(printed)), "not listed"),
            "eigenvalues": [[value.real, value.imag] for value in entry["eigenvalues"]],
            "potential_hessian_eigenvalues": entry["potential_hessian_eigenvalues"],
            "found_numerically": entry["found_numerically"],
        }
        for entry in found
    ]
    corrected = None
    if not holds:
        corrected = sp.Tuple(
            *(
                sp.Tuple(*entry["state"], sp.Symbol(entry["classification"].replace(" ", "_")))
                for entry in found
            )
        )
    summary = "; ".join(
        f"{tuple(round(value, 6) for value in entry['state'])}: {entry['classification']}" for entry in found
    )
    return EquationCheck(
        id="equilibria",
        title="the four open-loop equilibria and their stability",
        source="Section II, after the constants c1–c5",
        printed=sp.Tuple(*(sp.Tuple(*state, sp.Symbol(label)) for state, label in printed.items())),
        printed_latex=r",\ ".join(
            rf"({', '.join(sp.latex(sp.nsimplify(v, [sp.pi])) for v in state)})\ \text{{{label}}}"
            for state, label in printed.items()
        ),
        verdict=_verdict(holds),
        max_residual=residual,
        measure=(
            "max |ẋ| (u = 0) at the printed equilibria; holds when ≈ 0 and the set and the classification "
            "agree"
        ),
        premise=(
            "undamped physical model; stability by the exact linearisation, marginal cases by the "
            "potential's Hessian"
        ),
        symbolic=symbolic,
        readings=(),
        **_corrected_fields(
            corrected,
            max((entry["residual"] for entry in found), default=None) if corrected is not None else None,
            "the derived model (residual: max |ẋ| at the found equilibria)",
        ),
        note=summary if holds else "; ".join(mismatches),
        details={"equilibria": table, "mismatches": mismatches},
    )


# -- Section III-B ---------------------------------------------------------------------------------


def check_e1_rate(
    context: CheckContext,
    *,
    printed: tuple[sp.Expr, sp.Expr] = section3b.E1_RATE_EQUATION_AS_PRINTED,
    preceding: tuple[sp.Expr, sp.Expr] = (section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED),
) -> EquationCheck:
    """The printed ė1 equation (with y3 = y3d) against ė1 = ẏ2 + k1 ẏ1 along the dynamics."""
    from qtoolkit.method.backward import backward_sweep

    left, right = printed
    right_in_y = right.subs(y3d, y3)
    coordinates = context.coordinates
    results = {}
    for key in ("toolkit", "printed_phi_z"):
        reading = coordinates[key]
        y_values = context.evaluate_in_x(list(reading.y_in_x))
        rates = context.rates_along_dynamics(list(reading.y_in_x[:2]))
        truth = rates[:, 1] + context.gains[:, 0] * rates[:, 0]
        printed_values = context.evaluate_with([right_in_y], Y, y_values)[:, 0]
        results[key] = (compare(printed_values, truth), y_values)
    comparison, y_values = results["toolkit"]
    derived = backward_sweep().e1_rate_equation
    status, differences = symbolic_status([right_in_y - derived], numeric_holds=comparison.holds)
    main_values = results["printed_phi_z"][1]
    rate1, rate2 = preceding
    combinations = {
        "ẏ2 + k1 ẏ1 (as printed in the text) with the printed (9), (10)": rate2 + k1 * rate1,
        "ẏ1 + k1 ẏ2 with the printed (9), (10)": rate1 + k1 * rate2,
    }
    readings = [
        Reading(
            premise=coordinates["printed_phi_z"].premise + "; ė1 = ẏ2 + k1 ẏ1 along the dynamics",
            verdict=_verdict(results["printed_phi_z"][0].holds),
            max_residual=results["printed_phi_z"][0].max_residual,
        )
    ]
    for label, combination in combinations.items():
        values = context.evaluate_with([right_in_y, combination], Y, main_values)
        relative = compare(values[:, 0], values[:, 1])
        relative_status, _ = symbolic_status([right_in_y - combination], numeric_holds=relative.holds)
        readings.append(
            Reading(
                premise=f"relative: the printed right-hand side equals {label}",
                verdict=_verdict(relative.holds),
                max_residual=relative.max_residual,
                symbolic=relative_status,
            )
        )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        corrected = sp.Eq(left, derived.subs(y3, y3d))
        derived_values = context.evaluate_with([derived], Y, y_values)[:, 0]
        reading = coordinates["toolkit"]
        rates = context.rates_along_dynamics(list(reading.y_in_x[:2]))
        truth = rates[:, 1] + context.gains[:, 0] * rates[:, 0]
        corrected_residual = compare(derived_values, truth).max_residual
    return EquationCheck(
        id="e1_rate",
        title="the equation for y3d: −k2 e1 = ė1 with y3 = y3d",
        source="Section III-B, before the linearised y3d",
        printed=sp.Eq(left, right),
        printed_latex=display_latex(sp.Eq(left, right)),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure=(
            "max |printed right-hand side − ė1| (ė1 = ẏ2 + k1 ẏ1 along the dynamics, y3d = y3) at random x "
            "and k1"
        ),
        premise=coordinates["toolkit"].premise + "; ė1 = ẏ2 + k1 ẏ1 as the text says",
        symbolic=status,
        readings=tuple(readings),
        **_corrected_fields(corrected, corrected_residual, coordinates["toolkit"].premise),
        note="equals ė1" if comparison.holds else "the printed right-hand side is not ė1 = ẏ2 + k1 ẏ1",
        details={"symbolic_differences": differences},
    )


def linearised_y3d(rate_y1: sp.Expr, rate_y2: sp.Expr) -> sp.Expr:
    """Solve the linearisation at y = 0 of ẏ2 + k1 ẏ1 + k2 (y2 + k1 y1) = 0 for y3 (the paper's step)."""
    return _solve_linearised_for_y3(rate_y2 + k1 * rate_y1 + k2 * (y2 + k1 * y1))


def _solve_linearised_for_y3(residual: sp.Expr) -> sp.Expr:
    """y3 from a1 y1 + a2 y2 + a3 y3 = 0, the linear part of ``residual`` at y = 0."""
    origin = {y1: 0, y2: 0, y3: 0}
    a1, a2, a3 = (sp.cancel(sp.diff(residual, state).subs(origin)) for state in (y1, y2, y3))
    if a3 == 0:
        raise ArithmeticError("the linearised ė1 equation does not involve y3")
    return sp.cancel(-(a1 * y1 + a2 * y2) / a3)


def check_y3d(context: CheckContext, *, printed: sp.Expr = section3b.Y3D_AS_PRINTED) -> EquationCheck:
    """The printed linearised y3d against the toolkit's, and against the printed premises."""
    from qtoolkit.method.backward import backward_sweep

    derived = backward_sweep().y3d
    rng = np.random.default_rng(context.seed + 1)
    y_values = rng.uniform(-1.0, 1.0, size=(context.samples, 3))
    printed_values = context.evaluate_with([printed], Y, y_values)[:, 0]
    comparison = compare(printed_values, context.evaluate_with([derived], Y, y_values)[:, 0])
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    alternatives = {
        "y3d from the linearised printed (9), (10) with ė1 = ẏ2 + k1 ẏ1 (printed premise y1 = x1 − ζ(x2))": (
            linearised_y3d(section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED)
        ),
    }
    left, right = section3b.E1_RATE_EQUATION_AS_PRINTED
    alternatives["y3d from the linearised printed ė1 equation"] = _solve_linearised_for_y3(
        right.subs(y3d, y3) - left
    )
    readings = []
    for label, alternative in alternatives.items():
        values = context.evaluate_with([alternative], Y, y_values)[:, 0]
        relative = compare(printed_values, values)
        relative_status, _ = symbolic_status([printed - alternative], numeric_holds=relative.holds)
        readings.append(
            Reading(
                premise=f"relative: the printed y3d equals the {label}",
                verdict=_verdict(relative.holds),
                max_residual=relative.max_residual,
                symbolic=relative_status,
                note=f"that y3d = {display_string(alternative)}",
            )
        )
    corrected = None
    corrected_residual = None
    if not comparison.holds:
        # The toolkit's y3d is right if it solves the linearised ė1 + k2 e1 = 0 of the derived (9), (10).
        corrected = derived
        reduced = forward_sweep().second.reduced
        residual = reduced[1] + k1 * reduced[0] + k2 * (y2 + k1 * y1)
        origin = {y1: 0, y2: 0, y3: 0}
        linear = sum(sp.cancel(sp.diff(residual, state).subs(origin)) * state for state in (y1, y2, y3))
        corrected_residual = float(
            np.max(np.abs(context.evaluate_with([linear.subs(y3, derived)], Y, y_values)[:, 0]))
        )
    return EquationCheck(
        id="y3d",
        title="the linearised y3d(y1, y2)",
        source="Section III-B, the printed y3d",
        printed=printed,
        printed_latex=r"y_{3d} = " + display_latex(printed),
        verdict=_verdict(comparison.holds),
        max_residual=comparison.max_residual,
        measure="max |printed y3d − the toolkit's y3d| at random (y1, y2) ∈ (−1, 1)² and gains",
        premise=(
            "the toolkit's y3d: the linearisation at 0 of ė1 = −k2 e1 from the derived (9), (10) "
            "(backward.py)"
        ),
        symbolic=status,
        readings=tuple(readings),
        **_corrected_fields(
            corrected,
            corrected_residual,
            "the toolkit's backward sweep (residual: the linearised ė1 + k2 e1 at y3 = y3d)",
        ),
        note="equals the toolkit's y3d" if comparison.holds else "differs from the toolkit's y3d",
        details={"symbolic_differences": differences},
    )


# -- the self-consistency suite of the toolkit's sweep -----------------------------------------------------


def self_consistency(context: CheckContext, checks: Sequence[EquationCheck] = ()) -> tuple[SelfCheck, ...]:
    """Every step of the recomputed sweep against the physical dynamics, and ζ against quadrature."""
    sweep = forward_sweep()
    first, second = sweep.first, sweep.second
    results = []

    def add(name: str, description: str, residual: float, tolerance: float = ATOL) -> None:
        passed = bool(np.isfinite(residual) and residual <= tolerance)
        results.append(SelfCheck(name, description, float(residual), tolerance, passed))

    true_g = context.model.g(context.states)
    add("phi_annihilates_g", "the first three components of the toolkit's Φ annihilate the physical g(x)",
        np.max(np.abs(context.directional_along(list(first.phi[:3]), true_g))))
    z = context.evaluate_in_x(list(first.phi))
    round_trip = context.evaluate_with([first.inverse[state] for state in X], Z, z)
    add("phi_inverse", "Φ⁻¹(Φ(x)) = x at the samples", np.max(np.abs(round_trip - context.states)))
    chain = context.rates_along_dynamics(list(first.phi))
    transformed = context.evaluate_with(list(first.f_z + first.g_z * u), Z, z)
    add("first_reduction_chain_rule", "ż by the chain rule along f + g u equals f_z + g_z u at z = Φ(x)",
        np.max(np.abs(chain - transformed) / (1.0 + np.abs(chain))))
    add("g_z_first_rows_zero", "the first three rows of the toolkit's g_z are symbolically 0",
        0.0 if all(tidy(entry) == 0 for entry in first.g_z[:3]) else float("inf"))
    add("first_reduction_affine", "the projected f_z minus f̂_z + ĝ_z z4 is symbolically 0",
        0.0 if all(entry == 0 for entry in first.affine_residual) else float("inf"))
    phi_z_rows = (second.phi_z.jacobian(sp.Matrix([z1, z2, z3])) * first.quotient_input)[:2, 0]
    add("phi_z_annihilates_ghat", "first two components of the toolkit's Φ_z annihilate its ĝ_z (symbolic)",
        0.0 if all(tidy(entry) == 0 for entry in phi_z_rows) else float("inf"))
    y_values = context.evaluate_in_x(list(second.y_in_x))
    w = np.hstack([y_values, z[:, 3:4]])
    y_chain = context.rates_along_dynamics(list(second.y_in_x))
    y_model = context.evaluate_with([*second.reduced, second.y3_drift + second.y3_input * z4], (*Y, z4), w)
    add("second_reduction_chain_rule", "ẏ by the chain rule along f + g u equals (9)–(11) as derived",
        np.max(np.abs(y_chain - y_model) / (1.0 + np.abs(y_chain))))
    composed = second.phi_z.subs(dict(zip((z1, z2, z3), first.phi[:3])), simultaneous=True)
    add("y_in_x_is_composition", "y(x) equals Φ_z(Φ(x)[:3])",
        np.max(np.abs(context.evaluate_in_x(list(composed)) - y_values)))
    z4_rate = context.evaluate_with([first.z4_drift + first.z4_input * u], Z, z)[:, 0]
    add("z4_row", "ż4 = f_z4 + g_z4 u equals the chain rule of z4 = ψ(x)",
        np.max(np.abs(z4_rate - chain[:, 3]) / (1.0 + np.abs(chain[:, 3]))))
    findings = context_zeta_findings(context)
    add("zeta_derivative", "d/dz of both closed forms (sympy) is the integrand", findings.derivative_error)
    zeta_grid = np.linspace(-3 * np.pi, 3 * np.pi, 601)
    fdiff = evaluate(
        sp.diff(Zeta(z2, c1, c2, c3), z2), {**context.constant_values, z2: zeta_grid}, zeta_grid.size
    )
    add("zeta_fdiff", "the sympy function Zeta differentiates to the integrand",
        np.max(np.abs(fdiff - zeta_derivative(zeta_grid, *context.constants[:3]))))
    add("zeta_continuous_quadrature", "continuous branch equals quadrature on the whole interval",
        findings.continuous_vs_quadrature)
    add("zeta_principal_quadrature", "principal branch equals quadrature on (−π, π)",
        findings.principal_vs_quadrature_in_principal_interval)
    add("zeta_principal_offsets", "principal branch = quadrature − n (Δ − π) on every period",
        findings.principal_offset_error)
    add("zeta_period_increment", "ζ(z + 2π) − ζ(z) equals the quadrature over a period",
        max(
            abs(findings.period_increment - findings.period_increment_quadrature),
            findings.period_increment_closed_form_error,
        ))
    add("zeta_jump_locations", "the principal branch's jumps found numerically lie exactly at (2n+1)π",
        0.0 if findings.jumps_only_at_odd_multiples_of_pi else float("inf"))
    add("zeta_jump_size", "numerical jumps equal the closed-form and sympy one-sided limits",
        max([abs(jump.size - findings.jump_size_formula) for jump in findings.jumps]
            + [abs(findings.jump_size_symbolic - findings.jump_size_formula)]), tolerance=1e-8)
    if checks:
        disagreeing = [check.id for check in checks if check.symbolic == "zero" and check.verdict == "fails"]
        add("symbolic_numeric_agreement", "no check is symbolically zero but numerically failing"
            + (f" (disagree: {disagreeing})" if disagreeing else ""),
            0.0 if not disagreeing else float("inf"))
        residuals = {
            check.id: check.corrected_residual for check in checks if check.corrected_residual is not None
        }
        wrong = [identifier for identifier, residual in residuals.items() if not residual <= ATOL * 10]
        add("corrected_forms_hold", "every corrected form holds against the dynamics"
            + (f" (not: {wrong})" if wrong else ""),
            max(residuals.values(), default=0.0),
            tolerance=ATOL * 10)
    return tuple(results)


# -- entry point ---------------------------------------------------------------------------------

#: The checks in the order of the paper.
CHECKS: tuple[tuple[str, Callable[[CheckContext], EquationCheck]], ...] = (
    ("eq4", check_eq4),
    ("eq6", check_eq6),
    ("eq6_affine_in_z4", check_eq6_affine_in_z4),
    ("eq7", check_eq7),
    ("eq8", check_eq8),
    ("subsidiary_second", check_subsidiary_second),
    ("phi_z", check_phi_z),
    ("zeta", check_zeta),
    ("zeta_singularity", check_zeta_singularity),
    ("eq9", check_eq9),
    ("eq10", check_eq10),
    ("eq9_10_not_affine_in_y3", check_eq9_10_not_affine_in_y3),
    ("eq11", check_eq11),
    ("y1", check_y1),
    ("y2", check_y2),
    ("equilibria", check_equilibria),
    ("e1_rate", check_e1_rate),
    ("y3d", check_y3d),
)
CHECK_IDS = tuple(identifier for identifier, _ in CHECKS)


def run_equation_checks(
    *, samples: int = 200, seed: int = 0, params: AcrobotParams | None = None
) -> EquationReport:
    """Check every printed equation of Section III and the toolkit's own sweep.

    Parameters
    ----------
    samples : int
        Random states per numeric comparison (≥ 1).
    seed : int
        Seed of the random states (≥ 0).
    params : AcrobotParams, optional
        Undamped parameters; default the paper's Table I (:meth:`AcrobotParams.table1`).

    Returns
    -------
    EquationReport
        ``.checks`` (one :class:`EquationCheck` per id of :data:`CHECK_IDS`),
        ``.self_consistency`` and ``.to_json()``.

    Raises
    ------
    InputError
        for ``samples < 1``, a negative seed, or damped parameters.
    """
    params = AcrobotParams.table1() if params is None else params
    context = CheckContext(params, samples=samples, seed=seed)
    checks = tuple(function(context) for _, function in CHECKS)
    return EquationReport(
        checks=checks,
        self_consistency=self_consistency(context, checks),
        params=params,
        samples=samples,
        seed=seed,
    )


def format_table(report: EquationReport, *, width: int = 110) -> str:
    """A readable plain-text table of the report: one block per check, then the self-consistency."""
    import textwrap

    def wrapped(label: str, text: str) -> list[str]:
        return textwrap.wrap(text, width=width, initial_indent=f"    {label}", subsequent_indent=" " * 6)

    constants = report.params.lumped_constants()
    lines = [
        "Section III of \"Quotient method for controlling the acrobot\", checked equation by equation",
        f"{report.samples} seeded random states (seed {report.seed}); parameters: "
        + ", ".join(f"{name}={value:g}" for name, value in report.params.as_dict().items())
        + "; c1..c5 = " + ", ".join(f"{value:.6g}" for value in constants),
        f"verdict: holds iff |printed − truth| ≤ {ATOL:g} + {RTOL:g}·|truth| at every sample "
        "(truth: the physical model)",
        "",
        f"{'id':<24} {'verdict':<8} {'max residual':>12}  {'symbolic':<14} title",
        "-" * min(width, 100),
    ]
    for check in report.checks:
        lines.append(
            f"{check.id:<24} {check.verdict:<8} {check.max_residual:>12.3e}  "
            f"{check.symbolic:<14} {check.title}"
        )
        lines += wrapped("premise: ", check.premise)
        lines += wrapped("note: ", check.note)
        for reading in check.readings:
            shown = reading.note and not reading.note.startswith("agrees")
            text = reading.premise + (f" — {reading.note}" if shown else "")
            lines += wrapped(f"reading: {reading.verdict} ({reading.max_residual:.3e}) ", text)
        if check.corrected is not None:
            residual = (
                "" if check.corrected_residual is None else f" [residual {check.corrected_residual:.3e}]"
            )
            lines += wrapped("corrected: ", display_string(check.corrected) + residual)
    passed = sum(check.passed for check in report.self_consistency)
    lines += ["", f"self-consistency of the recomputed sweep: {passed}/{len(report.self_consistency)} passed"]
    for check in report.self_consistency:
        if not check.passed:
            lines.append(f"    FAILED {check.name}: {check.description} (residual {check.max_residual:.3e})")
    holds = sum(check.verdict == "holds" for check in report.checks)
    lines.append(f"printed equations and claims: {holds} hold, {len(report.checks) - holds} fail")
    return "\n".join(lines)

r"""A printed expression against the truth: numerically at the samples, symbolically where sympy can decide.

Numerically, a printed value holds when |printed − truth| ≤ :data:`ATOL` + :data:`RTOL`·|truth|
at every sample (non-finite values fail). Symbolically, printed − derived is brought to a cheap
normal form and, when the numbers say it should vanish, simplified within a size budget:
``"zero"``, ``"nonzero"`` or ``"undecided"`` (:func:`symbolic_status`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from qtoolkit.checks.display import display_string
from qtoolkit.core.notation import Zeta
from qtoolkit.method.zeta import zeta_expression
from qtoolkit.model.codegen import compile_plain

__all__ = [
    "ATOL", "DISPLAY_BUDGET", "RANK_TOLERANCE", "RTOL", "SIMPLIFY_BUDGET", "Comparison", "SymbolicStatus",
    "compare", "evaluate", "evaluate_rows", "row_note", "symbolic_status", "with_continuous_zeta"
]

SymbolicStatus = Literal["zero", "nonzero", "undecided", "not applicable"]

#: Relative tolerance of every numeric verdict (dimensionless): the compiled expressions agree to
#: about 1e-14, so this leaves five orders of magnitude for rounding, while any real discrepancy of
#: an equation (a term, a sign) is of the size of the terms themselves.
RTOL = 1e-9
#: Absolute tolerance of every numeric verdict, in the unit of the compared quantity (rad/s, N·m·s,
#: …, all of order 1 to 1e3 at the sampled states); the same reasoning as :data:`RTOL`.
ATOL = 1e-9
#: Singular values below this fraction of the largest count as zero in a numerical rank: the
#: Jacobians are evaluated from exact expressions, so only rounding (~1e-16 relative) is below it.
RANK_TOLERANCE = 1e-9
#: Expressions larger than this (sympy ``count_ops``) are only cancelled and factored, never
#: passed to ``sympy.simplify``, whose trigonometric search grows far too expensive on them.
SIMPLIFY_BUDGET = 250
#: A reduced difference larger than this (``count_ops``) is reported as "(large)": printing it
#: would not help a reader.
DISPLAY_BUDGET = 60


# -- evaluation ------------------------------------------------------------------------------------


def with_continuous_zeta(expression: sp.Expr) -> sp.Expr:
    """ζ(·) replaced by its continuous-branch closed form (smooth on ℝ)."""
    return expression.replace(
        lambda node: isinstance(node, Zeta), lambda node: zeta_expression(*node.args, branch="continuous")
    )


@lru_cache(maxsize=None)
def _compiled(expression: sp.Expr) -> tuple[tuple[sp.Symbol, ...], Callable]:
    closed = with_continuous_zeta(sp.sympify(expression))
    symbols = tuple(sorted(closed.free_symbols, key=str))
    # Without common-subexpression elimination: each expression is compiled on its own, once.
    return symbols, compile_plain(symbols, closed, backend="numpy", cse=False)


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


# -- the symbolic comparison -------------------------------------------------------------------------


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
        display_string(sp.factor(expression)) if sp.count_ops(expression) <= DISPLAY_BUDGET else "(large)"
        for expression in reduced
    ]
    if all(expression == 0 for expression in reduced):
        return "zero", strings
    if not numeric_holds:
        return "nonzero", strings
    return "undecided" if undecided else "zero", strings


# -- the numeric comparison --------------------------------------------------------------------------


@dataclass(frozen=True)
class Comparison:
    """Elementwise comparison of printed and true values, shape (samples, rows)."""

    max_residual: float
    holds: bool
    row_residuals: tuple[float, ...]
    row_holds: tuple[bool, ...]
    opposite_sign_rows: tuple[int, ...]

    def failing_rows(self) -> list[int]:
        """The rows (from 1) where the printed values differ from the truth."""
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
        row + 1 for row in range(residual.shape[1]) if not row_holds[row] and bool(np.all(opposite[:, row]))
    )
    return Comparison(
        max_residual=float(np.max(residual)),
        holds=all(row_holds),
        row_residuals=tuple(float(np.max(residual[:, row])) for row in range(residual.shape[1])),
        row_holds=row_holds,
        opposite_sign_rows=opposite_rows,
    )


def row_note(
    comparison: Comparison, *, names: Sequence[str] | None = None, reference: str = "the truth"
) -> str:
    """One line naming the rows that fail, and those that are exactly minus ``reference``."""
    if comparison.holds:
        return f"agrees with {reference} at every sample"

    def label(rows: Sequence[int]) -> str:
        return ", ".join(names[row - 1] if names else f"row {row}" for row in rows)

    def verb(rows: Sequence[int], singular: str, plural: str) -> str:
        return singular if len(rows) == 1 else plural

    failing, opposite = comparison.failing_rows(), comparison.opposite_sign_rows
    text = (
        f"{label(failing)} {verb(failing, 'differs', 'differ')} from {reference} "
        f"(max residual {comparison.max_residual:.3g})"
    )
    if opposite:
        text += f"; {label(opposite)} {verb(opposite, 'is', 'are')} exactly minus {reference} at every sample"
    return text

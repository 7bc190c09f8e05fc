"""Compile sympy expressions into vectorised numpy functions.

One mechanism for every symbolic-to-numeric step of the toolkit, so that the derived model, the
quotient sweep and the controller law all broadcast the same way: arguments of any (mutually
broadcastable) shapes, results stacked on a new last axis.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import sympy as sp
from numpy.typing import NDArray


def compile_expressions(
    expressions: Sequence[sp.Expr], arguments: Sequence[sp.Symbol]
) -> Callable[..., NDArray[np.float64]]:
    """Compile scalar expressions into ``fn(*values) -> array``, shape ``broadcast + (len,)``.

    ``values`` are given in the order of ``arguments`` and broadcast against each other;
    expressions that do not depend on some argument (constants included) are broadcast too.
    Common subexpressions are eliminated once for the whole list.
    """
    expressions = [sp.sympify(expression) for expression in expressions]
    raw = sp.lambdify(list(arguments), expressions, modules="numpy", cse=True)

    def evaluate(*values: object) -> NDArray[np.float64]:
        arrays = [np.asarray(value, dtype=float) for value in values]
        shape = np.broadcast_shapes(*(array.shape for array in arrays)) if arrays else ()
        results = raw(*arrays)
        out = np.empty(shape + (len(expressions),))
        for index, result in enumerate(results):
            out[..., index] = result
        return out

    evaluate.__doc__ = f"Compiled from {len(expressions)} sympy expressions in {list(arguments)}."
    return evaluate


def compile_matrix(
    matrix: sp.Matrix, arguments: Sequence[sp.Symbol]
) -> Callable[..., NDArray[np.float64]]:
    """Like :func:`compile_expressions` for a matrix: result shape ``broadcast + matrix.shape``."""
    rows, columns = matrix.shape
    flat = compile_expressions(list(matrix), arguments)

    def evaluate(*values: object) -> NDArray[np.float64]:
        out = flat(*values)
        return out.reshape(out.shape[:-1] + (rows, columns))

    return evaluate

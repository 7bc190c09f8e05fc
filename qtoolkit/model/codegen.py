"""sympy expressions → numerical functions: the one place qtoolkit calls ``sympy.lambdify``.

Two back ends, chosen by the caller:

* ``compile_expressions`` / ``compile_matrix``: vectorised numpy in float64, arguments of any
  mutually broadcastable shapes, results stacked on a new last axis (the derived model, the sweep,
  the checks);
* ``compile_plain``: the plain lambdified function, with ``backend="numpy"`` (works on complex
  arrays for complex-step derivatives and on Drake's ``AutoDiffXd``, whose math numpy dispatches
  to) or ``backend="math"`` (Python floats only, the fastest for one state at a time: the scalar
  controllers and the reference integrator's right-hand side).

The numba kernels of the batch simulator are generated as source code from the same sympy
expressions (:mod:`qtoolkit.studies.batch.codegen`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import NDArray

__all__ = ["Backend", "compile_expressions", "compile_matrix", "compile_plain"]

Backend = Literal["numpy", "math"]


def compile_plain(
    arguments: Sequence[sp.Symbol], expressions: object, *, backend: Backend, cse: bool = True
) -> Callable[..., object]:
    """``sympy.lambdify(arguments, expressions)`` on the named back end.

    ``expressions`` is one expression or a list of them (the function then returns a list).
    ``cse`` eliminates common subexpressions once for all of them.
    """
    if backend not in ("numpy", "math"):
        raise ValueError(f"unknown back end {backend!r}; expected 'numpy' or 'math'")
    return sp.lambdify(list(arguments), expressions, modules=backend, cse=cse)


def compile_expressions(
    expressions: Sequence[sp.Expr], arguments: Sequence[sp.Symbol]
) -> Callable[..., NDArray[np.float64]]:
    """Compile scalar expressions into ``fn(*values) -> array``, shape ``broadcast + (len,)``.

    ``values`` are given in the order of ``arguments`` and broadcast against each other;
    expressions that do not depend on some argument (constants included) are broadcast too.
    Common subexpressions are eliminated once for the whole list.
    """
    expressions = [sp.sympify(expression) for expression in expressions]
    raw = compile_plain(arguments, expressions, backend="numpy", cse=True)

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


def compile_matrix(matrix: sp.Matrix, arguments: Sequence[sp.Symbol]) -> Callable[..., NDArray[np.float64]]:
    """Like :func:`compile_expressions` for a matrix: result shape ``broadcast + matrix.shape``."""
    rows, columns = matrix.shape
    flat = compile_expressions(list(matrix), arguments)

    def evaluate(*values: object) -> NDArray[np.float64]:
        out = flat(*values)
        return out.reshape(out.shape[:-1] + (rows, columns))

    return evaluate

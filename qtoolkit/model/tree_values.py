"""Values of sympy expression trees at many samples, by walking the tree: no code is generated.

:mod:`qtoolkit.model.codegen` compiles an expression once and evaluates it fast; this module is
for the other case, thousands of *slightly different* expressions (the candidate edits of
:mod:`qtoolkit.checks.mistake_location`, each one term changed). Walking the tree with a cache
keyed by sub-expression computes only the nodes an edit changed, so a candidate costs
microseconds instead of the milliseconds of a ``lambdify`` (measured on an Intel Xeon, 200 edits
of the paper's f3 at 64 samples: 0.019 ms each against 6.2 ms for ``lambdify`` and one call,
a ratio of ~300). It also never executes text: only the node types below are understood, and
any other raises ``ValueError``.

Supported: symbols (bound in ``env``), numbers, π and e, +, ×, powers, sin, cos, tan, asin,
acos, atan, atan2, sinh, cosh, tanh, exp, log, Abs.
"""

from __future__ import annotations

import numpy as np
import sympy as sp
from numpy.typing import NDArray

__all__ = ["TreeEvaluator"]

_FUNCTIONS = {
    sp.sin: np.sin, sp.cos: np.cos, sp.tan: np.tan, sp.asin: np.arcsin, sp.acos: np.arccos,
    sp.atan: np.arctan, sp.sinh: np.sinh, sp.cosh: np.cosh, sp.tanh: np.tanh, sp.exp: np.exp,
    sp.log: np.log, sp.Abs: np.abs,
}


class TreeEvaluator:
    """Evaluate expressions over the symbols bound in ``env`` (arrays of one shape, or scalars).

    Values are cached per sub-expression, so evaluating many expressions that share most of
    their tree is cheap. A new ``env`` needs a new evaluator.
    """

    def __init__(self, env: dict[sp.Symbol, object]) -> None:
        self.env = {symbol: np.asarray(value, dtype=float) for symbol, value in env.items()}
        self._cache: dict[sp.Basic, NDArray[np.float64]] = {}

    def __call__(self, expression: sp.Basic) -> NDArray[np.float64]:
        cached = self._cache.get(expression)
        if cached is not None:
            return cached
        value = self._evaluate(expression)
        self._cache[expression] = value
        return value

    def _evaluate(self, node: sp.Basic) -> NDArray[np.float64]:
        if node.is_Symbol:
            if node not in self.env:
                raise ValueError(f"no value for {node}")
            return self.env[node]
        if node.is_Number or node in (sp.pi, sp.E):
            return np.asarray(float(node))
        if node.is_Add:
            total = self(node.args[0])
            for argument in node.args[1:]:
                total = total + self(argument)
            return total
        if node.is_Mul:
            product = self(node.args[0])
            for argument in node.args[1:]:
                product = product * self(argument)
            return product
        if node.is_Pow:
            base, exponent = node.args
            if exponent == sp.Rational(1, 2):
                return np.sqrt(self(base))
            if exponent.is_Integer:
                power = int(exponent)
                value = self(base)
                return 1.0 / value ** (-power) if power < 0 else value**power
            return np.power(self(base), self(exponent))
        if isinstance(node, sp.atan2):
            return np.arctan2(self(node.args[0]), self(node.args[1]))
        function = _FUNCTIONS.get(node.func)
        if function is not None:
            return function(self(node.args[0]))
        raise ValueError(f"cannot evaluate {type(node).__name__} nodes")

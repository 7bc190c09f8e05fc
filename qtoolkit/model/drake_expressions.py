"""sympy expressions → ``pydrake.symbolic``, and the Drake system that evaluates them in C++.

The Drake back end of the toolkit's code generation (:mod:`qtoolkit.model.codegen` holds the
numpy and math ones): :func:`sympy_to_drake` converts an expression by a walk of its tree (never
strings), and :func:`symbolic_function_system` wraps converted outputs in a
``SymbolicVectorSystem``, which Drake evaluates without calling Python, for ``double`` and, through
the symbolic Jacobian, for ``AutoDiffXd`` (so ``Linearize`` differentiates through it exactly).

Evaluation cost. ``Expression::Evaluate`` walks the tree without memoising shared subexpressions
(a product costs one ``std::pow`` per factor, a variable one hash lookup), and every
``SymbolicVectorSystem`` in a diagram costs about 1.5 µs per evaluation whatever its size
(measured: a chain of pass-through systems, runge_kutta3 steps of an ``AcrobotPlant``). Splitting a
law into a chain of systems at its common subexpressions therefore gains little: the quotient law
of the paper's derivation file (806 nodes as one tree, 270 after ``sympy.cse``) took 12.2 µs an
evaluation as one system and 8.9 µs at best as two (the common subexpressions used at least 4
times computed first; 12 splits by use count and size measured), with other rounding (6e-15
relative), and chains of three or more were slower. One system per law is what
:func:`symbolic_function_system` builds.

Where an evaluation's time goes (``perf record`` of the paper's law in a closed-loop run, AMD EPYC,
2026-12-25, 11.5 µs an evaluation): glibc's ``pow`` 40 % (a product's factors, each raised to its
exponent, mostly 1, at about 16 ns a call), ``cos`` 10 %, the hash lookups of variables 10 %,
the tree walk itself 12 %, ``sin`` 4 %. Writing every product as a quotient by a reciprocal
(``a / (1 / b)``, which Drake evaluates by division) took 10.5 µs to 8.4 µs (best of 5, the two
alternating in one process) but is not usable:
Drake's division raises on a zero divisor, and the law's products have factors that vanish
(the velocities at rest). Rewriting the law as one fraction in Horner form, its sines and cosines
computed first by a second system, gave 8.6 µs against 11.2 µs in the same run. The goal of
3× Drake's C++ controller needs the whole closed-loop evaluation within about 4.5 µs (3 × its
1.5 µs), about 2.5 µs for the law's tree: ``analysis/bench_drake.py``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import sympy as sp

from qtoolkit.core.errors import InputError

__all__ = ["SUPPORTED_NODES", "symbolic_function_system", "sympy_to_drake"]

#: What :func:`sympy_to_drake` accepts, for its error message.
SUPPORTED_NODES = ("numbers, symbols, + * **, sin cos tan asin acos atan atan2 sinh cosh tanh exp log sqrt Abs, "
                   "floor ceiling Min Max, Piecewise with < <= > >= And Or Not conditions, pi, E")


def _drake_functions() -> dict[type, tuple[Callable[..., Any], int]]:
    from pydrake import symbolic

    return {
        sp.sin: (symbolic.sin, 1), sp.cos: (symbolic.cos, 1), sp.tan: (symbolic.tan, 1),
        sp.asin: (symbolic.asin, 1), sp.acos: (symbolic.acos, 1), sp.atan: (symbolic.atan, 1),
        sp.atan2: (symbolic.atan2, 2),  # sympy's atan2(y, x), Drake's atan2(y, x): the same order
        sp.sinh: (symbolic.sinh, 1), sp.cosh: (symbolic.cosh, 1), sp.tanh: (symbolic.tanh, 1),
        sp.exp: (symbolic.exp, 1), sp.log: (symbolic.log, 1), sp.Abs: (symbolic.abs, 1),
        sp.floor: (symbolic.floor, 1), sp.ceiling: (symbolic.ceil, 1),
    }


def _relations() -> dict[type, Callable[[Any, Any], Any]]:
    return {
        sp.StrictLessThan: lambda left, right: left < right, sp.LessThan: lambda left, right: left <= right,
        sp.StrictGreaterThan: lambda left, right: left > right, sp.GreaterThan: lambda left, right: left >= right,
    }


def sympy_to_drake(expression: sp.Expr, variables: Mapping[sp.Symbol, Any]):
    """The ``pydrake.symbolic.Expression`` of a sympy expression, by a walk of its tree.

    Accepted nodes (:data:`SUPPORTED_NODES`): finite real numbers, ``pi``, ``E``, the symbols of
    ``variables`` (each mapped to a ``pydrake.symbolic.Variable`` or ``Expression``), ``+``, ``*``,
    ``**`` (a power ½ as ``sqrt``), sin cos tan asin acos atan atan2 sinh cosh tanh exp log Abs,
    floor and ceiling, ``Min``/``Max`` (as nested ``min``/``max``) and ``Piecewise`` (as nested
    ``if_then_else``, its last condition ``True``) with conditions built from ``<``, ``<=``, ``>``,
    ``>=``, And, Or, Not. Anything else (another function, ``Eq``, a complex or infinite number, a
    symbol not in ``variables``) raises :class:`InputError` (a ``ValueError``) naming it. No
    string is parsed and nothing is evaluated by Python: the result is exact up to float rounding
    of constants. Shared subtrees are converted once and shared (Drake still evaluates each use).
    """
    from pydrake import symbolic

    functions = _drake_functions()
    relations = _relations()
    converted: dict[sp.Basic, Any] = {}

    def walk(node: sp.Basic):
        if node in converted:
            return converted[node]
        if isinstance(node, sp.Symbol):
            if node not in variables:
                raise InputError(f"the expression uses {node}, which is not one of {sorted(map(str, variables))}")
            value = variables[node]
            result = value if isinstance(value, symbolic.Expression) else symbolic.Expression(value)
        elif isinstance(node, sp.Number):
            if not (node.is_real and node.is_finite):
                raise InputError(f"the expression contains the number {node}, which is not finite and real")
            result = symbolic.Expression(float(node))
        elif node is sp.pi or node is sp.E:
            result = symbolic.Expression(float(node))
        elif isinstance(node, sp.Add):
            result = walk(node.args[0])
            for term in node.args[1:]:
                result = result + walk(term)
        elif isinstance(node, sp.Mul):
            result = walk(node.args[0])
            for factor in node.args[1:]:
                result = result * walk(factor)
        elif isinstance(node, sp.Pow):
            base, exponent = node.args
            result = symbolic.sqrt(walk(base)) if exponent == sp.S.Half else symbolic.pow(walk(base), walk(exponent))
        elif isinstance(node, (sp.Min, sp.Max)):
            combine = symbolic.min if isinstance(node, sp.Min) else symbolic.max
            result = walk(node.args[0])
            for argument in node.args[1:]:
                result = combine(result, walk(argument))
        elif isinstance(node, sp.Piecewise):
            *branches, (last, otherwise) = node.args
            if otherwise is not sp.true:
                raise InputError(f"a Piecewise needs a last branch whose condition is True, got {node}")
            result = walk(last)
            for value, condition in reversed(branches):
                result = symbolic.if_then_else(walk(condition), walk(value), result)
        elif type(node) in relations:
            result = relations[type(node)](walk(node.args[0]), walk(node.args[1]))
        elif isinstance(node, (sp.And, sp.Or)):
            combine = symbolic.logical_and if isinstance(node, sp.And) else symbolic.logical_or
            result = walk(node.args[0])
            for argument in node.args[1:]:
                result = combine(result, walk(argument))
        elif isinstance(node, sp.Not):
            result = symbolic.logical_not(walk(node.args[0]))
        elif type(node) in functions:
            function, arity = functions[type(node)]
            if len(node.args) != arity:
                raise InputError(f"{node.func}: expected {arity} argument(s), got {len(node.args)}")
            result = function(*(walk(argument) for argument in node.args))
        else:
            raise InputError(f"cannot convert {type(node).__name__} ({node}) to a Drake expression: only "
                             f"{SUPPORTED_NODES}")
        converted[node] = result
        return result

    return walk(sp.sympify(expression))


def symbolic_function_system(inputs: Sequence[Any], outputs: Sequence[Any]):
    """A ``SymbolicVectorSystem`` y = outputs(inputs): input port 0 the vector of ``inputs``
    (``pydrake.symbolic.Variable``), output port 0 the ``outputs`` (``pydrake.symbolic.Expression``),
    direct feedthrough, scalar-convertible to ``AutoDiffXd``.

    The system also carries one continuous state that stays 0 (ż = 0) and feeds nothing: Drake
    v1.51.1's ``SymbolicVectorSystem`` without a state aborts (``DRAKE_DEMAND(dynamics_.size() >
    0)`` in ``DoCalcTimeDerivatives``) as soon as a diagram asks for its time derivatives. The state
    has zero error, so it leaves an error-controlled integrator's steps unchanged; a ``Linearize``
    of the diagram has a zero row and column for it.
    """
    from pydrake import symbolic
    from pydrake.systems.primitives import SymbolicVectorSystem

    placeholder = symbolic.Variable("drake_workaround_state")
    return SymbolicVectorSystem(state=[placeholder], dynamics=[symbolic.Expression(0.0)], input=list(inputs),
                                output=list(outputs))

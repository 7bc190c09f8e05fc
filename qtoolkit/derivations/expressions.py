r"""The safe expression parser: a derivation file's text becomes sympy, and nothing in it runs.

A derivation file is data received from someone else, so its expressions are *parsed, never
evaluated*. :func:`parse_expression` reads the text with :func:`ast.parse` (which only builds a
syntax tree) and walks that tree through a whitelist, building the sympy expression node by node
with sympy operations on sympy objects. What the walk accepts:

====================  ============================================================================
numbers               ``2``, ``0.083``, ``1e-3``: finite, at most 1e300 in magnitude, and *exact*:
                      the decimal text becomes an :class:`sympy.Rational` (0.083 → 83/1000)
names                 the declared names given in ``symbols``, and the constants ``pi`` and ``E``
operators             binary ``+ - * / **`` and unary ``+ -``, with Python's precedence
calls                 ``sin cos tan asin acos atan atan2 sinh cosh tanh sqrt exp log abs`` by bare
                      name, with positional arguments and the right number of them
====================  ============================================================================

Everything else — attributes, subscripts, lambdas, comprehensions, keyword arguments, starred
arguments, comparisons, boolean operators, conditional expressions, strings and f-strings, a call
of any other name, an undeclared name — is refused with :class:`~qtoolkit.core.errors.InputError`
whose one-line message starts with ``where`` (the file and the key) and names the construct.
Resource limits refuse what would make sympy (not the file) do unbounded work: the text's
length, its nesting depth, numeric exponents and the size of every number built.

Sums are kept as written. For every chain of ``+`` and ``−`` in the text (outermost first, then
in the order they are read) :attr:`ParsedExpression.sums` holds its additive terms *in written
order*, a subtracted term as its negation, so that a check can point at "the third term of the
numerator". A subtracted product is built with its leading factor negated — ``a - (b + c)*d`` as
``a + (-(b + c))*d`` — so that it has the same tree as the same term written with a leading unary
minus, the way the paper's transcription in :mod:`qtoolkit.paper.section2` is typed.
"""

from __future__ import annotations

import ast
import decimal
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy as sp

from qtoolkit.core.errors import InputError

__all__ = [
    "CONSTANTS", "FUNCTIONS", "MAX_EXPONENT", "MAX_EXPRESSION_CHARS", "MAX_LITERAL_DIGITS",
    "MAX_LITERAL_MAGNITUDE", "MAX_NESTING_DEPTH", "MAX_NUMBER_BITS", "RESERVED_NAMES",
    "ParsedExpression", "parse_expression"
]

#: Longest expression text accepted [characters]: the paper's longest numerator is ~200; a
#: hand derivation of a two-link robot fits in a few thousand.
MAX_EXPRESSION_CHARS = 20_000
#: Deepest nesting of operations and calls accepted [levels]; a chain of ``+``/``−`` or of
#: ``*``/``/`` counts as one level however long it is. Hand-written equations stay far below
#: this, and it keeps the walk far from Python's recursion limit.
MAX_NESTING_DEPTH = 100
#: Largest |n| of a numeric exponent ``x**n``: more would let a short text ask sympy for
#: numbers or powers of unbounded size (``2**10**10``).
MAX_EXPONENT = 64
#: Largest magnitude of a numeric literal (and smallest of a non-zero one, as its reciprocal).
MAX_LITERAL_MAGNITUDE = 1e300
#: Most significant digits of a numeric literal: a double needs 17.
MAX_LITERAL_DIGITS = 40
#: Largest bit length of the numerator or denominator of any number built while parsing
#: (≈ 1e301): bounds the exact arithmetic on constants such as ``(10**64)**64``.
MAX_NUMBER_BITS = 1000

#: The callable functions: name → (sympy function, number of arguments).
FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int]] = {
    "sin": (sp.sin, 1), "cos": (sp.cos, 1), "tan": (sp.tan, 1),
    "asin": (sp.asin, 1), "acos": (sp.acos, 1), "atan": (sp.atan, 1), "atan2": (sp.atan2, 2),
    "sinh": (sp.sinh, 1), "cosh": (sp.cosh, 1), "tanh": (sp.tanh, 1),
    "sqrt": (sp.sqrt, 1), "exp": (sp.exp, 1), "log": (sp.log, 1), "abs": (sp.Abs, 1),
}
#: The named constants every expression may use.
CONSTANTS: dict[str, sp.Expr] = {"pi": sp.pi, "E": sp.E}
#: Names a file may not declare: the functions and the constants.
RESERVED_NAMES = frozenset(FUNCTIONS) | frozenset(CONSTANTS)

_ALLOWED = "numbers, declared names, pi, E, + - * / ** and " + " ".join(FUNCTIONS)
_NOT_FINITE = (sp.zoo, sp.nan, sp.oo, -sp.oo)
#: How the refused binary operators are written, for messages.
_OPERATOR_TEXT = {
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<", ast.RShift: ">>",
    ast.BitOr: "|", ast.BitXor: "^", ast.BitAnd: "&",
}


@dataclass(frozen=True)
class ParsedExpression:
    """One expression of a derivation file, parsed.

    Attributes
    ----------
    text : str
        The text as the file gives it.
    where : str
        ``"<file name>: <key>"``, the prefix of every message about it.
    expr : sympy.Expr
        The expression. Definition names appear as their own symbols (not substituted; see
        :meth:`qtoolkit.derivations.document.Derivation.expanded`).
    sums : tuple of tuple of sympy.Expr
        For every chain of ``+`` and ``−`` in the text, outermost first, its additive terms in
        written order (a subtracted term as its negation): ``(a + b - c)/d`` gives ``((a, b, -c),)``.
    names : tuple of str
        The declared names the text uses, in the order they first appear (``pi`` and ``E`` not
        included): what the text refers to, even where sympy cancels it (``c2 - c2``).
    """

    text: str
    where: str
    expr: sp.Expr
    sums: tuple[tuple[sp.Expr, ...], ...]
    names: tuple[str, ...] = ()


def _quoted(text: str, limit: int = 40) -> str:
    """``text`` as a short one-line quotation."""
    return repr(text if len(text) <= limit else text[:limit] + "…")


def _describe(node: ast.AST) -> str:
    """What a refused syntax node is, in words."""
    if isinstance(node, ast.Attribute):
        return f"attribute access ('.{node.attr[:40]}')"
    if isinstance(node, ast.Constant):
        kind = {str: "a string", bytes: "a bytes literal", bool: "a boolean", complex: "a complex number"}
        return kind.get(type(node.value), f"the constant {node.value!r}")
    words = {
        ast.Subscript: "a subscript ([...])", ast.Lambda: "a lambda", ast.ListComp: "a comprehension",
        ast.SetComp: "a comprehension", ast.DictComp: "a comprehension", ast.GeneratorExp: "a comprehension",
        ast.JoinedStr: "an f-string", ast.FormattedValue: "an f-string", ast.Compare: "a comparison",
        ast.BoolOp: "a boolean operator (and/or)", ast.IfExp: "a conditional expression (if/else)",
        ast.Tuple: "a tuple", ast.List: "a list", ast.Dict: "a dict", ast.Set: "a set",
        ast.Starred: "a starred argument", ast.NamedExpr: "an assignment (:=)", ast.Await: "await",
        ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "a slice",
    }
    if isinstance(node, ast.BinOp):
        return f"the operator {_OPERATOR_TEXT.get(type(node.op), type(node.op).__name__)!r}"
    if isinstance(node, ast.UnaryOp):
        return "the operator 'not'" if isinstance(node.op, ast.Not) else "the operator '~'"
    return words.get(type(node), f"the construct {type(node).__name__}")


class _Builder:
    """One walk of one syntax tree; ``fail`` raises the one-line error."""

    def __init__(self, source: str, symbols: Mapping[str, sp.Symbol], where: str) -> None:
        self.source = source
        self.symbols = symbols
        self.where = where
        self.sums: list[tuple[sp.Expr, ...]] = []
        self.names: dict[str, None] = {}

    def fail(self, problem: str) -> InputError:
        return InputError(f"{self.where}: {problem}")

    def refuse(self, node: ast.AST) -> InputError:
        return self.fail(f"{_describe(node)} is not allowed (expressions may use {_ALLOWED})")

    # -- numbers ----------------------------------------------------------------------------

    def checked_number(self, value: sp.Expr) -> sp.Expr:
        """``value`` if it is not a rational too large to keep exact arithmetic cheap."""
        if isinstance(value, sp.Rational) and max(abs(value.p).bit_length(), value.q.bit_length()) > MAX_NUMBER_BITS:
            raise self.fail(f"a number beyond about 1e{int(MAX_NUMBER_BITS * math.log10(2))} arises")
        return value

    def literal(self, node: ast.Constant) -> sp.Expr:
        value = node.value
        if type(value) is int:
            if abs(value) > MAX_LITERAL_MAGNITUDE:
                raise self.fail(f"the number {_quoted(str(value))} exceeds {MAX_LITERAL_MAGNITUDE:g}")
            return sp.Integer(value)
        if type(value) is not float:
            raise self.refuse(node)
        text = (ast.get_source_segment(self.source, node) or repr(value)).replace("_", "")
        try:
            exact = decimal.Decimal(text)
        except decimal.InvalidOperation:  # not a decimal literal; cannot happen for a float token
            raise self.fail(f"the number {_quoted(text)} is not a decimal number") from None
        if not exact.is_finite() or not math.isfinite(value) or abs(value) > MAX_LITERAL_MAGNITUDE:
            raise self.fail(f"the number {_quoted(text)} is not finite or exceeds {MAX_LITERAL_MAGNITUDE:g}")
        significant = "".join(map(str, exact.as_tuple().digits)).strip("0")
        if exact != 0 and (abs(value) < 1.0 / MAX_LITERAL_MAGNITUDE or len(significant) > MAX_LITERAL_DIGITS):
            raise self.fail(f"the number {_quoted(text)} is below {1.0 / MAX_LITERAL_MAGNITUDE:g} in "
                            f"magnitude or has more than {MAX_LITERAL_DIGITS} digits")
        numerator, denominator = exact.as_integer_ratio()
        return sp.Rational(numerator, denominator)

    # -- the walk ---------------------------------------------------------------------------

    def build(self, node: ast.AST, depth: int) -> sp.Expr:
        if depth > MAX_NESTING_DEPTH:
            raise self.fail(f"nested deeper than {MAX_NESTING_DEPTH} levels")
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
            return self.sum_chain(node, depth)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            return self.product_chain(node, depth, negate_first=False)
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            return self.power(node, depth)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.build(node.operand, depth + 1)
            return -operand if isinstance(node.op, ast.USub) else operand
        if isinstance(node, ast.Constant):
            return self.literal(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        raise self.refuse(node)

    def name(self, node: ast.Name) -> sp.Expr:
        if node.id in self.symbols:
            self.names.setdefault(node.id, None)
            return self.symbols[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        if node.id in FUNCTIONS:
            raise self.fail(f"{node.id!r} is a function: call it, as in {node.id}(...)")
        raise self.fail(f"{_quoted(node.id)} is not a declared name")

    def sum_chain(self, node: ast.BinOp, depth: int) -> sp.Expr:
        """A chain a ± b ± c …: its terms are recorded in written order (pre-order: this chain
        before the chains inside its terms)."""
        operands: list[tuple[bool, ast.AST]] = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
            operands.append((isinstance(node.op, ast.Sub), node.right))
            node = node.left
        operands.append((False, node))
        operands.reverse()
        slot = len(self.sums)
        self.sums.append(())
        terms = [self.term(operand, depth, negated) for negated, operand in operands]
        self.sums[slot] = tuple(terms)
        total = terms[0]
        for term in terms[1:]:
            total = self.checked_number(total + term)
        return total

    def term(self, node: ast.AST, depth: int, negated: bool) -> sp.Expr:
        """One additive term; a subtracted product has its leading factor negated."""
        if not negated:
            return self.build(node, depth + 1)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            return self.product_chain(node, depth + 1, negate_first=True)
        return -self.build(node, depth + 1)

    def product_chain(self, node: ast.BinOp, depth: int, *, negate_first: bool) -> sp.Expr:
        """A chain a * b / c …, multiplied left to right as Python would."""
        operands: list[tuple[bool, ast.AST]] = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            operands.append((isinstance(node.op, ast.Div), node.right))
            node = node.left
        first = self.build(node, depth + 1)
        result = -first if negate_first else first
        for divides, operand in reversed(operands):
            factor = self.build(operand, depth + 1)
            if divides and factor == 0:
                raise self.fail("division by zero")
            result = self.checked_number(result / factor if divides else result * factor)
        return result

    def power(self, node: ast.BinOp, depth: int) -> sp.Expr:
        base = self.build(node.left, depth + 1)
        exponent = self.build(node.right, depth + 1)
        if exponent.is_number:
            if exponent.is_real is not True or abs(exponent) > MAX_EXPONENT:
                shown = str(exponent) if len(str(exponent)) <= 40 else str(exponent)[:40] + "…"
                raise self.fail(f"the exponent {shown} exceeds the limit |n| <= {MAX_EXPONENT}")
            if isinstance(base, sp.Rational) and isinstance(exponent, sp.Rational):
                bits = max(abs(base.p).bit_length(), base.q.bit_length()) * abs(exponent)
                if bits > MAX_NUMBER_BITS:
                    raise self.fail(f"a number beyond about 1e{int(MAX_NUMBER_BITS * math.log10(2))} arises")
        if base == 0 and exponent.is_negative:
            raise self.fail("division by zero (0 to a negative power)")
        return self.checked_number(base**exponent)

    def call(self, node: ast.Call, depth: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise self.refuse(node.func)
        name = node.func.id
        if name not in FUNCTIONS:
            raise self.fail(f"a call of {_quoted(name)}, which is not one of the functions {' '.join(FUNCTIONS)}")
        if node.keywords:
            keyword = (node.keywords[0].arg or "**")[:40]
            raise self.fail(f"keyword arguments are not allowed ({name}(... {keyword}=...))")
        for argument in node.args:
            if isinstance(argument, ast.Starred):
                raise self.refuse(argument)
        function, arity = FUNCTIONS[name]
        if len(node.args) != arity:
            raise self.fail(f"{name} takes {arity} argument{'s' if arity > 1 else ''}, got {len(node.args)}")
        result = function(*(self.build(argument, depth + 1) for argument in node.args))
        if result.has(*_NOT_FINITE):
            raise self.fail(f"{name}(...) is not finite here")
        return result


def _syntax_problem(error: SyntaxError, text: str) -> str:
    # The parenthesis put before the text shares its first line, so line numbers are the text's
    # (the closing one, on a line of its own, is reported as the text's last line).
    line = f" (line {min(error.lineno, text.count(chr(10)) + 1)})" if error.lineno else ""
    return f"not a valid expression: {(error.msg or 'invalid syntax').splitlines()[0]}{line}"


def parse_expression(text: str, symbols: Mapping[str, sp.Symbol], *, where: str) -> ParsedExpression:
    """Parse ``text`` into sympy over ``symbols`` by a whitelisted walk of its syntax tree.

    Parameters
    ----------
    text : str
        The expression, in Python/sympy syntax; it may span lines and carry ``#`` comments.
    symbols : mapping of str to sympy.Symbol
        The declared names and their symbols; the only names besides ``pi`` and ``E`` that the
        text may use.
    where : str
        ``"<file name>: <key>"``, the start of every error message.

    Returns
    -------
    ParsedExpression

    Raises
    ------
    qtoolkit.core.errors.InputError
        With one line ``"<where>: <problem>"`` for anything outside the whitelist of the module
        docstring, and for text beyond the resource limits.
    """
    if not isinstance(text, str):
        raise InputError(f"{where}: an expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise InputError(f"{where}: the expression is {len(text)} characters long, more than the "
                         f"{MAX_EXPRESSION_CHARS} allowed")
    if not text.strip():
        raise InputError(f"{where}: the expression is empty")
    if "\x00" in text:
        raise InputError(f"{where}: the expression contains a NUL character")
    # Parenthesised so that the text may span lines and indent as it likes; the newline before the
    # closing parenthesis ends a trailing comment.
    source = "(" + text + "\n)"
    try:
        with warnings.catch_warnings():
            # The compiler's SyntaxWarnings ("'str' object is not callable") would only be noise:
            # the walk below refuses those constructs with a message of its own.
            warnings.simplefilter("ignore")
            tree = ast.parse(source, mode="eval")
    except SyntaxError as error:
        raise InputError(f"{where}: {_syntax_problem(error, text)}") from None
    except (RecursionError, MemoryError):
        raise InputError(f"{where}: the expression is too deeply nested to parse") from None
    except ValueError as error:  # e.g. an integer literal beyond Python's digit limit
        raise InputError(f"{where}: not a valid expression: {str(error).splitlines()[0][:120]}") from None
    builder = _Builder(source, symbols, where)
    try:
        expr = builder.build(tree.body, 0)
    except RecursionError:
        raise InputError(f"{where}: the expression is too deeply nested") from None
    if expr.has(*_NOT_FINITE):
        raise InputError(f"{where}: the expression is not finite (a division by zero?)")
    return ParsedExpression(
        text=text, where=where, expr=expr, sums=tuple(builder.sums), names=tuple(builder.names)
    )

"""The safe expression parser of derivation files: what it builds, what it refuses, and that
nothing in a file's text ever runs.

Every refusal must be an InputError whose message is one line starting with the file and the
key (``where``); attempts to run code are refused *and* leave no trace (a marker file that the
code would create is not created).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import sympy as sp

from qtoolkit.core.errors import InputError
from qtoolkit.derivations import expressions
from qtoolkit.derivations.expressions import (
    FUNCTIONS, MAX_EXPONENT, MAX_EXPRESSION_CHARS, MAX_NESTING_DEPTH, ParsedExpression, parse_expression
)

WHERE = "robot.toml: model.M[1][2]"
a, b, c, d, x, y = SYMBOLS = sp.symbols("a b c d x y", real=True)
DECLARED = {str(symbol): symbol for symbol in SYMBOLS}
PACKAGE = Path(__file__).resolve().parents[1] / "qtoolkit" / "derivations"


def parse(text: str) -> ParsedExpression:
    return parse_expression(text, DECLARED, where=WHERE)


def refused(text: str) -> str:
    """The one-line message refusing ``text``."""
    with pytest.raises(InputError) as raised:
        parse(text)
    message = str(raised.value)
    assert "\n" not in message and "\r" not in message, message
    assert message.startswith(WHERE + ": "), message
    assert len(message) < 400, message
    return message


# -- what it builds ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "expected"), [
    ("0.083", sp.Rational(83, 1000)),
    ("1e-3", sp.Rational(1, 1000)),
    ("2.5E2", sp.Integer(250)),
    ("1_000.5", sp.Rational(2001, 2)),
    ("0.1", sp.Rational(1, 10)),
    ("3.", sp.Integer(3)),
    (".5", sp.Rational(1, 2)),
    ("0.008333333333333333", sp.Rational(8333333333333333, 10**18)),
    ("7", sp.Integer(7)),
    ("1/3", sp.Rational(1, 3)),
    ("2**-1", sp.Rational(1, 2)),
    ("0.0", sp.Integer(0)),
])
def test_decimal_literals_become_exact_rationals(text: str, expected: sp.Rational) -> None:
    built = parse(text).expr
    assert built == expected
    assert isinstance(built, sp.Rational)


@pytest.mark.parametrize(("text", "expected"), [
    ("a + b*c", a + b * c),
    ("-x**2", -(x**2)),
    ("(-x)**2", x**2),
    ("a/b/c", a / b / c),
    ("a**b**c", a ** (b**c)),
    ("+a - -b", a + b),
    ("2*pi*x", 2 * sp.pi * x),
    ("E**x", sp.exp(x)),
    ("x**0.5", sp.sqrt(x)),
    ("atan2(y, x)", sp.atan2(y, x)),
    ("abs(x)", sp.Abs(x)),
    ("log(x)", sp.log(x)),
])
def test_operators_have_python_precedence(text: str, expected: sp.Expr) -> None:
    assert parse(text).expr == expected


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_every_whitelisted_function_builds_its_sympy_function(name: str) -> None:
    function, arity = FUNCTIONS[name]
    arguments = (x, y)[:arity]
    assert parse(f"{name}({', '.join(map(str, arguments))})").expr == function(*arguments)


def test_a_text_may_span_lines_and_carry_comments() -> None:
    parsed = parse("(a + b)  # the first group\n   * c  # times c")
    assert parsed.expr == (a + b) * c


def test_sums_keep_the_written_order_of_each_chain() -> None:
    assert parse("(a + b - c)/d").sums == ((a, b, -c),)
    # sympy sorts c + b + a as a + b + c; the sums keep what was written
    assert parse("c + b + a").sums == ((c, b, a),)


def test_sums_list_the_outer_chain_first_then_the_inner_ones_in_reading_order() -> None:
    parsed = parse("x*(a + b) - sin(c - d) + (y + 1)**2")
    assert parsed.sums == (
        (x * (a + b), -sp.sin(c - d), (y + 1) ** 2),
        (a, b),
        (c, -d),
        (y, 1),
    )
    assert parsed.expr == x * (a + b) - sp.sin(c - d) + (y + 1) ** 2


def test_a_subtracted_product_has_its_leading_factor_negated() -> None:
    # as the paper's transcription types "- (c1 + c2 + 2 c3 cos x2) x3^2 c3 sin x2"
    parsed = parse("a - (b + c)*d")
    assert parsed.sums[0] == (a, (-(b + c)) * d)
    assert parsed.expr == a + (-b - c) * d
    assert parse("a - b*c").sums[0] == (a, -b * c)


def test_names_are_the_declared_names_used_in_first_appearance_order() -> None:
    parsed = parse("y*sin(x) + x - y + pi")
    assert parsed.names == ("y", "x")
    # kept even where sympy cancels the name
    cancelled = parse("a - a + b")
    assert cancelled.expr == b and cancelled.names == ("a", "b")


def test_the_parsed_expression_keeps_its_text_and_where() -> None:
    parsed = parse("a + 1")
    assert (parsed.text, parsed.where) == ("a + 1", WHERE)


def test_declared_symbols_are_used_as_given() -> None:
    positive = sp.Symbol("m1", positive=True)
    assert parse_expression("sqrt(m1**2)", {"m1": positive}, where=WHERE).expr == positive


# -- what it refuses ------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "phrase"), [
    ("x.real", "attribute access ('.real')"),
    ("().__class__.__bases__", "attribute access"),
    ("x[0]", "subscript"),
    ("(lambda: 0)()", "lambda"),
    ("lambda: 0", "lambda"),
    ("[x for x in (1, 2)]", "comprehension"),
    ("{x for x in (1, 2)}", "comprehension"),
    ("sum(x for x in (1, 2))", "'sum'"),
    ("f'{x}'", "f-string"),
    ("'text'", "a string"),
    ("b'bytes'", "a bytes literal"),
    ("True", "a boolean"),
    ("None", "the constant None"),
    ("...", "the constant Ellipsis"),
    ("1j", "a complex number"),
    ("x < y", "comparison"),
    ("x and y", "boolean operator"),
    ("not x", "'not'"),
    ("~x", "'~'"),
    ("x if y else a", "conditional expression"),
    ("(x, y)", "tuple"),
    ("[x]", "a list"),
    ("{1: 2}", "a dict"),
    ("{x}", "a set"),
    ("(y := 2)", "assignment"),
    ("x // y", "the operator '//'"),
    ("x % y", "'%'"),
    ("x @ y", "'@'"),
    ("x << y", "'<<'"),
    ("x ^ y", "'^'"),
    ("sin(*x)", "starred"),
    ("sin(x=1)", "keyword arguments are not allowed"),
    ("sin(**x)", "keyword arguments are not allowed"),
    ("open('x', 'w')", "a call of 'open'"),
    ("my_function(x)", "a call of 'my_function'"),
    ("__import__('os')", "a call of '__import__'"),
    ("eval('1')", "a call of 'eval'"),
    ("x(1)", "a call of 'x'"),
    ("sin(x)(y)", "the construct Call"),
    ("os", "'os' is not a declared name"),
    ("__builtins__", "'__builtins__' is not a declared name"),
    ("sin", "'sin' is a function"),
    ("sin(x, y)", "sin takes 1 argument, got 2"),
    ("atan2(x)", "atan2 takes 2 arguments, got 1"),
    ("x +", "not a valid expression"),
    ("a b", "not a valid expression"),
    ("x; y", "not a valid expression"),
    ("import os", "not a valid expression"),
    ("", "empty"),
    ("   ", "empty"),
    ("x\x00", "NUL"),
    ("1/0", "division by zero"),
    ("x/(y - y)", "division by zero"),
    ("0**-1", "division by zero"),
    ("log(0)", "not finite"),
    ("atan2(0, 0)", "not finite"),
    ("1e301", "exceeds 1e+300"),
    ("1e999", "not finite"),
    ("1e-301", "below 1e-300"),
    ("1" * 301, "exceeds 1e+300"),
    ("1" * 5000, "not a valid expression"),
    ("1.00000000000000000000000000000000000000000001", "digits"),
])
def test_everything_outside_the_whitelist_is_refused_naming_it(text: str, phrase: str) -> None:
    assert phrase in refused(text)


@pytest.mark.parametrize(("text", "phrase"), [
    ("2**10**10", "exponent 10000000000 exceeds the limit"),
    (f"x**{MAX_EXPONENT + 1}", "exceeds the limit"),
    (f"x**-{MAX_EXPONENT + 1}", "exceeds the limit"),
    ("x**(10**3)", "exceeds the limit"),
    ("(10**64)**64", "a number beyond"),
    ("(2**64)**64", "a number beyond"),
    ("10**64*10**64*10**64*10**64*10**64", "a number beyond"),
    ("x**(1 + sqrt(-1))", "exceeds the limit"),
])
def test_exponents_and_numbers_that_would_grow_without_bound_are_refused(text: str, phrase: str) -> None:
    assert phrase in refused(text)


def test_exponents_up_to_the_limit_are_accepted() -> None:
    assert parse(f"x**{MAX_EXPONENT}").expr == x**MAX_EXPONENT
    assert parse(f"2**{MAX_EXPONENT}").expr == 2**MAX_EXPONENT
    assert parse("x**y").expr == x**y


def test_a_text_longer_than_the_limit_is_refused_before_it_is_parsed() -> None:
    message = refused("x + " * (MAX_EXPRESSION_CHARS // 4) + "x")
    assert f"more than the {MAX_EXPRESSION_CHARS} allowed" in message


def test_a_one_megabyte_expression_is_refused() -> None:
    assert "characters long" in refused("1+" * 500_000 + "1")


@pytest.mark.parametrize("text", [
    "(" * 5000 + "x" + ")" * 5000,
    "-" * 5000 + "x",
    "x" + "**x" * 3000,
    "+".join(["x"] * 6000),
    "sin(" * (MAX_NESTING_DEPTH + 1) + "x" + ")" * (MAX_NESTING_DEPTH + 1),
    "-(" * 150 + "x" + ")" * 150,
])
def test_deep_nesting_is_refused_as_such(text: str) -> None:
    message = refused(text)
    assert "nest" in message or "too complex" in message, message


def test_long_flat_chains_count_as_one_level() -> None:
    terms = [f"{k}*x**{k % 5}" for k in range(1, 400)]
    parsed = parse(" + ".join(terms))
    assert len(parsed.sums[0]) == len(terms)
    assert parse("*".join(["x"] * 300)).expr == x**300  # a long product: the power comes from sympy, not a literal


# -- nothing runs --------------------------------------------------------------------------------------


def _attacks(marker: Path) -> list[str]:
    path = str(marker)
    return [
        f"__import__('os').system('touch {path}')",
        f"open('{path}', 'w').write('x')",
        "().__class__.__bases__[0].__subclasses__()",
        f"(lambda: __import__('os').system('touch {path}'))()",
        f"[__import__('os').system('touch {path}') for _ in (1,)]",
        f"f\"{{__import__('os').system('touch {path}')}}\"",
        f"exec(\"open('{path}', 'w')\")",
        f"eval(\"open('{path}', 'w')\")",
        f"sin(x=__import__('os').system('touch {path}'))",
        f"x[__import__('os').system('touch {path}')]",
        f"x.__class__.__init__.__globals__['os'].system('touch {path}')",
        "getattr(x, '__class__')",
        f"(y := __import__('os')).system('touch {path}')",
        f"x if __import__('os').system('touch {path}') else y",
        f"sin(*[__import__('os').system('touch {path}')])",
        f"compile('1', '{path}', 'eval')",
    ]


@pytest.mark.parametrize("index", range(len(_attacks(Path("marker")))))
def test_attempts_to_run_code_are_refused_and_nothing_runs(tmp_path: Path, index: int) -> None:
    marker = tmp_path / "marker"
    refused(_attacks(marker)[index])
    assert not marker.exists()


def test_the_parser_never_evaluates_text() -> None:
    """No module of the stage names eval, exec, compile, sympify, parse_expr or lambdify."""
    forbidden = {"eval", "exec", "compile", "sympify", "parse_expr", "lambdify", "__import__", "S"}
    found = []
    for path in sorted(PACKAGE.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            name = node.id if isinstance(node, ast.Name) else node.attr if isinstance(node, ast.Attribute) else None
            if name in forbidden:
                found.append(f"{path.name}:{node.lineno}: {name}")
    assert not found


def test_every_limit_is_a_named_constant() -> None:
    for name in ("MAX_EXPRESSION_CHARS", "MAX_NESTING_DEPTH", "MAX_EXPONENT", "MAX_LITERAL_MAGNITUDE",
                 "MAX_NUMBER_BITS"):
        assert name in expressions.__all__

"""How the checks write a sympy expression in their results: ζ as ζ(angle), one-line strings, LaTeX.

The transcriptions write ζ as :class:`qtoolkit.core.notation.Zeta` (z, c1, c2, c3), whose extra
arguments carry its derivative; a reader expects ζ(z). Both forms of a result (the JSON strings and
the ``*_latex`` fields) are made here.
"""

from __future__ import annotations

import re

import sympy as sp

from qtoolkit.core.notation import Zeta

__all__ = [
    "LENGTH_LETTER", "display_latex", "display_markup", "display_string", "for_reading", "formula_markup",
    "long_formulas", "mathtext_safe", "parse_formula", "readable", "report_latex", "symbol_markup",
]

_ZETA_DISPLAY = sp.Function("zeta")


def _with_zeta_shown(expression: object) -> object:
    """Zeta(z, c1, c2, c3) → zeta(z), in an expression, a matrix or a tuple of them."""
    if isinstance(expression, tuple):
        return tuple(_with_zeta_shown(item) for item in expression)
    if isinstance(expression, (sp.Basic, sp.MatrixBase)):
        return expression.replace(
            lambda node: isinstance(node, Zeta), lambda node: _ZETA_DISPLAY(node.args[0])
        )
    return expression


def display_string(expression: object) -> str:
    """A one-line sympy string with ζ written zeta(·)."""
    shown = _with_zeta_shown(expression)
    if isinstance(shown, sp.MatrixBase):
        return sp.sstr(shown.tolist())
    return sp.sstr(shown)


def display_latex(expression: object) -> str:
    """LaTeX with ζ written \\zeta(·); tuples of (numerator, denominator) become a chain of ratios."""
    shown = _with_zeta_shown(expression)
    if isinstance(shown, tuple) and all(isinstance(item, tuple) and len(item) == 2 for item in shown):
        return " = ".join(
            rf"\frac{{{sp.latex(numerator)}}}{{{sp.latex(denominator)}}}" for numerator, denominator in shown
        )
    if isinstance(shown, tuple):
        return r",\quad ".join(sp.latex(item) for item in shown)
    return sp.latex(shown)


# -- for reading: LaTeX for the report's formulas, and prose with its mathematics typeset ---------------

#: Lengths are written ℓ (the paper's l), so that ℓ1, ℓ2 cannot be mistaken for the inertias I1, I2.
LENGTH_LETTER = "ℓ"
#: Names written as Greek letters (or other symbols) wherever they appear as words.
_GREEK = {
    "pi": "π", "zeta": "ζ", "gamma": "γ", "Delta": "Δ", "delta": "δ", "phi": "φ", "Phi": "Φ", "psi": "ψ",
    "theta": "θ", "lambda": "λ", "sigma": "σ", "omega": "ω", "tau": "τ", "mu": "μ",
}
_GREEK_LATEX = {name: "\\" + name for name in _GREEK}
#: Functions whose argument, when it is a single symbol or number, is written without parentheses.
_PLAIN_ARGUMENT_FUNCTIONS = {"sin", "cos", "tan", "sinh", "cosh", "tanh", "exp", "log"}
_FUNCTION_NAMES = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "sqrt", "exp",
                   "log", "Abs", "abs", "sign", "zeta", "Zeta", "re", "im"}
_FUNCTION_SHOWN = {"atan": "arctan", "asin": "arcsin", "acos": "arccos", "zeta": "ζ", "Zeta": "ζ", "abs": "|·|"}
_SUPERSCRIPTS = str.maketrans("0123456789-−+", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻⁻⁺")
#: A symbol's name: one letter (maybe with a dot or hat), its index digits and an optional letter
#: (x1, ż4, y3d), or a length ``lc1``.
_INDEXED = re.compile(r"(?<![A-Za-z_\u0300-\u036f])(lc|[^\W\d_][\u0300-\u036f]?)(\d+)([a-z]?)"
                      r"(?![A-Za-z0-9_\u0300-\u036f])")
#: A subscript written with an underscore: f_z4, ĝ_z,1, l_p (one letter before it, an index after).
_UNDERSCORED = re.compile(r"(?<![\w\u0300-\u036f])([^\W\d_][\u0300-\u036f]?)_([A-Za-z0-9]+(?:,\d+)?)"
                          r"(?![\w\u0300-\u036f])")
_GREEK_WORD = re.compile(r"(?<![\w\u0300-\u036f])(" + "|".join(sorted(_GREEK, key=len, reverse=True))
                         + r")(\d*)(?![A-Za-z_\u0300-\u036f])")
_EQUATION_ID = re.compile(r"(?<![\w.])eq(\d+)(?![\w])")
_NAME = re.compile(r"[^\W\d][\w\u0300-\u036f]*(?:,\d+)?")
#: The tokens of a formula in code form: numbers, names (ĝ_z,1 whole), operators, parentheses, spaces.
_TOKEN = re.compile(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?|[^\W\d][\w\u0300-\u036f]*_[A-Za-z0-9]+,\d+"
                    r"|[^\W\d][\w\u0300-\u036f]*|\*\*|[-−+*/()]|\s+|.", re.DOTALL)


def _is_math_name(name: str) -> bool:
    return bool(_INDEXED.fullmatch(name) or _UNDERSCORED.fullmatch(name) or name in _GREEK
                or name in _FUNCTION_NAMES or name in {"g", "u", "E"})


def symbol_markup(name: str) -> str:
    """One symbol's name for reading: ``x1`` → x<sub>1</sub>, ``lc2`` → ℓ<sub>c2</sub>, ``Delta1`` → Δ<sub>1</sub>."""
    indexed = _INDEXED.fullmatch(name)
    if indexed:
        base, digits, suffix = indexed.groups()
        base = {"lc": LENGTH_LETTER + "<sub>c", "l": LENGTH_LETTER}.get(base, base)
        return (f"{base}{digits}{suffix}</sub>" if base.endswith("<sub>c")
                else f"{base}<sub>{digits}{suffix}</sub>")
    underscored = _UNDERSCORED.fullmatch(name)
    if underscored:
        base, index = underscored.groups()
        return f"{LENGTH_LETTER if base == 'l' else base}<sub>{index}</sub>"
    greek = re.fullmatch(r"([A-Za-z]+)(\d*)", name)
    if greek and greek.group(1) in _GREEK:
        letter, digits = _GREEK[greek.group(1)], greek.group(2)
        return f"{letter}<sub>{digits}</sub>" if digits else letter
    return name


def _superscript(markup: str) -> str:
    plain = re.sub(r"<[^>]*>", "", markup)
    if plain == markup and re.fullmatch(r"[-−+]?\d+", plain):
        return plain.translate(_SUPERSCRIPTS)
    return f"<super>{markup}</super>"


def _group_end(tokens: list[str], start: int) -> int:
    """Index just past the parenthesis group that opens at ``tokens[start]``."""
    depth = 0
    for index in range(start, len(tokens)):
        depth += {"(": 1, ")": -1}.get(tokens[index], 0)
        if depth == 0:
            return index + 1
    return len(tokens)


def _atom_end(tokens: list[str], start: int) -> int:
    """Index just past the atom (a name, number, call or parenthesis group) at ``tokens[start]``."""
    index = start
    while index < len(tokens) and tokens[index].isspace():
        index += 1
    if index < len(tokens) and tokens[index] in "-−":
        index += 1
    if index >= len(tokens):
        return index
    if tokens[index] == "(":
        return _group_end(tokens, index)
    if index + 1 < len(tokens) and tokens[index + 1] == "(":
        return _group_end(tokens, index + 1)
    return index + 1


def _is_single_atom(tokens: list[str]) -> bool:
    meaningful = [token for token in tokens if not token.isspace()]
    return len(meaningful) == 1 and meaningful[0] not in "()*/+-−"


def _markup_tokens(tokens: list[str]) -> str:
    out: list[str] = []
    index = 0
    while index < len(tokens):
        token = tokens[index]
        if token == "**":
            end = _atom_end(tokens, index + 1)
            exponent = [t for t in tokens[index + 1:end] if not t.isspace()]
            if exponent and exponent[0] == "(" and _group_end(exponent, 0) == len(exponent):
                exponent = exponent[1:-1]
            out.append(_superscript(_markup_tokens(exponent)))
            index = end
            continue
        if token == "*":
            out.append(" ")
        elif token == "-":
            out.append("−")
        elif _NAME.fullmatch(token) and index + 1 < len(tokens) and tokens[index + 1] == "(" \
                and token in _FUNCTION_NAMES:
            end = _group_end(tokens, index + 1)
            inner_tokens = tokens[index + 2:end - 1]
            inner = _markup_tokens(inner_tokens)
            name = _FUNCTION_SHOWN.get(token, token)
            if token in ("Abs", "abs"):
                out.append(f"|{inner}|")
            elif token == "sqrt":
                out.append("√" + (inner if _is_single_atom(inner_tokens) else f"({inner})"))
            elif token in _PLAIN_ARGUMENT_FUNCTIONS and _is_single_atom(inner_tokens):
                out.append(f"{name} {inner}")
            else:
                out.append(f"{name}({inner})")
            index = end
            continue
        elif _NAME.fullmatch(token):
            out.append(symbol_markup(token))
        else:
            out.append(token)
        index += 1
    return re.sub(r" {2,}", " ", "".join(out))


def _math_spans(text: str) -> list[tuple[int, int]]:
    """(start, end) of every formula written in code form (with ``*``, ``**``, ``/`` or a call) in prose."""
    tokens = [(match.start(), match.group(0)) for match in _TOKEN.finditer(text)]

    def kind(position: int) -> str:
        token = tokens[position][1]
        if token.isspace():
            return "space"
        if token in ("**", "*", "/", "+", "-", "−", "(", ")"):
            return token
        if re.fullmatch(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?", token):
            return "number"
        if _is_math_name(token):
            return "name"
        if re.fullmatch(r"[A-Za-z]", token):
            return "letter"
        return "other"

    kinds = [kind(position) for position in range(len(tokens))]
    spans = []
    position = 0
    while position < len(tokens):
        if kinds[position] not in ("name", "number", "(", "-", "−", "letter"):
            position += 1
            continue
        end = position
        while end < len(tokens) and kinds[end] not in ("other",):
            if kinds[end] == "letter":
                # A lone letter belongs to a formula only next to an operator (c2*g, g/2).
                neighbours = [kinds[i] for i in (end - 1, end + 1) if 0 <= i < len(tokens)]
                if not any(k in ("*", "**", "/") for k in neighbours):
                    break
            end += 1
        # Trim spaces and unmatched parentheses at both ends.
        while end > position and (kinds[end - 1] in ("space", "+", "-", "−", "*", "/", "**")):
            end -= 1
        chunk = [tokens[i][1] for i in range(position, end)]
        while chunk and chunk.count(")") > chunk.count("(") and chunk[-1] == ")":
            chunk.pop()
            end -= 1
        while chunk and chunk.count("(") > chunk.count(")") and chunk[0] == "(":
            chunk.pop(0)
            position += 1
        formula = "".join(chunk)
        is_formula = ("*" in formula or "/" in formula
                      or re.search(r"\b(" + "|".join(_FUNCTION_NAMES) + r")\(", formula) is not None)
        if chunk and is_formula and chunk.count("(") == chunk.count(")"):
            spans.append((tokens[position][0], tokens[end - 1][0] + len(tokens[end - 1][1])))
            position = end
        else:
            position += 1
    return spans


def display_markup(expression: object) -> str:
    """A sympy expression as inline reading markup: x<sub>1</sub>, c<sub>3</sub> cos x<sub>2</sub>, ℓ<sub>c2</sub>²."""
    return formula_markup(display_string(expression))


def formula_markup(formula: str) -> str:
    """A formula in sympy's code form (``lc2**2*(m1 - m2)``) as inline reading markup."""
    tokens = [match.group(0) for match in _TOKEN.finditer(formula)]
    return _markup_tokens(tokens)


def readable(text: str) -> str:
    """Prose from the checks with its mathematics typeset for reading (reportlab mini-markup).

    Formulas in code form (``-2*zeta(x2) + pi/2``) become inline mathematics (−2 ζ(x<sub>2</sub>)
    + π/2), indexed symbols get their subscripts (x1 → x<sub>1</sub>, lc2 → ℓ<sub>c2</sub>, f_z4 →
    f<sub>z4</sub>), Greek names their letters (Delta1 → Δ<sub>1</sub>, pi → π), an equation's id
    its number (eq9 → eq. (9)) and a minus sign between terms its sign (−). Markup already in the
    text (<b>, <sub>) is kept. Words are left alone.
    """
    pieces = re.split(r"(<[^<>]*>)", text)
    out = []
    for piece in pieces:
        if piece.startswith("<") and piece.endswith(">"):
            out.append(piece)
            continue
        out.append(_readable_prose(piece))
    return "".join(out)


def _readable_prose(text: str) -> str:
    text = _EQUATION_ID.sub(lambda match: f"eq. ({match.group(1)})", text)
    result, last = [], 0
    for start, end in _math_spans(text):
        result.append(_symbols_in_prose(text[last:start]))
        result.append(formula_markup(text[start:end]))
        last = end
    result.append(_symbols_in_prose(text[last:]))
    return "".join(result)


_BRACED = re.compile(r"(?<![\w\u0300-\u036f])([^\W\d_][\u0300-\u036f]?)_\{([^{}<>]*)\}")


def _is_exponent(text: str, match: re.Match) -> bool:
    """Whether a match like ``e3`` is the exponent of a number (``1e3``), not a symbol."""
    return match.group(1) in ("e", "E") and match.start() > 0 and text[match.start() - 1].isdigit()


def _symbols_in_prose(text: str) -> str:
    text = _BRACED.sub(lambda match: f"{match.group(1)}<sub>{match.group(2)}</sub>", text)
    text = re.sub(r"(?:(?<=[\s(\[=,;])|^)-(?=[\d\w(π])|(?<=\s)-(?=\s)", "−", text)
    text = _INDEXED.sub(lambda match: match.group(0) if _is_exponent(text, match) else symbol_markup(match.group(0)),
                        text)
    text = _UNDERSCORED.sub(lambda match: symbol_markup(match.group(0)), text)
    text = _GREEK_WORD.sub(lambda match: symbol_markup(match.group(0)), text)
    return text


def report_latex(expression: object) -> str:
    """LaTeX of a sympy expression for the report's formulas (matplotlib mathtext): ζ shown as
    ζ(·), lengths as ℓ, and without the constructs mathtext cannot parse (``\\left(``, ``\\operatorname``)."""
    shown = _with_zeta_shown(expression)
    names = {}
    if isinstance(shown, (sp.Basic, sp.MatrixBase)):
        for symbol in shown.free_symbols:
            match = re.fullmatch(r"(lc|l)(\d+)", symbol.name)
            if match:
                names[symbol] = r"\ell_{" + ("c" if match.group(1) == "lc" else "") + match.group(2) + "}"
    return mathtext_safe(sp.latex(shown, symbol_names=names))


def mathtext_safe(latex: str) -> str:
    """Rewrite sympy LaTeX that matplotlib's mathtext cannot parse."""
    replacements = {
        r"\operatorname{atan}": r"\arctan", r"\operatorname{atan_{2}}": r"\mathrm{atan2}",
        r"\operatorname{Zeta}": r"\zeta", r"\operatorname{sign}": r"\mathrm{sign}",
        r"\left(": "(", r"\right)": ")", r"\left[": "[", r"\right]": "]", r"\left|": "|", r"\right|": "|",
        r"\left\{": r"\{", r"\right\}": r"\}", r"\left\lbrace": r"\{", r"\right\rbrace": r"\}",
    }
    for old, new in replacements.items():
        latex = latex.replace(old, new)
    return latex


def for_reading(expression: sp.Expr, variables=None) -> sp.Expr:
    """The shortest of a few equal forms of ``expression`` (as it is, factored, and collected in its
    state-like symbols x…, y…, z… with factored coefficients): what a reader parses fastest.

    Printed equations are shown as printed; this is for the toolkit's own forms (corrections,
    derived coordinates, premises).
    """
    if not isinstance(expression, sp.Expr) or expression.is_number:
        return expression
    if variables is None:
        variables = sorted((symbol for symbol in expression.free_symbols if re.fullmatch(r"[xyz]\d+", symbol.name)),
                           key=lambda symbol: symbol.name)
    candidates = [expression, sp.factor(expression)]
    if variables:
        expanded = sp.expand(expression)
        collected = sp.collect(expanded, variables, evaluate=False)
        if all(key == 1 or key in variables or (key.is_Pow and key.base in variables) or key.is_Mul
               for key in collected):
            candidates.append(sp.Add(*(sp.factor(coefficient) * key for key, coefficient in collected.items())))
    return min(candidates, key=lambda candidate: (sp.count_ops(candidate), len(sp.sstr(candidate))))


def long_formulas(text: str, limit: int) -> list[tuple[int, int, sp.Expr]]:
    """(start, end, expression) of every formula in code form longer than ``limit`` characters in
    ``text`` that reads as an expression (parsed by the derivation files' whitelisted parser, never
    evaluated), so that a report can display it as a formula instead of inline."""
    found = []
    for start, end in _math_spans(text):
        formula = text[start:end]
        if len(formula) <= limit:
            continue
        expression = parse_formula(formula)
        if expression is not None:
            found.append((start, end, expression))
    return found


def parse_formula(formula: str) -> sp.Expr | None:
    """A formula in sympy's code form (a check's one-line string) back as a sympy expression, every
    name a plain symbol; parsed by the derivation files' whitelisted parser (nothing is evaluated).
    None when it is not one expression of that parser's language."""
    from qtoolkit.core.errors import InputError
    from qtoolkit.derivations.expressions import CONSTANTS, FUNCTIONS, parse_expression

    names = {token for token in re.findall(r"[^\W\d]\w*", formula) if token not in FUNCTIONS and token not in CONSTANTS}
    try:
        parsed = parse_expression(formula.replace("−", "-"), {name: sp.Symbol(name) for name in names},
                                  where="report formula")
    except InputError:
        return None
    return parsed.expr

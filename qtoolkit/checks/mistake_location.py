"""Where a derivation's mistake is: the smallest edit of one expression that makes it agree.

An entry of a derivation that disagrees with the engines is wrong itself, or uses a definition
that is wrong. :func:`candidate_edits` lists the small edits of one expression that a
transcription or a derivation typically needs — every one is then *tried numerically*, never
assumed: the edited expression is evaluated at the sample states (by
:class:`qtoolkit.model.tree_values.TreeEvaluator`, which recomputes only what the edit changed)
and the edit is a finding only when everything that disagreed because of it now agrees and
nothing that agreed breaks.

The edits, in the order they are preferred when several would do (the first is reported):

1. ``flip_sign`` — one additive term with the opposite sign;
2. ``multiply`` / ``divide`` — one additive term times or over one parameter (a missing or extra
   factor such as g);
3. ``replace_symbol`` — one symbol replaced by another of its kind (parameters by parameters,
   definitions by definitions, coordinates by coordinates, rates by rates), in the whole
   expression or in one term;
4. ``drop_term`` — one additive term removed;
5. ``add_term`` — one declared symbol (a parameter or a definition) added or subtracted: a
   missing term that the file names (a dropped θ2 or c2);
6. ``remove_factor`` — one factor of a term removed;
7. ``scale`` — one term times 2 or 1/2.

"Additive terms" are the arguments of every sum in the expression tree, and the whole
expression itself (so that a product, or the whole right-hand side, can be edited too). A
missing term of the truth is found by :mod:`qtoolkit.checks.derivation_check` from the symbolic
reference instead, when it is not a single declared symbol.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import sympy as sp

__all__ = ["EDIT_PREFERENCE", "MAX_CANDIDATES", "Edit", "candidate_edits"]

#: Edit kinds, most preferred first (see the module docstring).
EDIT_PREFERENCE = ("flip_sign", "multiply", "divide", "replace_symbol", "drop_term", "add_term", "remove_factor", "scale")
#: At most this many candidates per expression are generated (an expression with hundreds of
#: terms would otherwise make the search quadratic); the count is reported when it is reached.
MAX_CANDIDATES = 5000


@dataclass(frozen=True)
class Edit:
    """One candidate edit: its kind, a sentence saying it, what it names, and the edited expression."""

    kind: str
    description: str
    located: str
    expression: sp.Expr


def _term_sites(expression: sp.Expr) -> list[tuple[sp.Expr, sp.Expr]]:
    """(sum node, term) for every additive term of every sum, and (expression, expression)."""
    sites: list[tuple[sp.Expr, sp.Expr]] = [(expression, expression)]
    seen = set()
    for node in sp.preorder_traversal(expression):
        if node.is_Add and node not in seen:
            seen.add(node)
            sites.extend((node, term) for term in node.args)
    return sites


def _replace_term(expression: sp.Expr, node: sp.Expr, term: sp.Expr, new_term: sp.Expr) -> sp.Expr:
    if node is expression and term is expression:
        return new_term
    replaced = node.func(*[new_term if argument == term else argument for argument in node.args])
    return expression.xreplace({node: replaced})


def _factors(term: sp.Expr) -> list[sp.Expr]:
    return [factor for factor in term.args if not factor.is_Number] if term.is_Mul else []


def candidate_edits(
    expression: sp.Expr, *, parameters: tuple[sp.Symbol, ...], categories: tuple[tuple[sp.Symbol, ...], ...],
    additions: tuple[sp.Symbol, ...] = (),
) -> Iterator[Edit]:
    """Every edit of :data:`EDIT_PREFERENCE` of ``expression``, in preference order.

    ``parameters`` are the factors tried by ``multiply``/``divide``; ``categories`` group the
    symbols that ``replace_symbol`` may exchange (a symbol is only replaced by another of its
    group); ``additions`` are the symbols ``add_term`` tries. Edits that give the same expression as an earlier one are skipped, so the first
    (preferred) description of a change is the one reported. At most :data:`MAX_CANDIDATES`
    edits are produced.
    """
    sites = _term_sites(expression)
    count = 0

    def whole(term: sp.Expr) -> str:
        return "the whole expression" if term is expression else f"the term {term}"

    def generate() -> Iterator[Edit]:
        for node, term in sites:
            yield Edit("flip_sign", f"flip the sign of {whole(term)}", whole(term),
                       _replace_term(expression, node, term, -term))
        for kind in ("multiply", "divide"):
            for node, term in sites:
                for parameter in parameters:
                    new = term * parameter if kind == "multiply" else term / parameter
                    verb = "multiply" if kind == "multiply" else "divide"
                    preposition = "by"
                    yield Edit(kind, f"{verb} {whole(term)} {preposition} {parameter}", whole(term),
                               _replace_term(expression, node, term, new))
        symbols = expression.free_symbols
        for group in categories:
            for old in (symbol for symbol in group if symbol in symbols):
                for new in (symbol for symbol in group if symbol != old):
                    yield Edit("replace_symbol", f"replace {old} by {new}", f"the symbol {old}",
                               expression.xreplace({old: new}))
                    for node, term in sites[1:]:
                        if old in term.free_symbols and term != expression:
                            yield Edit("replace_symbol", f"replace {old} by {new} in the term {term}",
                                       f"the symbol {old} in the term {term}",
                                       _replace_term(expression, node, term, term.xreplace({old: new})))
        for node, term in sites[1:]:
            yield Edit("drop_term", f"remove the term {term}", f"the term {term}",
                       _replace_term(expression, node, term, sp.Integer(0)))
        for symbol in additions:
            for sign, verb in ((1, "add"), (-1, "subtract")):
                yield Edit("add_term", f"{verb} the missing term {symbol}", f"a missing term {symbol}",
                           expression + sign * symbol)
        for node, term in sites:
            for factor in _factors(term):
                yield Edit("remove_factor", f"remove the factor {factor} from {whole(term)}", whole(term),
                           _replace_term(expression, node, term, term / factor))
        for node, term in sites:
            for factor, label in ((sp.Integer(2), "2"), (sp.Rational(1, 2), "1/2")):
                yield Edit("scale", f"multiply {whole(term)} by {label}", whole(term),
                           _replace_term(expression, node, term, term * factor))

    seen = {expression}
    for edit in generate():
        if edit.expression in seen:
            continue
        seen.add(edit.expression)
        yield edit
        count += 1
        if count >= MAX_CANDIDATES:
            return

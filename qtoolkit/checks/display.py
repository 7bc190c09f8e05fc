"""How the checks write a sympy expression in their results: ζ as ζ(angle), one-line strings, LaTeX.

The transcriptions write ζ as :class:`qtoolkit.core.notation.Zeta` (z, c1, c2, c3), whose extra
arguments carry its derivative; a reader expects ζ(z). Both forms of a result (the JSON strings and
the ``*_latex`` fields) are made here.
"""

from __future__ import annotations

import sympy as sp

from qtoolkit.core.notation import Zeta

__all__ = ["display_latex", "display_string"]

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

"""Section II, "Acrobot dynamics", as printed: c1–c5, γ, f3, f4, g3, g4, the equilibria.

The equations are typed in once, term by term in the order printed, in the bundled derivation
file ``qtoolkit/derivations/bundled/quotient_paper_section2.toml`` (which ``qtoolkit check``
reads too); this module reads that file and offers its expressions in the symbols of
:mod:`qtoolkit.core.notation` (x1…x4, c1…c5, g, and m1, m2, l1, lc1, lc2, I1, I2 for the
constants). The numerators of f3 and f4 are also kept as lists of their printed additive terms
(the file's written order), so that a cross-check can say which printed term is off. The
equilibria and the feedback-linearizability statement are claims, kept here.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from qtoolkit.core.notation import I1, I2, c1, c2, c3, c4, c5, g, l1, lc1, lc2, m1, m2, x1, x2, x3, x4
from qtoolkit.core import notation
from qtoolkit.core.params import AcrobotParams, LumpedConstants
from qtoolkit.derivations.document import Entry, load_bundled_derivation

__all__ = [
    "DERIVATION_FILE", "SOURCE", "LUMPED_CONSTANTS_AS_PRINTED", "GAMMA_AS_PRINTED", "F3_NUMERATOR_TERMS_AS_PRINTED",
    "F4_NUMERATOR_TERMS_AS_PRINTED", "F3_AS_PRINTED", "F4_AS_PRINTED", "G3_AS_PRINTED", "G4_AS_PRINTED",
    "F_AS_PRINTED", "G_AS_PRINTED", "EQUILIBRIA_AS_PRINTED", "NOT_FEEDBACK_LINEARIZABLE_CLAIM",
    "TERMS_AS_PRINTED", "TERM_ARGUMENTS", "lumped_constants_as_printed"
]

SOURCE = "Section II, equation (1) and the constants below it"

#: The transcription itself: the bundled derivation file, the one place the printed Section II
#: is typed in (``qtoolkit check`` reads the same file).
DERIVATION_FILE = "quotient_paper_section2"
_DERIVATION = load_bundled_derivation(DERIVATION_FILE)
#: The file's symbols renamed to :mod:`qtoolkit.core.notation`'s, by name (a renaming, not an edit).
_RENAME = {
    symbol: getattr(notation, name)
    for name, symbol in {**_DERIVATION.parameter_symbols, **_DERIVATION.definition_symbols,
                         **{str(s): s for s in (*_DERIVATION.q, *_DERIVATION.v, _DERIVATION.u)}}.items()
    if hasattr(notation, name)
}


def _renamed(expression: sp.Expr) -> sp.Expr:
    return sp.sympify(expression).xreplace(_RENAME)


def _printed_entry(group: str, row: int) -> "Entry":
    return _DERIVATION.groups[group][row]


#: c1–c5 as printed below equation (1). Note the printed c2 = m1 lc2² + I2.
LUMPED_CONSTANTS_AS_PRINTED: dict[sp.Symbol, sp.Expr] = {
    constant: _renamed(_DERIVATION.definitions[str(constant)].expr) for constant in (c1, c2, c3, c4, c5)
}

#: γ(x2) = c1 c2 − c3² cos² x2, as printed.
GAMMA_AS_PRINTED: sp.Expr = _renamed(_DERIVATION.definitions["gamma"].expr)
_GAMMA = {_RENAME.get(_DERIVATION.definition_symbols["gamma"], _DERIVATION.definition_symbols["gamma"]): GAMMA_AS_PRINTED}

#: The printed numerator of f3, term by term: {c2 c3 (x3+x4)² sin x2 + c2 c4 sin x1
#: + c3² x3² cos x2 sin x2 − c3 c5 g sin(x1+x2) cos x2}.
F3_NUMERATOR_TERMS_AS_PRINTED: tuple[sp.Expr, ...] = tuple(_renamed(term) for term in _printed_entry("f", 2).expression.sums[0])

#: The printed numerator of f4, term by term.
F4_NUMERATOR_TERMS_AS_PRINTED: tuple[sp.Expr, ...] = tuple(_renamed(term) for term in _printed_entry("f", 3).expression.sums[0])

#: f3 = {…}/γ(x2), as printed.
F3_AS_PRINTED: sp.Expr = _renamed(_printed_entry("f", 2).expression.expr).xreplace(_GAMMA)
#: f4 = {…}/γ(x2), as printed.
F4_AS_PRINTED: sp.Expr = _renamed(_printed_entry("f", 3).expression.expr).xreplace(_GAMMA)
#: g3 = −(c2 + c3 cos x2)/γ(x2), as printed.
G3_AS_PRINTED: sp.Expr = _renamed(_printed_entry("g", 2).expression.expr).xreplace(_GAMMA)
#: g4 = (c1 + c2 + 2 c3 cos x2)/γ(x2), as printed.
G4_AS_PRINTED: sp.Expr = _renamed(_printed_entry("g", 3).expression.expr).xreplace(_GAMMA)

#: The printed vector fields of equation (1): f = (x3, x4, f3, f4), g = (0, 0, g3, g4).
F_AS_PRINTED = sp.Matrix([x3, x4, F3_AS_PRINTED, F4_AS_PRINTED])
G_AS_PRINTED = sp.Matrix([0, 0, G3_AS_PRINTED, G4_AS_PRINTED])

#: Printed: "four equilibrium points corresponding to u = 0, of which three are unstable,
#: (0, 0, 0, 0), (0, π, 0, 0) and (π, π, 0, 0), and one is stable, (π, 0, 0, 0)".
EQUILIBRIA_AS_PRINTED: dict[tuple[float, float, float, float], str] = {
    (0.0, 0.0, 0.0, 0.0): "unstable",
    (0.0, np.pi, 0.0, 0.0): "unstable",
    (np.pi, np.pi, 0.0, 0.0): "unstable",
    (np.pi, 0.0, 0.0, 0.0): "stable",
}

#: Printed: "The system is not feedback linearizable [2] since the distribution
#: Δ = span{g, [f, g], [f, [f, g]]} is not involutive [9]."
NOT_FEEDBACK_LINEARIZABLE_CLAIM = (
    "not feedback linearizable since Δ = span{g, [f, g], [f, [f, g]]} is not involutive"
)

#: The printed terms of Section II by name, for tables.
TERMS_AS_PRINTED: dict[str, sp.Expr] = {
    "gamma": GAMMA_AS_PRINTED, "f3": F3_AS_PRINTED, "f4": F4_AS_PRINTED,
    "g3": G3_AS_PRINTED, "g4": G4_AS_PRINTED,
}

#: The arguments the printed terms are functions of, in the order a compiled term takes them.
TERM_ARGUMENTS = (x1, x2, x3, x4, c1, c2, c3, c4, c5, g)


def lumped_constants_as_printed(params: AcrobotParams) -> LumpedConstants:
    """c1–c5 evaluated with the printed formulas (Section II)."""
    values = {symbol: getattr(params, str(symbol)) for symbol in (m1, m2, l1, lc1, lc2, I1, I2)}
    return LumpedConstants(
        *(float(LUMPED_CONSTANTS_AS_PRINTED[symbol].subs(values)) for symbol in (c1, c2, c3, c4, c5))
    )

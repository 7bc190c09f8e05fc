"""The paper's statements about the distributions Δ_k and feedback linearizability, as printed.

Sections II, III-A and V say which of Δ = span{g, [f, g]} and Δ = span{g, [f, g], [f, [f, g]]}
are involutive for the acrobot, the pendubot and "the inverted pendulum", and that the acrobot
is not feedback linearizable. Each statement is one :class:`PaperClaim`: the quote, where it is
printed, and the value it asserts; :mod:`qtoolkit.lie.involutivity` computes the verdicts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from qtoolkit.paper.section2 import NOT_FEEDBACK_LINEARIZABLE_CLAIM

__all__ = ["PAPER_CLAIMS", "SECTION_V_NOT_INVOLUTIVE", "PaperClaim"]


@dataclass(frozen=True)
class PaperClaim:
    """A claim of the paper about a distribution (``property`` "involutive", Δ_k) or about
    feedback linearizability (``distribution`` None), with the value the paper asserts.

    ``premise`` is the reading under which the toolkit checks it, where the paper leaves one open.
    """

    id: str
    system: str
    where: str
    quote: str
    property: Literal["involutive", "feedback_linearizable"]
    distribution: int | None
    expected: bool
    premise: str = ""


#: Section V's one sentence about both the pendubot and the inverted pendulum (two claims).
SECTION_V_NOT_INVOLUTIVE = (
    "The pendubot and the inverted pendulum are more difficult to deal with since the "
    "distribution Δ = span{g, [f, g]} is not involutive at the first step already."
)

#: The paper's claims, quoted. "The inverted pendulum" of Section V is read as the cart-pole.
PAPER_CLAIMS: tuple[PaperClaim, ...] = (
    PaperClaim(
        id="acrobot_delta1_involutive", system="acrobot", where="Section III-A, after (7)",
        quote="the diffeomorphism has eliminated the quadratic terms in f_z(z), which was possible "
        "because the distribution Δ = span{g, [f, g]} is involutive",
        property="involutive", distribution=1, expected=True,
    ),
    PaperClaim(
        id="acrobot_delta2_not_involutive", system="acrobot", where="Section II",
        quote="the distribution Δ = span{g, [f, g], [f, [f, g]]} is not involutive",
        property="involutive", distribution=2, expected=False,
    ),
    PaperClaim(
        id="acrobot_not_feedback_linearizable", system="acrobot", where="Section II",
        quote=f"The system is {NOT_FEEDBACK_LINEARIZABLE_CLAIM}",
        property="feedback_linearizable", distribution=None, expected=False,
    ),
    PaperClaim(
        id="pendubot_delta1_not_involutive", system="pendubot", where="Section V",
        quote=SECTION_V_NOT_INVOLUTIVE, property="involutive", distribution=1, expected=False,
        premise="the pendubot with the Table I links (lc = l/2), shoulder actuated",
    ),
    PaperClaim(
        id="cartpole_delta1_not_involutive", system="cartpole", where="Section V",
        quote=SECTION_V_NOT_INVOLUTIVE, property="involutive", distribution=1, expected=False,
        premise="'the inverted pendulum' read as the cart-pole (force on the cart, pole unactuated)",
    ),
)

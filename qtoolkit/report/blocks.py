"""The report's content, independent of how it is typeset.

A section builds a list of blocks and a list of :class:`Claim`; :mod:`qtoolkit.report.render`
turns blocks into PDF pages. Keeping the two apart lets tests inspect content without a PDF and
keeps reportlab out of the sections.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Union

from qtoolkit.core.verdicts import ClaimCheck

__all__ = [
    "CLAIM_ORIGINS", "Anchor", "advance_numbering", "Block", "Claim", "Figure", "Finding", "Heading", "Math", "PageBreak", "SectionOutput",
    "Table", "Text"
]

#: Whose claim a report claim is: the paper's (printed or stated in it), or the toolkit's own check
#: of something the paper does not claim (a cross-check, a study's finding).
CLAIM_ORIGINS = ("paper", "toolkit")


@dataclass(frozen=True)
class Heading:
    """A heading; level 1 opens a section (and a table-of-contents line). Numbered (1, 1.1, …)
    unless ``numbered`` is false (the findings page). ``text`` may use the same inline markup as
    :class:`Text` (subscripts of symbols: x<sub>1</sub>); the PDF outline shows it without tags."""

    text: str
    level: int = 1
    numbered: bool = True


def advance_numbering(numbering: list[int], level: int) -> str:
    """Step the section numbers ``numbering`` (in place) for a numbered heading at ``level`` and
    return its number, e.g. "3.2" (the same numbering in every renderer)."""
    if level == 1:
        numbering[:] = [numbering[0] + 1]
    else:
        while len(numbering) < level:
            numbering.append(0)
        del numbering[level:]
        numbering[level - 1] += 1
    return ".".join(str(n) for n in numbering)


@dataclass(frozen=True)
class Text:
    """A paragraph. ``text`` may use reportlab's mini-markup: <b>, <i>, <sub>, <super>, <font>."""

    text: str
    style: Literal["body", "small", "code", "note", "title", "subtitle", "finding"] = "body"


@dataclass(frozen=True)
class Table:
    """A table of strings; long cells wrap. ``widths`` are relative column weights."""

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    caption: str = ""
    widths: tuple[float, ...] | None = None
    font_size: float = 8.0
    #: (row index, colour name) pairs, e.g. to mark failing verdicts.
    highlights: tuple[tuple[int, str], ...] = ()


@dataclass(frozen=True)
class Figure:
    """A matplotlib figure, embedded as vector graphics at ``width`` × text width.

    The renderer numbers the figures in reading order and prints "Figure N." before the caption;
    the report's builder refuses a figure without a caption."""

    figure: object  # matplotlib.figure.Figure
    caption: str = ""
    width: float = 1.0


@dataclass(frozen=True)
class Math:
    """A displayed formula in matplotlib mathtext (a LaTeX subset), with an optional label."""

    latex: str
    label: str = ""
    font_size: float = 11.0


@dataclass(frozen=True)
class Anchor:
    """A named place; claims point at anchors and the summary prints their page."""

    key: str


@dataclass(frozen=True)
class PageBreak:
    """Start a new page."""


Block = Union[Heading, Text, Table, Figure, Math, Anchor, PageBreak]


@dataclass(frozen=True)
class Claim(ClaimCheck):
    """A :class:`~qtoolkit.core.verdicts.ClaimCheck` placed in the report: ``anchor`` names the
    :class:`Anchor` where the evidence is (its page is printed in the summary table)."""

    anchor: str
    origin: Literal["paper", "toolkit"] = "paper"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.origin not in CLAIM_ORIGINS:
            raise ValueError(f"claim {self.id}: origin {self.origin!r} is not one of {CLAIM_ORIGINS}")


@dataclass(frozen=True)
class Finding:
    """One of the report's most important results, for its findings page.

    ``text`` is a plain sentence built from computed values (never typed numbers); ``anchor`` is
    where its evidence is (the page is printed beside it); ``rank`` orders the page (lower first);
    ``claims`` are the ids of the claims it summarises, if any.
    """

    text: str
    anchor: str
    rank: int
    claims: tuple[str, ...] = ()


@dataclass
class SectionOutput:
    """What a section contributes: its blocks, the claims whose evidence it holds, and its
    findings (the most important results, shown first in the report)."""

    blocks: list[Block] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)
    findings: list[Finding] = field(default_factory=list)

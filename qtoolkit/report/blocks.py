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
    "Anchor", "Block", "Claim", "Figure", "Heading", "Math", "PageBreak", "SectionOutput", "Table", "Text"
]


@dataclass(frozen=True)
class Heading:
    """A numbered heading; level 1 opens a section (and a table-of-contents line)."""

    text: str
    level: int = 1


@dataclass(frozen=True)
class Text:
    """A paragraph. ``text`` may use reportlab's mini-markup: <b>, <i>, <sub>, <super>, <font>."""

    text: str
    style: Literal["body", "small", "code", "note", "title", "subtitle"] = "body"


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
    """A matplotlib figure, embedded as vector graphics at ``width`` × text width."""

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


@dataclass
class SectionOutput:
    """What a section contributes: its blocks and the claims whose evidence it holds."""

    blocks: list[Block] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)

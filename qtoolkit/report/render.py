"""Typesetting the report's blocks into a PDF with reportlab (Platypus).

Figures are matplotlib figures exported as PDF and drawn on their pages as PDF Form XObjects
(with pypdf), so they stay vector graphics exactly as matplotlib drew them; formulas are laid out
by matplotlib's mathtext (each layout computed once and kept on disk,
:mod:`qtoolkit.report.formula_cache`) and drawn as PDF text. One font family
(DejaVu Sans, shipped with matplotlib, which has the Greek letters and mathematical symbols the
text needs) is used for text, tables and figures alike.

Page references (the table of contents, and the page of each claim's evidence in the summary)
are resolved by building the document repeatedly until every anchor's page is stable. The first
pass only lays out: it needs each figure's size, which a figure with a layout engine gives
without its saved PDF (:meth:`~qtoolkit.report.figure_pdf.FigurePrinter.box`), so the figures
still being saved in the background are waited for only by the drawing passes.

The renderer also numbers the figures ("Figure N." before each caption, in reading order), keeps a
paragraph with the formula or figure it introduces, sizes table columns so that no word is broken
inside a cell, and measures how full each page is (:class:`PageFill`), so that a test can hold the
layout to "no page more than a third empty, except before a major section".
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import matplotlib

__all__ = ["MIN_TABLE_FONT_SIZE", "PageFill", "PassInput", "PdfRenderer", "column_widths"]

matplotlib.use("Agg")
from reportlab.lib import colors  # noqa: E402
from reportlab.lib.enums import TA_CENTER  # noqa: E402
from reportlab.lib.pagesizes import A4  # noqa: E402
from reportlab.lib.styles import ParagraphStyle  # noqa: E402
from reportlab.lib.units import cm  # noqa: E402
from reportlab.pdfbase import pdfmetrics  # noqa: E402
from reportlab.pdfbase.pdfmetrics import stringWidth  # noqa: E402
from reportlab.pdfbase.ttfonts import TTFont  # noqa: E402
from reportlab.platypus import Flowable, KeepTogether, Paragraph, SimpleDocTemplate, Spacer  # noqa: E402
from reportlab.platypus import PageBreak as PlatypusPageBreak, Table as PlatypusTable  # noqa: E402
from reportlab.platypus import TableStyle  # noqa: E402
from pypdf import PdfReader, PdfWriter  # noqa: E402
from pypdf.generic import ArrayObject, DecodedStreamObject, DictionaryObject, FloatObject, NameObject  # noqa: E402

from qtoolkit.report.blocks import Anchor, Block, Figure, Heading, Math, PageBreak, Table, Text, advance_numbering
from qtoolkit.report.figure_pdf import FigurePrinter, pdf_box
from qtoolkit.report.formula_cache import formula_layout

FONT = "DejaVuSans"
FONT_BOLD = "DejaVuSans-Bold"
FONT_ITALIC = "DejaVuSans-Oblique"
FONT_MONO = "DejaVuSansMono"
PAGE_WIDTH, PAGE_HEIGHT = A4
MARGIN = 2.0 * cm
TEXT_WIDTH = PAGE_WIDTH - 2 * MARGIN
MAX_PASSES = 6
#: A table whose longest words do not fit its columns at its font size is set smaller, down to this [pt].
MIN_TABLE_FONT_SIZE = 6.0
#: Horizontal padding of a table cell on each side [pt] (the table style's LEFT/RIGHTPADDING).
CELL_PADDING = 3.0
#: A table kept on one page with its caption is at most this fraction of the frame's height; a
#: taller one splits across pages (its header repeated), so that it never leaves a page half empty.
KEEP_TABLE_FRACTION = 0.3
#: A heading (and the paragraphs kept with it) starts a table or a long paragraph on the same page
#: when at least this much of the page is left for it [pt]; otherwise all of it moves to the next page.
MIN_SPLIT_REST = 3.5 * cm
#: A figure that does not fit the rest of a page is drawn smaller to fit, down to this fraction of
#: its size, rather than moved to the next page with a gap before it (its fonts stay ≥ ~6 pt).
MIN_FIGURE_SCALE = 0.8
#: A table of at most this many rows is kept with the paragraph before it (no table orphaned at a page's top).
SHORT_TABLE_ROWS = 8
#: Largest fraction of a page left empty by the layout, except before a major part.
MAX_EMPTY_FRACTION = 1.0 / 3.0


def _register_fonts() -> None:
    if FONT in pdfmetrics.getRegisteredFontNames():
        return
    font_folder = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
    for name in (FONT, FONT_BOLD, FONT_ITALIC, "DejaVuSans-BoldOblique", FONT_MONO):
        pdfmetrics.registerFont(TTFont(name, str(font_folder / f"{name}.ttf")))
    pdfmetrics.registerFontFamily(
        FONT, normal=FONT, bold=FONT_BOLD, italic=FONT_ITALIC, boldItalic="DejaVuSans-BoldOblique"
    )


def _styles() -> dict[str, ParagraphStyle]:
    base = ParagraphStyle("body", fontName=FONT, fontSize=9.5, leading=13, spaceAfter=5)
    return {
        "body": base,
        "small": ParagraphStyle("small", parent=base, fontSize=8, leading=10),
        "note": ParagraphStyle("note", parent=base, fontSize=8.5, leading=11, textColor=colors.HexColor("#333333"),
                               leftIndent=8, borderPadding=3),
        "code": ParagraphStyle("code", parent=base, fontName=FONT_MONO, fontSize=8, leading=10),
        "caption": ParagraphStyle("caption", parent=base, fontSize=8, leading=10, alignment=TA_CENTER,
                                  textColor=colors.HexColor("#333333"), spaceBefore=2, spaceAfter=10),
        "h1": ParagraphStyle("h1", parent=base, fontName=FONT_BOLD, fontSize=15, leading=19, spaceBefore=6,
                             spaceAfter=8, keepWithNext=1),
        "h2": ParagraphStyle("h2", parent=base, fontName=FONT_BOLD, fontSize=11.5, leading=15, spaceBefore=8,
                             spaceAfter=5, keepWithNext=1),
        "h3": ParagraphStyle("h3", parent=base, fontName=FONT_BOLD, fontSize=10, leading=13, spaceBefore=6,
                             spaceAfter=3, keepWithNext=1),
        "cell": ParagraphStyle("cell", parent=base, fontSize=8, leading=9.6, spaceAfter=0, splitLongWords=0),
        "cell_bold": ParagraphStyle("cell_bold", parent=base, fontName=FONT_BOLD, fontSize=8, leading=9.6,
                                    spaceAfter=0, splitLongWords=0),
        "finding": ParagraphStyle("finding", parent=base, fontSize=9, leading=12, leftIndent=16, firstLineIndent=-16,
                                  spaceAfter=4),
        "toc1": ParagraphStyle("toc1", parent=base, fontSize=10, leading=15),
        "toc2": ParagraphStyle("toc2", parent=base, fontSize=9, leading=12, leftIndent=16),
        "title": ParagraphStyle("title", parent=base, fontName=FONT_BOLD, fontSize=22, leading=28, spaceAfter=6),
        "subtitle": ParagraphStyle("subtitle", parent=base, fontName=FONT_ITALIC, fontSize=13, leading=17,
                                   spaceAfter=14),
    }


class _Marker(Flowable):
    """A zero-size flowable whose page is recorded after layout (anchors and headings)."""

    def __init__(self, key: str, *, outline: str | None = None, level: int = 0, major: bool = False) -> None:
        super().__init__()
        # A marker between a heading and its first block must not break the heading's keepWithNext.
        self.keepWithNext = 1
        self.key = key
        self.outline = outline
        self.level = level
        #: Whether it opens a major part (a level-1 heading, the findings, the contents).
        self.major = major
        self.width = self.height = 0

    def wrap(self, available_width, available_height):
        return 0, 0

    def draw(self) -> None:
        self.canv.bookmarkPage(self.key)
        if self.outline is not None:
            self.canv.addOutlineEntry(self.outline, self.key, level=self.level, closed=True)


@dataclass(frozen=True)
class PageFill:
    """How full one page is: the fraction of the text frame's height its content uses, and
    whether the next page opens a major part (a level-1 heading, the findings, the contents)."""

    page: int
    used: float
    before_major_part: bool


@dataclass
class _Layout:
    """What a pass learnt: the page of every marker, the number of pages, and how full each is."""

    pages: dict[str, int]
    page_count: int
    fill: tuple[PageFill, ...] = ()
    #: Figures (by number) that a page break pushed to the top of a page, leaving the page before
    #: them more than a third empty: the next pass lets the text after them flow first.
    pushed_figures: frozenset[int] = frozenset()


@dataclass(frozen=True)
class PassInput:
    """What a typesetting pass starts from: the pages of the markers and the page count (from the
    pass before) and the figures deferred so far (by number)."""

    pages: dict[str, int]
    page_count: int
    deferred: frozenset[int]


def _reproduces(layout: _Layout, deferred: frozenset[int], new_layout: _Layout) -> bool:
    """Whether a pass from ``layout`` with ``deferred`` figures is the document: its pages and page
    count are its input's, and it defers no figure that was not deferred already."""
    return (new_layout.pages == layout.pages and new_layout.page_count == layout.page_count
            and new_layout.pushed_figures <= deferred)


class _KeepTogether(KeepTogether):
    """reportlab's group of flowables kept on one page (a heading with what follows it, a table
    with its caption), except that a group ending in a table or paragraph that does not fit
    starts on this page when enough is left for its beginning: moving it whole to the next page
    would leave this one half empty, and a table or paragraph splits cleanly."""

    def split(self, available_width, available_height):
        if getattr(self, "_wrapInfo", None) != (available_width, available_height):
            self.wrap(available_width, available_height)
        content = self._content
        for flowable in content:
            if isinstance(flowable, _FigurePlaceholder):
                flowable.scale = 1.0
        figures = [flowable for flowable in content if isinstance(flowable, _FigurePlaceholder)]
        if len(figures) == 1 and self._H > available_height:
            figure = figures[0]
            scale = 1.0 - (self._H - available_height) / figure.full_height
            if scale >= MIN_FIGURE_SCALE:
                figure.scale = scale - 1e-3  # a hair smaller than the exact fit, against rounding
                return content[:]
        last = content[-1] if content else None
        splittable = isinstance(last, Paragraph) or getattr(last, "splits_cleanly", False)
        if splittable and self._H > available_height:
            lead = sum(flowable.wrapOn(self.canv, available_width, available_height)[1]
                       + flowable.getSpaceAfter() for flowable in content[:-1])
            if available_height - lead >= MIN_SPLIT_REST:
                return content[:]
        return super().split(available_width, available_height)


class _NewPage(Spacer):
    """A page break unless the frame is still empty (a major part opens on a page of its own,
    without a blank page when it already starts one)."""

    locChanger = 1

    def __init__(self) -> None:
        super().__init__(0, 0)

    def wrap(self, available_width, available_height):
        frame = self._doctemplateAttr("frame")
        if frame is not None and not frame._atTop:
            from reportlab.platypus.doctemplate import FrameBreak

            frame.add_generated_content(FrameBreak)
        return 0, 0


class _Document(SimpleDocTemplate):
    def __init__(self, buffer, *, footer: str, page_count: int, **kwargs) -> None:
        super().__init__(buffer, **kwargs)
        self.keepTogetherClass = _KeepTogether
        self.footer = footer
        self.page_count_hint = page_count
        self.marker_pages: dict[str, int] = {}
        #: page → lowest y reached by its content [pt]; pages whose first content opens a major part.
        self.lowest: dict[int, float] = {}
        self.first_content: dict[int, object] = {}

    def afterFlowable(self, flowable) -> None:  # noqa: N802 - reportlab hook
        if isinstance(flowable, _Marker):
            self.marker_pages[flowable.key] = self.page
        # Spacers (and the conditional page breaks, which are spacers) are not content.
        height = 0 if isinstance(flowable, Spacer) else (getattr(flowable, "height", 0)
                                                          or getattr(flowable, "_height", 0) or 0)
        if isinstance(flowable, _Marker) or height > 0:
            self.first_content.setdefault(self.page, flowable)
        if height > 0:
            self.lowest[self.page] = min(self.lowest.get(self.page, float("inf")), self.frame._y)

    def page_fill(self) -> tuple[PageFill, ...]:
        """Every page's fill, from where its content ended (the frame of the first page template)."""
        frame = self.pageTemplates[0].frames[0]
        top, bottom = frame._y1 + frame._height - frame._topPadding, frame._y1 + frame._bottomPadding
        fills = []
        for page in range(1, self.page + 1):
            lowest = self.lowest.get(page, top)
            following = self.first_content.get(page + 1)
            fills.append(PageFill(
                page=page, used=max(0.0, min(1.0, (top - lowest) / (top - bottom))),
                before_major_part=isinstance(following, _Marker) and following.major,
            ))
        return tuple(fills)

    def pushed_figures(self, fills: tuple[PageFill, ...]) -> frozenset[int]:
        """Figures whose group opens a page that follows a page more than a third empty."""
        pushed = set()
        for fill in fills[:-1]:
            first = self.first_content.get(fill.page + 1)
            group = getattr(first, "figure_group", None)
            if group is not None and fill.used < 1.0 - MAX_EMPTY_FRACTION and not fill.before_major_part:
                pushed.add(group)
        return frozenset(pushed)

    def draw_footer(self, canvas, document) -> None:
        canvas.saveState()
        canvas.setFont(FONT, 8)
        canvas.setFillColor(colors.HexColor("#555555"))
        canvas.drawString(MARGIN, 1.2 * cm, self.footer)
        total = f" of {self.page_count_hint}" if self.page_count_hint else ""
        canvas.drawRightString(PAGE_WIDTH - MARGIN, 1.2 * cm, f"page {document.page}{total}")
        canvas.restoreState()


class PdfRenderer:
    """Render titled sections of blocks (plus a title page, findings and summary) to PDF bytes."""

    def __init__(self, *, footer: str, figures: FigurePrinter | None = None) -> None:
        """``figures`` saves the figures (each once, reused by every pass); by default in place."""
        _register_fonts()
        self.footer = footer
        self.styles = _styles()
        self.figures = FigurePrinter(background=False) if figures is None else figures
        # Per pass: the figures in story order with the page size [pt] the layout gave each, and
        # where the drawing pass put each one.
        self._placed: list[tuple[object, tuple[float, float]]] = []
        self._placements: list[tuple[int, int, float, float, float, float]] = []
        self._figure_number = 0
        #: Figures whose following text flows before them (see :attr:`_Layout.pushed_figures`).
        self._deferred: frozenset[int] = frozenset()
        #: What the last :meth:`render`'s document pass started from (a ``start`` for the next build).
        self.final_input: PassInput | None = None

    # -- blocks → flowables ----------------------------------------------------------------------

    def _paragraph(self, text: str, style: str = "body") -> Paragraph:
        return Paragraph(_scripts(text), self.styles[style])

    def _figure(self, block: Figure) -> list[Flowable]:
        """The figure's box and its numbered caption ("Figure N. …", numbered in reading order).

        Only the figure's page size is needed here, not its PDF (:meth:`FigurePrinter.box`)."""
        box = self.figures.box(block.figure)
        width = TEXT_WIDTH * block.width
        height = width * box[1] / box[0]
        placeholder = _FigurePlaceholder(len(self._placed), width, height, self._placements)
        self._placed.append((block.figure, box))
        self._figure_number += 1
        placeholder.keepWithNext = 1  # the caption stays with its figure
        caption = self._paragraph(f"<b>Figure {self._figure_number}.</b> {block.caption}".rstrip(), "caption")
        placeholder.figure_group = caption.figure_group = self._figure_number
        return [placeholder, caption]

    def _math(self, block: Math) -> list[Flowable]:
        """A formula centred in the text column, its label (if any) in a narrow right column."""
        label_width = 2.2 * cm
        formula = _MathFlowable(block.latex, block.font_size, TEXT_WIDTH - label_width - 0.5 * cm)
        label = self._paragraph(block.label, "small") if block.label else ""
        table = PlatypusTable([[formula, label]], colWidths=[TEXT_WIDTH - label_width, label_width])
        table.setStyle(TableStyle([
            ("VALIGN", (0, 0), (-1, -1), "MIDDLE"), ("ALIGN", (0, 0), (0, 0), "CENTER"),
            ("LEFTPADDING", (0, 0), (-1, -1), 0), ("TOPPADDING", (0, 0), (-1, -1), 1),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 1),
        ]))
        return [table]

    def _table(self, block: Table) -> list[Flowable]:
        columns = len(block.header)
        for row in block.rows:
            if len(row) != columns:
                raise ValueError(f"table row has {len(row)} cells, header has {columns}: {row}")
        header = [_cell_markup(text) for text in block.header]
        body = [[_cell_markup(text) for text in row] for row in block.rows]
        weights = block.widths or (1.0,) * columns
        font_size = block.font_size
        widths = column_widths(weights, [header, *body], font_size, TEXT_WIDTH)
        while widths is None and font_size > MIN_TABLE_FONT_SIZE:
            font_size = max(MIN_TABLE_FONT_SIZE, font_size - 0.5)
            widths = column_widths(weights, [header, *body], font_size, TEXT_WIDTH)
        # Only a word longer than the text width at the smallest size (a long path) is ever broken.
        split = widths is None
        if split:
            widths = [TEXT_WIDTH * weight / float(sum(weights)) for weight in weights]
        cell = ParagraphStyle("cellx", parent=self.styles["cell"], fontSize=font_size, leading=font_size * 1.3,
                              splitLongWords=int(split))
        bold = ParagraphStyle("cellbx", parent=self.styles["cell_bold"], fontSize=font_size,
                              leading=font_size * 1.3, splitLongWords=int(split))
        data = [[Paragraph(_scripts(text), bold) for text in header]]
        data += [[Paragraph(_scripts(text), cell) for text in row] for row in body]
        table = PlatypusTable(data, colWidths=widths, repeatRows=1)
        table.splits_cleanly = True  # a row-by-row split, the header repeated (unlike a formula's table)
        style = [
            ("GRID", (0, 0), (-1, -1), 0.25, colors.HexColor("#999999")),
            ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8e8e8")),
            ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ("LEFTPADDING", (0, 0), (-1, -1), CELL_PADDING),
            ("RIGHTPADDING", (0, 0), (-1, -1), CELL_PADDING),
            ("TOPPADDING", (0, 0), (-1, -1), 2),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
        ]
        for row_index, colour in block.highlights:
            style.append(("BACKGROUND", (0, row_index + 1), (-1, row_index + 1), colors.HexColor(colour)))
        table.setStyle(TableStyle(style))
        # A short table stays on one page with its caption (keepWithNext chains, unlike a nested
        # KeepTogether, which reportlab will not keep with a preceding heading); a tall one splits,
        # repeating its header row, so that it does not leave the page before it half empty.
        _width, height = table.wrap(TEXT_WIDTH, PAGE_HEIGHT)
        if height <= KEEP_TABLE_FRACTION * (PAGE_HEIGHT - 2 * MARGIN):
            table.keepWithNext = 1
        caption = self._paragraph(block.caption, "caption") if block.caption else Spacer(1, 8)
        return [table, caption]

    def _blocks(
        self, blocks: Sequence[Block], numbering: list[int], toc: list[tuple[int, str, str]]
    ) -> list[Flowable]:
        flowables: list[Flowable] = []
        blocks = self._floated(blocks)
        for index, block in enumerate(blocks):
            following = blocks[index + 1] if index + 1 < len(blocks) else None
            if isinstance(block, Heading):
                level = block.level
                if block.numbered:
                    number = advance_numbering(numbering, level)
                    key, number_text = f"heading-{number}", f"{number}  "
                    text = f"{number}&nbsp;&nbsp;{block.text}"
                else:
                    key, number_text, text = f"heading-{_slug(_plain(block.text))}", "", block.text
                toc.append((level, f"{number_text}{block.text}", key))
                if level == 1:
                    flowables.append(_NewPage())  # a major part starts a page
                flowables.append(_Marker(key, outline=f"{number_text}{_plain(block.text)}".strip(), level=level - 1,
                                         major=level == 1))
                flowables.append(self._paragraph(text, f"h{min(level, 3)}"))
            elif isinstance(block, Text):
                paragraph = self._paragraph(block.text, block.style)
                # A paragraph stays with the formula or figure it introduces, and with a short table.
                if isinstance(following, (Math, Figure)) or (isinstance(following, Table)
                                                             and len(following.rows) <= SHORT_TABLE_ROWS):
                    paragraph.keepWithNext = 1
                if isinstance(following, Figure):
                    paragraph.figure_group = self._figure_number + 1
                flowables.append(paragraph)
            elif isinstance(block, Table):
                flowables.extend(self._table(block))
            elif isinstance(block, Figure):
                flowables.extend(self._figure(block))
            elif isinstance(block, Math):
                formula = self._math(block)
                if isinstance(following, Math):  # the lines of one formula stay together
                    formula[-1].keepWithNext = 1
                flowables.extend(formula)
            elif isinstance(block, Anchor):
                flowables.append(_Marker(block.key))
            elif isinstance(block, PageBreak):
                flowables.append(PlatypusPageBreak())
            else:
                raise TypeError(f"unknown report block {block!r}")
        return flowables

    def _floated(self, blocks: Sequence[Block]) -> list[Block]:
        """``blocks`` with the text after each deferred figure (up to the next heading, figure or page
        break) moved before it and the paragraph that introduces it, so that the text fills the page
        the figure could not (a float, as in LaTeX)."""
        order = list(blocks)
        numbers, number = {}, self._figure_number
        for index, block in enumerate(order):
            if isinstance(block, Figure):
                number += 1
                numbers[index] = number
        for index in sorted(numbers, reverse=True):
            if numbers[index] not in self._deferred:
                continue
            start = index - 1 if index > 0 and isinstance(order[index - 1], Text) else index
            end = index + 1
            while end < len(order) and isinstance(order[end], (Text, Table, Math, Anchor)):
                end += 1
            order = order[:start] + order[index + 1:end] + order[start:index + 1] + order[end:]
        return order

    # -- the document ------------------------------------------------------------------------------

    def render(self, *, front, summary, sections, findings=None, start: PassInput | None = None
               ) -> tuple[bytes, _Layout]:
        """Build the PDF: ``front`` (the title page), ``findings`` (a page of the main results, if
        given), a table of contents, ``summary``, then the sections. Returns the bytes and the layout.

        ``front``, ``findings``, ``summary`` and each section's blocks are a list of blocks or a
        function ``layout -> blocks`` (which may print the pages of anchors, from the previous pass).
        ``sections`` is a sequence of (title, blocks). The first pass skips drawing figures and
        formulas (only their sizes matter for layout, so it waits for no figure's PDF but a
        cropped one's); passes repeat until every page reference is stable. :attr:`final_input`
        is then what the document's own pass started from.

        ``start``: the :attr:`final_input` of an earlier build of the same document (the same
        blocks, figure sizes and code; :mod:`qtoolkit.report.layout_memo`). One drawing pass from
        it is the document if its layout is that input again, and then the same bytes as without
        ``start``: it is the input of the passes' last pass, which is a function of the document
        alone. Otherwise the passes start over, as without it.
        """
        if start is not None:
            layout = _Layout(pages=dict(start.pages), page_count=start.page_count)
            self._deferred = frozenset(start.deferred)
            pdf, new_layout = self._build_once(front, findings, summary, sections, layout, draw=True)
            if _reproduces(layout, self._deferred, new_layout):
                self.final_input = start
                return pdf, new_layout
        layout = _Layout(pages={}, page_count=0)
        self._deferred = frozenset()
        for attempt in range(MAX_PASSES):
            # The first pass only learns the pages; later passes draw, and the first of them
            # whose layout equals its input's is the document.
            draw = attempt > 0
            pdf, new_layout = self._build_once(front, findings, summary, sections, layout, draw=draw)
            stable = _reproduces(layout, self._deferred, new_layout)
            self._deferred |= new_layout.pushed_figures  # once deferred, always: no oscillation
            if draw and stable:
                self.final_input = PassInput(pages=dict(layout.pages), page_count=layout.page_count,
                                             deferred=self._deferred)
                return pdf, new_layout
            layout = new_layout
        raise RuntimeError("page references did not settle after several passes")

    def _build_once(self, front, findings, summary, sections, layout: _Layout, *, draw: bool) -> tuple[bytes, _Layout]:
        _Drawable.drawing_enabled = draw
        self._placements.clear()
        self._placed.clear()
        self._figure_number = 0
        buffer = io.BytesIO()
        document = _Document(
            buffer, footer=self.footer, page_count=layout.page_count, pagesize=A4, leftMargin=MARGIN,
            rightMargin=MARGIN, topMargin=MARGIN, bottomMargin=MARGIN, title="qtoolkit validation report",
            author="qtoolkit", invariant=1,
        )
        numbering = [0]
        toc_entries: list[tuple[int, str, str]] = []
        story: list[Flowable] = self._blocks(_resolved(front, layout), [0], [])
        story.append(PlatypusPageBreak())
        if findings is not None:
            story.extend(self._blocks(_resolved(findings, layout), [0], []))
            story.append(PlatypusPageBreak())
        body: list[Flowable] = self._blocks(_resolved(summary, layout), numbering, toc_entries)
        for _title, blocks in sections:
            body.extend(self._blocks(_resolved(blocks, layout), numbering, toc_entries))
        story.append(_Marker("contents", outline="Contents", major=True))
        story.append(self._paragraph("Contents", "h1"))
        for level, text, key in toc_entries:
            if level > 2:
                continue
            page = layout.pages.get(key, "")
            line = (f'<a href="#{key}" color="black">{text}</a>'
                    f'<font color="#777777"> &nbsp;·&nbsp; page {page}</font>')
            story.append(self._paragraph(line, f"toc{level}"))
        story.append(PlatypusPageBreak())
        story.extend(body)
        document.build(story, onFirstPage=document.draw_footer, onLaterPages=document.draw_footer)
        fill = document.page_fill()
        layout = _Layout(pages=dict(document.marker_pages), page_count=document.page, fill=fill,
                         pushed_figures=document.pushed_figures(fill))
        return (self._place_figures(buffer.getvalue()) if draw else b""), layout

    def _place_figures(self, pdf: bytes) -> bytes:
        """Draw each figure's vector PDF in its placeholder's box.

        reportlab cannot import PDF pages, and converting figures to reportlab drawings through
        SVG is an order of magnitude slower. Each figure's page becomes a Form XObject — its
        content stream copied as it is (still compressed, never parsed) with its resources — that
        its target page draws scaled into the box: ``q s 0 0 s x y cm /FigureN Do Q``. The figures
        are exactly as matplotlib drew them; merging their content into the page's instead (pypdf's
        ``merge_transformed_page``) parses and rewrites every stream, a quarter of the typesetting.
        The layout's page size of every figure is checked against its PDF here.
        """
        writer = PdfWriter(clone_from=PdfReader(io.BytesIO(pdf)))
        drawn: dict[int, list[str]] = {}
        for number, (index, page_number, x, y, width, _height) in enumerate(self._placements, start=1):
            figure, box = self._placed[index]
            data = self.figures.pdf(figure)
            if pdf_box(data) != box:
                raise RuntimeError(f"figure {index + 1}: laid out as a {box} pt page, saved as {pdf_box(data)} pt")
            name = f"/Figure{number}"
            _page_xobjects(writer.pages[page_number - 1])[NameObject(name)] = _form_xobject(writer, data)
            scale = _pdf_number(width / box[0])
            drawn.setdefault(page_number, []).append(
                f"q {scale} 0 0 {scale} {_pdf_number(x)} {_pdf_number(y)} cm {name} Do Q")
        for page_number, operations in drawn.items():
            _append_content(writer, writer.pages[page_number - 1], operations)
        out = io.BytesIO()
        writer.write(out)
        return out.getvalue()


def _form_xobject(writer: PdfWriter, data: bytes):
    """The first page of the PDF ``data`` as a Form XObject of ``writer`` (its content unparsed)."""
    page = PdfReader(io.BytesIO(data)).pages[0]
    if page.get("/Annots") and page["/Annots"].get_object():
        raise ValueError("a report figure has links or other annotations, which a Form XObject cannot carry")
    contents = page["/Contents"].get_object()
    if isinstance(contents, ArrayObject):  # several streams: joined, as a reader would
        form = DecodedStreamObject()
        form.set_data(b"\n".join(part.get_object().get_data() for part in contents))
    else:
        form = contents.clone(writer, force_duplicate=True)
    box = page.mediabox
    form[NameObject("/Type")] = NameObject("/XObject")
    form[NameObject("/Subtype")] = NameObject("/Form")
    form[NameObject("/BBox")] = ArrayObject(FloatObject(value) for value in (box.left, box.bottom, box.right, box.top))
    form[NameObject("/Matrix")] = ArrayObject(FloatObject(value) for value in (1, 0, 0, 1, -box.left, -box.bottom))
    form[NameObject("/Resources")] = page["/Resources"].clone(writer, force_duplicate=True)
    return form.indirect_reference if form.indirect_reference is not None else writer._add_object(form)


def _page_xobjects(page) -> DictionaryObject:
    """The page's own /XObject resources, for adding to (copied first: reportlab may share them)."""
    resources = DictionaryObject(page.get("/Resources", DictionaryObject()).get_object())
    xobjects = DictionaryObject(resources.get("/XObject", DictionaryObject()).get_object())
    resources[NameObject("/XObject")] = xobjects
    page[NameObject("/Resources")] = resources
    return xobjects


def _append_content(writer: PdfWriter, page, operations: list[str]) -> None:
    """Append ``operations`` to the page's content, after its own (enclosed in q … Q)."""
    contents = page.get("/Contents")
    existing = contents.get_object() if contents is not None else ArrayObject()
    parts = list(existing) if isinstance(existing, ArrayObject) else [contents]
    before, after = DecodedStreamObject(), DecodedStreamObject()
    before.set_data(b"q\n")
    after.set_data(("Q\n" + "\n".join(operations) + "\n").encode("ascii"))
    page[NameObject("/Contents")] = ArrayObject([writer._add_object(before), *parts, writer._add_object(after)])


def _pdf_number(value: float) -> str:
    """A number as pypdf writes it in a PDF (no exponent, at most eight significant decimals)."""
    return FloatObject(value).myrepr()


class _Drawable(Flowable):
    """A flowable whose drawing can be switched off for layout-only passes (sizes still count)."""

    drawing_enabled = True

    def draw(self) -> None:
        if _Drawable.drawing_enabled:
            self.draw_content()

    def draw_content(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError


class _FigurePlaceholder(_Drawable):
    """Reserves a figure's box; in the drawing pass records where it landed (page, x, y) so that
    the figure's own vector PDF can be stamped there (:meth:`PdfRenderer._place_figures`)."""

    def __init__(self, index: int, width: float, height: float, placements: list) -> None:
        super().__init__()
        self.index = index
        self.full_width = self.width = width
        self.full_height = self.height = height
        #: Set below 1 by the group that keeps it with its caption, to fit the rest of a page.
        self.scale = 1.0
        self.placements = placements
        self.hAlign = "CENTER"

    def wrap(self, available_width, available_height):
        self.width, self.height = self.full_width * self.scale, self.full_height * self.scale
        return self.width, self.height

    def drawOn(self, canvas, x, y, _sW=0):  # noqa: N802 - reportlab API
        if _Drawable.drawing_enabled:
            left = self._hAlignAdjust(x, _sW)
            self.placements.append((self.index, canvas.getPageNumber(), left, y, self.width, self.height))

    def draw_content(self) -> None:
        pass


class _MathFlowable(_Drawable):
    """A formula laid out by matplotlib's mathtext and drawn as PDF text with the same fonts.

    mathtext's vector layout gives each glyph (font file, size, character, position) and the
    rules (fraction bars, radicals); drawing them with reportlab keeps formulas as real,
    extractable text, ~50× faster than an SVG round trip per formula. The layout is computed once
    and kept on disk (:func:`~qtoolkit.report.formula_cache.formula_layout`). Scaled down to fit
    ``max_width``.
    """

    _registered: set[str] = set()

    def __init__(self, latex: str, font_size: float, max_width: float) -> None:
        super().__init__()
        # Display-style fractions: mathtext's default \frac shrinks numerator and denominator.
        parsed = formula_layout(latex.replace(r"\frac{", r"\dfrac{"), font_size)
        self.parsed = parsed
        self.scale = min(1.0, max_width / parsed.width) if parsed.width else 1.0
        self.width = parsed.width * self.scale
        self.height = parsed.height * self.scale
        self.hAlign = "CENTER"
        for font_file, *_rest in parsed.glyphs:
            self._font_name(font_file)

    @classmethod
    def _font_name(cls, path: str) -> str:
        name = "mathtext-" + Path(path).stem
        if name not in cls._registered:
            pdfmetrics.registerFont(TTFont(name, path))
            cls._registered.add(name)
        return name

    def wrap(self, available_width, available_height):
        return self.width, self.height

    def draw_content(self) -> None:
        canvas = self.canv
        canvas.saveState()
        canvas.scale(self.scale, self.scale)
        baseline = self.parsed.depth
        for font_file, size, character, x, y in self.parsed.glyphs:
            canvas.setFont(self._font_name(font_file), size)
            canvas.drawString(x, baseline + y, chr(character))
        for x, y, width, height in self.parsed.rects:
            canvas.rect(x, baseline + y, width, height, stroke=0, fill=1)
        canvas.restoreState()


#: Sub- and superscripts a quarter smaller and nearer the line than reportlab's default (which
#: lowers a subscript by half the font size, into the next line of a table cell).
_SCRIPT_TAGS = {"<sub>": '<sub rise="22%" size="75%">', "<super>": '<super rise="32%" size="75%">'}


def _scripts(text: str) -> str:
    for tag, sized in _SCRIPT_TAGS.items():
        text = text.replace(tag, sized)
    return text


def _resolved(blocks, layout: _Layout) -> Sequence[Block]:
    return blocks(layout) if callable(blocks) else blocks


def _plain(markup: str) -> str:
    """Markup as plain text (for the PDF outline): tags dropped, entities resolved."""
    text = re.sub(r"<[^>]*>", "", markup)
    return text.replace("&nbsp;", " ").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")


def _slug(text: str) -> str:
    return "-".join("".join(character if character.isalnum() else " " for character in text.lower()).split())


def column_widths(weights: Sequence[float], rows: Sequence[Sequence[str]], font_size: float,
                  total: float) -> list[float] | None:
    """Column widths [pt] in proportion to ``weights`` but each at least as wide as its longest word
    (cells are reportlab markup; bold header words measured bold), or None when the longest words
    together do not fit ``total``. No word is then ever broken inside a cell."""
    columns = len(weights)
    needed = [0.0] * columns
    for row_index, row in enumerate(rows):
        font = FONT_BOLD if row_index == 0 else FONT
        for column, text in enumerate(row):
            needed[column] = max(needed[column], _longest_word_width(text, font, font_size) + 2 * CELL_PADDING + 0.5)
    if sum(needed) > total:
        return None
    widths = [total * weight / float(sum(weights)) for weight in weights]
    # Widen the columns that are too narrow, taking the width from the others in proportion.
    fixed: set[int] = set()
    while True:
        short = [column for column in range(columns) if column not in fixed and widths[column] < needed[column] - 1e-9]
        if not short:
            return widths
        fixed.update(short)
        for column in short:
            widths[column] = needed[column]
        free = [column for column in range(columns) if column not in fixed]
        remaining = total - sum(widths[column] for column in fixed)
        free_weight = sum(weights[column] for column in free)
        for column in free:
            widths[column] = remaining * weights[column] / free_weight if free_weight else 0.0


def _longest_word_width(markup: str, font: str, font_size: float) -> float:
    """Width [pt] of the widest unbreakable word of a cell (tags removed; sub- and superscripts counted
    at full size, an upper bound)."""
    plain = re.sub(r"<[^>]*>", "", markup).replace("&nbsp;", "\u00a0")
    plain = plain.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")
    words = re.split(r"[ \t\n]+", plain)  # a no-break space joins, as in the cell
    return max((stringWidth(word, font, font_size) for word in words), default=0.0)


def _cell_markup(text: str) -> str:
    """Escape a table cell, keeping a few inline tags that tables use for emphasis."""
    escaped = escape(text)
    for tag in ("b", "i", "sub", "super"):
        escaped = escaped.replace(f"&lt;{tag}&gt;", f"<{tag}>").replace(f"&lt;/{tag}&gt;", f"</{tag}>")
    return escaped

"""Typesetting the report's blocks into a PDF with reportlab (Platypus).

Figures are matplotlib figures exported as PDF and stamped onto their pages with pypdf, so they
stay vector graphics; formulas are laid out by matplotlib's mathtext and drawn as PDF text. One font family
(DejaVu Sans, shipped with matplotlib, which has the Greek letters and mathematical symbols the
text needs) is used for text, tables and figures alike.

Page references (the table of contents, and the page of each claim's evidence in the summary)
are resolved by building the document repeatedly until every anchor's page is stable.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape

import matplotlib

__all__ = ["PdfRenderer"]

matplotlib.use("Agg")
from reportlab.lib import colors  # noqa: E402
from reportlab.lib.enums import TA_CENTER  # noqa: E402
from reportlab.lib.pagesizes import A4  # noqa: E402
from reportlab.lib.styles import ParagraphStyle  # noqa: E402
from reportlab.lib.units import cm  # noqa: E402
from reportlab.pdfbase import pdfmetrics  # noqa: E402
from reportlab.pdfbase.ttfonts import TTFont  # noqa: E402
from reportlab.platypus import CondPageBreak, Flowable, Paragraph, SimpleDocTemplate, Spacer  # noqa: E402
from reportlab.platypus import PageBreak as PlatypusPageBreak, Table as PlatypusTable  # noqa: E402
from reportlab.platypus import TableStyle  # noqa: E402
from pypdf import PdfReader, PdfWriter, Transformation  # noqa: E402

from qtoolkit.report.blocks import Anchor, Block, Figure, Heading, Math, PageBreak, Table, Text
from qtoolkit.report.figure_pdf import FigurePrinter

FONT = "DejaVuSans"
FONT_BOLD = "DejaVuSans-Bold"
FONT_ITALIC = "DejaVuSans-Oblique"
FONT_MONO = "DejaVuSansMono"
PAGE_WIDTH, PAGE_HEIGHT = A4
MARGIN = 2.0 * cm
TEXT_WIDTH = PAGE_WIDTH - 2 * MARGIN
MAX_PASSES = 6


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
        "cell": ParagraphStyle("cell", parent=base, fontSize=8, leading=9.6, spaceAfter=0),
        "cell_bold": ParagraphStyle("cell_bold", parent=base, fontName=FONT_BOLD, fontSize=8, leading=9.6,
                                    spaceAfter=0),
        "toc1": ParagraphStyle("toc1", parent=base, fontSize=10, leading=15),
        "toc2": ParagraphStyle("toc2", parent=base, fontSize=9, leading=12, leftIndent=16),
        "title": ParagraphStyle("title", parent=base, fontName=FONT_BOLD, fontSize=22, leading=28, spaceAfter=6),
        "subtitle": ParagraphStyle("subtitle", parent=base, fontName=FONT_ITALIC, fontSize=13, leading=17,
                                   spaceAfter=14),
    }


class _Marker(Flowable):
    """A zero-size flowable whose page is recorded after layout (anchors and headings)."""

    def __init__(self, key: str, *, outline: str | None = None, level: int = 0) -> None:
        super().__init__()
        # A marker between a heading and its first block must not break the heading's keepWithNext.
        self.keepWithNext = 1
        self.key = key
        self.outline = outline
        self.level = level
        self.width = self.height = 0

    def wrap(self, available_width, available_height):
        return 0, 0

    def draw(self) -> None:
        self.canv.bookmarkPage(self.key)
        if self.outline is not None:
            self.canv.addOutlineEntry(self.outline, self.key, level=self.level, closed=True)


@dataclass
class _Layout:
    """What a pass learnt: the page of every marker, and the number of pages."""

    pages: dict[str, int]
    page_count: int


class _Document(SimpleDocTemplate):
    def __init__(self, buffer, *, footer: str, page_count: int, **kwargs) -> None:
        super().__init__(buffer, **kwargs)
        self.footer = footer
        self.page_count_hint = page_count
        self.marker_pages: dict[str, int] = {}

    def afterFlowable(self, flowable) -> None:  # noqa: N802 - reportlab hook
        if isinstance(flowable, _Marker):
            self.marker_pages[flowable.key] = self.page

    def draw_footer(self, canvas, document) -> None:
        canvas.saveState()
        canvas.setFont(FONT, 8)
        canvas.setFillColor(colors.HexColor("#555555"))
        canvas.drawString(MARGIN, 1.2 * cm, self.footer)
        total = f" of {self.page_count_hint}" if self.page_count_hint else ""
        canvas.drawRightString(PAGE_WIDTH - MARGIN, 1.2 * cm, f"page {document.page}{total}")
        canvas.restoreState()


class PdfRenderer:
    """Render titled sections of blocks (plus a title page and summary) to PDF bytes."""

    def __init__(self, *, footer: str, figures: FigurePrinter | None = None) -> None:
        """``figures`` saves the figures (each once, reused by every pass); by default in place."""
        _register_fonts()
        self.footer = footer
        self.styles = _styles()
        self.figures = FigurePrinter(background=False) if figures is None else figures
        # Per pass: figure PDFs in story order, and where the drawing pass put each one.
        self._placement_data: list[bytes] = []
        self._placements: list[tuple[int, int, float, float, float, float]] = []

    # -- blocks → flowables ----------------------------------------------------------------------

    def _paragraph(self, text: str, style: str = "body") -> Paragraph:
        return Paragraph(text, self.styles[style])

    def _figure(self, block: Figure) -> list[Flowable]:
        data = self.figures.pdf(block.figure)
        box = PdfReader(io.BytesIO(data)).pages[0].mediabox
        width = TEXT_WIDTH * block.width
        height = width * float(box.height) / float(box.width)
        placeholder = _FigurePlaceholder(len(self._placement_data), width, height, self._placements)
        self._placement_data.append(data)
        if not block.caption:
            return [placeholder]
        placeholder.keepWithNext = 1  # the caption stays with its figure
        return [placeholder, self._paragraph(block.caption, "caption")]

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
        weights = block.widths or (1.0,) * columns
        total = float(sum(weights))
        widths = [TEXT_WIDTH * weight / total for weight in weights]
        cell = ParagraphStyle("cellx", parent=self.styles["cell"], fontSize=block.font_size,
                              leading=block.font_size * 1.2)
        bold = ParagraphStyle("cellbx", parent=self.styles["cell_bold"], fontSize=block.font_size,
                              leading=block.font_size * 1.2)
        data = [[Paragraph(escape(text), bold) for text in block.header]]
        for row in block.rows:
            if len(row) != columns:
                raise ValueError(f"table row has {len(row)} cells, header has {columns}: {row}")
            data.append([Paragraph(_cell_markup(text), cell) for text in row])
        table = PlatypusTable(data, colWidths=widths, repeatRows=1)
        style = [
            ("GRID", (0, 0), (-1, -1), 0.25, colors.HexColor("#999999")),
            ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8e8e8")),
            ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ("LEFTPADDING", (0, 0), (-1, -1), 3),
            ("RIGHTPADDING", (0, 0), (-1, -1), 3),
            ("TOPPADDING", (0, 0), (-1, -1), 2),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 2),
        ]
        for row_index, colour in block.highlights:
            style.append(("BACKGROUND", (0, row_index + 1), (-1, row_index + 1), colors.HexColor(colour)))
        table.setStyle(TableStyle(style))
        # A short table stays on one page with its caption (keepWithNext chains, unlike a nested
        # KeepTogether, which reportlab will not keep with a preceding heading); a long one
        # splits, repeating its header row.
        if len(block.rows) <= 18:
            table.keepWithNext = 1
        caption = self._paragraph(block.caption, "caption") if block.caption else Spacer(1, 8)
        return [table, caption]

    def _blocks(
        self, blocks: Sequence[Block], numbering: list[int], toc: list[tuple[int, str, str]]
    ) -> list[Flowable]:
        flowables: list[Flowable] = []
        for block in blocks:
            if isinstance(block, Heading):
                level = block.level
                if level == 1:
                    numbering[:] = [numbering[0] + 1]
                else:
                    while len(numbering) < level:
                        numbering.append(0)
                    del numbering[level:]
                    numbering[level - 1] += 1
                number = ".".join(str(n) for n in numbering)
                key = f"heading-{number}"
                text = f"{number}&nbsp;&nbsp;{escape(block.text)}"
                toc.append((level, f"{number}  {block.text}", key))
                if level == 1:
                    flowables.append(CondPageBreak(6 * cm))
                flowables.append(_Marker(key, outline=f"{number} {block.text}", level=level - 1))
                flowables.append(self._paragraph(text, f"h{min(level, 3)}"))
            elif isinstance(block, Text):
                flowables.append(self._paragraph(block.text, block.style))
            elif isinstance(block, Table):
                flowables.extend(self._table(block))
            elif isinstance(block, Figure):
                flowables.extend(self._figure(block))
            elif isinstance(block, Math):
                flowables.extend(self._math(block))
            elif isinstance(block, Anchor):
                flowables.append(_Marker(block.key))
            elif isinstance(block, PageBreak):
                flowables.append(PlatypusPageBreak())
            else:
                raise TypeError(f"unknown report block {block!r}")
        return flowables

    # -- the document ------------------------------------------------------------------------------

    def render(self, *, front: Sequence[Block], summary, sections: Sequence[tuple[str, Sequence[Block]]]) -> tuple[bytes, _Layout]:
        """Build the PDF: ``front`` (title page), a table of contents, ``summary(layout)`` (blocks
        that may print pages of anchors), then the sections. Returns the bytes and the layout.

        The first pass skips drawing figures and formulas (only their sizes matter for layout);
        passes repeat until every page reference is stable.
        """
        layout = _Layout(pages={}, page_count=0)
        for attempt in range(MAX_PASSES):
            # The first pass only learns the pages; later passes draw, and the first of them
            # whose layout equals its input's is the document.
            draw = attempt > 0
            pdf, new_layout = self._build_once(front, summary, sections, layout, draw=draw)
            stable = new_layout.pages == layout.pages and new_layout.page_count == layout.page_count
            layout = new_layout
            if draw and stable:
                return pdf, layout
        raise RuntimeError("page references did not settle after several passes")

    def _build_once(self, front, summary, sections, layout: _Layout, *, draw: bool) -> tuple[bytes, _Layout]:
        _Drawable.drawing_enabled = draw
        self._placements.clear()
        self._placement_data.clear()
        buffer = io.BytesIO()
        document = _Document(
            buffer, footer=self.footer, page_count=layout.page_count, pagesize=A4, leftMargin=MARGIN,
            rightMargin=MARGIN, topMargin=MARGIN, bottomMargin=MARGIN, title="qtoolkit validation report",
            author="qtoolkit", invariant=1,
        )
        numbering = [0]
        toc_entries: list[tuple[int, str, str]] = []
        body: list[Flowable] = self._blocks(summary(layout), numbering, toc_entries)
        for _title, blocks in sections:
            body.extend(self._blocks(blocks, numbering, toc_entries))
        story: list[Flowable] = self._blocks(front, [0], [])
        story.append(PlatypusPageBreak())
        story.append(self._paragraph("Contents", "h1"))
        for level, text, key in toc_entries:
            if level > 2:
                continue
            page = layout.pages.get(key, "")
            line = (f'<a href="#{key}" color="black">{escape(text)}</a>'
                    f'<font color="#777777"> &nbsp;·&nbsp; page {page}</font>')
            story.append(self._paragraph(line, f"toc{level}"))
        story.append(PlatypusPageBreak())
        story.extend(body)
        document.build(story, onFirstPage=document.draw_footer, onLaterPages=document.draw_footer)
        layout = _Layout(pages=dict(document.marker_pages), page_count=document.page)
        return (self._place_figures(buffer.getvalue()) if draw else b""), layout

    def _place_figures(self, pdf: bytes) -> bytes:
        """Stamp each figure's vector PDF onto its placeholder's page, scaled into its box.

        reportlab cannot import PDF pages, and converting figures to reportlab drawings through
        SVG is an order of magnitude slower; matplotlib's own PDF output merged with pypdf keeps
        the figures exactly as matplotlib draws them.
        """
        writer = PdfWriter(clone_from=PdfReader(io.BytesIO(pdf)))
        for index, page_number, x, y, width, _height in self._placements:
            figure_page = PdfReader(io.BytesIO(self._placement_data[index])).pages[0]
            box = figure_page.mediabox
            scale = width / float(box.width)
            transformation = (
                Transformation().translate(-float(box.left), -float(box.bottom)).scale(scale).translate(x, y)
            )
            writer.pages[page_number - 1].merge_transformed_page(figure_page, transformation)
        out = io.BytesIO()
        writer.write(out)
        return out.getvalue()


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
        self.width = width
        self.height = height
        self.placements = placements
        self.hAlign = "CENTER"

    def wrap(self, available_width, available_height):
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
    extractable text, ~50× faster than an SVG round trip per formula. Scaled down to fit
    ``max_width``.
    """

    _parser = None
    _registered: set[str] = set()
    _layouts: dict[tuple[str, float], object] = {}

    def __init__(self, latex: str, font_size: float, max_width: float) -> None:
        super().__init__()
        from matplotlib.font_manager import FontProperties
        from matplotlib.mathtext import MathTextParser

        # Display-style fractions: mathtext's default \frac shrinks numerator and denominator.
        latex = latex.replace(r"\frac{", r"\dfrac{")
        key = (latex, font_size)
        if key not in _MathFlowable._layouts:
            if _MathFlowable._parser is None:
                _MathFlowable._parser = MathTextParser("path")
            _MathFlowable._layouts[key] = _MathFlowable._parser.parse(
                f"${latex}$", dpi=72, prop=FontProperties(size=font_size)
            )
        parsed = _MathFlowable._layouts[key]
        self.parsed = parsed
        self.scale = min(1.0, max_width / parsed.width) if parsed.width else 1.0
        self.width = parsed.width * self.scale
        self.height = parsed.height * self.scale
        self.hAlign = "CENTER"
        for font, *_rest in parsed.glyphs:
            self._font_name(font.fname)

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
        for font, size, character, _index, x, y in self.parsed.glyphs:
            canvas.setFont(self._font_name(font.fname), size)
            canvas.drawString(x, baseline + y, chr(character))
        for x, y, width, height in self.parsed.rects:
            canvas.rect(x, baseline + y, width, height, stroke=0, fill=1)
        canvas.restoreState()


def _cell_markup(text: str) -> str:
    """Escape a table cell, keeping a few inline tags that tables use for emphasis."""
    escaped = escape(text)
    for tag in ("b", "i", "sub", "super"):
        escaped = escaped.replace(f"&lt;{tag}&gt;", f"<{tag}>").replace(f"&lt;/{tag}&gt;", f"</{tag}>")
    return escaped

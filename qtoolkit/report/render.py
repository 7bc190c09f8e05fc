"""Typesetting the report's blocks into a PDF with reportlab (Platypus).

Figures are matplotlib figures exported as SVG and converted with svglib, so they stay vector
graphics; formulas are rendered by matplotlib's mathtext the same way. One font family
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

matplotlib.use("Agg")
import matplotlib.mathtext  # noqa: E402
from matplotlib import rcParams  # noqa: E402
from reportlab.lib import colors  # noqa: E402
from reportlab.lib.enums import TA_CENTER  # noqa: E402
from reportlab.lib.pagesizes import A4  # noqa: E402
from reportlab.lib.styles import ParagraphStyle  # noqa: E402
from reportlab.lib.units import cm  # noqa: E402
from reportlab.pdfbase import pdfmetrics  # noqa: E402
from reportlab.pdfbase.ttfonts import TTFont  # noqa: E402
from reportlab.platypus import (  # noqa: E402
    CondPageBreak,
    Flowable,
    KeepTogether,
    PageBreak as PlatypusPageBreak,
    Paragraph,
    SimpleDocTemplate,
    Spacer,
    Table as PlatypusTable,
    TableStyle,
)
from svglib.svglib import svg2rlg  # noqa: E402

from qtoolkit.report.blocks import Anchor, Block, Figure, Heading, Math, PageBreak, Table, Text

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
    for name, file in (
        (FONT, "DejaVuSans.ttf"),
        (FONT_BOLD, "DejaVuSans-Bold.ttf"),
        (FONT_ITALIC, "DejaVuSans-Oblique.ttf"),
        ("DejaVuSans-BoldOblique", "DejaVuSans-BoldOblique.ttf"),
        (FONT_MONO, "DejaVuSansMono.ttf"),
    ):
        pdfmetrics.registerFont(TTFont(name, str(font_folder / file)))
    pdfmetrics.registerFontFamily(
        FONT, normal=FONT, bold=FONT_BOLD, italic=FONT_ITALIC, boldItalic="DejaVuSans-BoldOblique"
    )


def configure_matplotlib() -> None:
    """Figure settings shared by every section: the report's font, vector text, reproducible SVG."""
    rcParams.update(
        {
            "font.family": "DejaVu Sans",
            "mathtext.fontset": "dejavusans",
            "svg.fonttype": "path",
            "svg.hashsalt": "qtoolkit",
            "font.size": 9,
            "axes.titlesize": 9,
            "axes.labelsize": 9,
            "legend.fontsize": 8,
            "xtick.labelsize": 8,
            "ytick.labelsize": 8,
            "figure.dpi": 100,
            "axes.grid": True,
            "grid.alpha": 0.3,
        }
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
                             spaceAfter=8),
        "h2": ParagraphStyle("h2", parent=base, fontName=FONT_BOLD, fontSize=11.5, leading=15, spaceBefore=8,
                             spaceAfter=5),
        "h3": ParagraphStyle("h3", parent=base, fontName=FONT_BOLD, fontSize=10, leading=13, spaceBefore=6,
                             spaceAfter=3),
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

    def __init__(self, *, footer: str) -> None:
        _register_fonts()
        configure_matplotlib()
        self.footer = footer
        self.styles = _styles()
        self._drawings: dict[int, object] = {}

    # -- blocks → flowables ----------------------------------------------------------------------

    def _paragraph(self, text: str, style: str = "body") -> Paragraph:
        return Paragraph(text, self.styles[style])

    def _svg_drawing(self, key: int, make_svg) -> object:
        if key not in self._drawings:
            self._drawings[key] = svg2rlg(io.BytesIO(make_svg()))
        return self._drawings[key]

    @staticmethod
    def _scaled(drawing, width: float):
        scale = min(1.0, width / drawing.width) if drawing.width else 1.0
        return _ScaledDrawing(drawing, scale)

    def _figure(self, block: Figure) -> list[Flowable]:
        def make_svg() -> bytes:
            buffer = io.BytesIO()
            block.figure.savefig(buffer, format="svg", bbox_inches="tight")
            return buffer.getvalue()

        drawing = self._svg_drawing(id(block), make_svg)
        target = TEXT_WIDTH * block.width
        scale = target / drawing.width
        scaled = _ScaledDrawing(drawing, scale)
        items: list[Flowable] = [scaled]
        if block.caption:
            items.append(self._paragraph(block.caption, "caption"))
        return [KeepTogether(items)]

    def _math(self, block: Math) -> list[Flowable]:
        def make_svg() -> bytes:
            buffer = io.BytesIO()
            properties = matplotlib.font_manager.FontProperties(size=block.font_size)
            matplotlib.mathtext.math_to_image(f"${block.latex}$", buffer, prop=properties, format="svg")
            return buffer.getvalue()

        drawing = self._svg_drawing(id(block), make_svg)
        label_width = 2.2 * cm if block.label else 0.0
        available = TEXT_WIDTH - label_width - 0.5 * cm
        scaled = self._scaled(drawing, available)
        if not block.label:
            return [Spacer(1, 2), scaled, Spacer(1, 4)]
        table = PlatypusTable(
            [[scaled, self._paragraph(block.label, "small")]],
            colWidths=[TEXT_WIDTH - label_width, label_width],
        )
        table.setStyle(TableStyle([("VALIGN", (0, 0), (-1, -1), "MIDDLE"), ("LEFTPADDING", (0, 0), (-1, -1), 0)]))
        return [table, Spacer(1, 3)]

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
        items: list[Flowable] = [table]
        if block.caption:
            items.append(self._paragraph(block.caption, "caption"))
        else:
            items.append(Spacer(1, 8))
        # Short tables are kept on one page with their caption; long ones split, repeating the header.
        return [KeepTogether(items)] if len(block.rows) <= 18 else items

    def _blocks(self, blocks: Sequence[Block], numbering: list[int], layout: _Layout,
                toc: list[tuple[int, str, str]]) -> list[Flowable]:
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
        that may print pages of anchors), then the sections. Returns the bytes and the layout."""
        layout = _Layout(pages={}, page_count=0)
        for _ in range(MAX_PASSES):
            pdf, new_layout = self._build_once(front, summary, sections, layout)
            stable = new_layout.pages == layout.pages and new_layout.page_count == layout.page_count
            layout = new_layout
            if stable:
                return pdf, layout
        raise RuntimeError("page references did not settle after several passes")

    def _build_once(self, front, summary, sections, layout: _Layout) -> tuple[bytes, _Layout]:
        buffer = io.BytesIO()
        document = _Document(
            buffer,
            footer=self.footer,
            page_count=layout.page_count,
            pagesize=A4,
            leftMargin=MARGIN,
            rightMargin=MARGIN,
            topMargin=MARGIN,
            bottomMargin=MARGIN,
            title="qtoolkit validation report",
            author="qtoolkit",
            invariant=1,
        )
        numbering = [0]
        toc_entries: list[tuple[int, str, str]] = []
        body: list[Flowable] = []
        summary_blocks = summary(layout)
        body.extend(self._blocks(summary_blocks, numbering, layout, toc_entries))
        for _title, blocks in sections:
            body.extend(self._blocks(blocks, numbering, layout, toc_entries))
        story: list[Flowable] = self._blocks(front, [0], layout, [])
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
        return buffer.getvalue(), _Layout(pages=dict(document.marker_pages), page_count=document.page)


class _ScaledDrawing(Flowable):
    """A reportlab Drawing drawn at a scale (svglib's drawings are in points)."""

    def __init__(self, drawing, scale: float) -> None:
        super().__init__()
        self.drawing = drawing
        self.scale = scale
        self.width = drawing.width * scale
        self.height = drawing.height * scale
        self.hAlign = "CENTER"

    def wrap(self, available_width, available_height):
        return self.width, self.height

    def draw(self) -> None:
        from reportlab.graphics import renderPDF

        self.canv.saveState()
        self.canv.scale(self.scale, self.scale)
        renderPDF.draw(self.drawing, self.canv, 0, 0)
        self.canv.restoreState()


def _cell_markup(text: str) -> str:
    """Escape a table cell, keeping a few inline tags that tables use for emphasis."""
    escaped = escape(text)
    for tag in ("b", "i", "sub", "super"):
        escaped = escaped.replace(f"&lt;{tag}&gt;", f"<{tag}>").replace(f"&lt;/{tag}&gt;", f"</{tag}>")
    return escaped

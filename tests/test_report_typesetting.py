"""How the typesetting gets its figures: sizes without waiting for their PDFs, pages drawn as Form
XObjects, and the same bytes for the same blocks."""

from __future__ import annotations

import io
import zlib

import pytest
from matplotlib.figure import Figure as MplFigure
from pypdf import PdfReader

from qtoolkit.report import render
from qtoolkit.report.blocks import Figure, Heading, Math, Text
from qtoolkit.report.figure_pdf import FigurePrinter, figure_box, figure_pdf, figure_style, pdf_box
from qtoolkit.report.render import PdfRenderer


def _figure(figsize, layout: str | None) -> MplFigure:
    figure = MplFigure(figsize=figsize, layout=None if layout == "tight_layout" else layout)
    axes = figure.add_subplot()
    axes.plot([0, 1, 2], [0, 1, 4])
    axes.set_xlabel("time t [s]")
    if layout == "tight_layout":  # leaves a placeholder engine: saved uncropped, at its size
        figure.tight_layout()
    return figure


#: Sizes whose × 72 pt is not what the saved page says (72 × 6.2 = 446.40000000000003, the page
#: says 446.4), as the report's figures have them (1.9 × 2 + 0.6 is one).
ROUNDED_SIZES = [(7.0, 6.2), (7.4, 4.1), (7.0, 1.9 * 2 + 0.6), (3.5, 2.1)]


@pytest.mark.parametrize("layout", ["constrained", "tight_layout"])
@pytest.mark.parametrize("figsize", ROUNDED_SIZES)
def test_a_figure_with_a_layout_engine_gives_its_saved_page_size_to_the_bit(figsize, layout) -> None:
    with figure_style():
        figure = _figure(figsize, layout)
        box = figure_box(figure)
        assert box == pdf_box(figure_pdf(figure))  # exact: the layout must not move by a bit
    assert box != (72 * figsize[0], 72 * figsize[1])  # the rounding matters


def test_a_figure_without_a_layout_engine_is_cropped_so_its_size_needs_its_pdf() -> None:
    with figure_style():
        figure = _figure((6.0, 5.2), None)
        assert figure_box(figure) is None
        assert FigurePrinter(background=False).box(figure) == pdf_box(figure_pdf(figure))
        assert pdf_box(figure_pdf(figure))[0] < 72 * 6.0  # cropped


class _WatchedPrinter(FigurePrinter):
    """Records, for each figure whose PDF is asked for, whether a drawing pass asked."""

    def __init__(self) -> None:
        super().__init__(background=False)
        self.asked: list[tuple[str, bool]] = []

    def pdf(self, figure):
        self.asked.append((figure.get_label(), render._Drawable.drawing_enabled))
        return super().pdf(figure)


def _document(*figures: MplFigure):
    blocks = [Heading("Figures"), Text("A paragraph before the figures."),
              Math(r"\dot{y}_1 = \frac{y_2}{c_1 + c_2}", label="(9)")]
    blocks += [Figure(figure, caption=f"Figure {figure.get_label()}.") for figure in figures]
    return {"front": [Text("Title", "title")], "summary": [Text("Summary.")], "sections": [("Figures", blocks)]}


def test_the_layout_pass_waits_only_for_the_pdfs_of_cropped_figures() -> None:
    with figure_style():
        constrained, cropped = _figure((5.0, 3.0), "constrained"), _figure((5.0, 3.0), None)
        constrained.set_label("constrained")
        cropped.set_label("cropped")
        printer = _WatchedPrinter()
        PdfRenderer(footer="test", figures=printer).render(**_document(constrained, cropped))
    assert ("constrained", False) not in printer.asked, "the layout pass waited for a figure it did not need"
    assert ("constrained", True) in printer.asked and ("cropped", False) in printer.asked


def test_a_figure_is_drawn_as_a_form_xobject_of_its_own_unparsed_page() -> None:
    with figure_style():
        figure = _figure((5.0, 3.0), "constrained")
        data = figure_pdf(figure)
        pdf, _layout = PdfRenderer(footer="test", figures=FigurePrinter(background=False)).render(**_document(figure))
    figure_page = PdfReader(io.BytesIO(data)).pages[0]
    pages = [page for page in PdfReader(io.BytesIO(pdf)).pages if "/XObject" in page["/Resources"]
             and "/Figure1" in page["/Resources"]["/XObject"]]
    assert len(pages) == 1
    form = pages[0]["/Resources"]["/XObject"]["/Figure1"].get_object()
    assert (form["/Subtype"], [float(value) for value in form["/BBox"]]) == ("/Form", [0, 0, *pdf_box(data)])
    original = figure_page["/Contents"].get_object()
    assert form["/Filter"] == original["/Filter"] == "/FlateDecode"
    assert zlib.decompress(form._data) == zlib.decompress(original._data)  # copied, never rewritten
    assert sorted(form["/Resources"]["/Font"]) == sorted(figure_page["/Resources"]["/Font"])
    assert "time t [s]" in pages[0].extract_text()  # the figure's text is still the page's


def test_the_same_blocks_give_the_same_bytes() -> None:
    with figure_style():
        figures = (_figure((5.0, 3.0), "constrained"), _figure((4.0, 3.0), None))
        first, second = (PdfRenderer(footer="test", figures=FigurePrinter(background=False)).render(
            **_document(*figures))[0] for _build in range(2))
    assert first == second

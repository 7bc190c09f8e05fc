"""A rebuild of the same document typesets in one pass from the last build's final pass input, and
gives the same bytes; a wrong or stale input is detected and the passes start over; the entries
are signed, checked and pruned (the style of tests/test_report_formula_cache.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from matplotlib.figure import Figure as MplFigure

from qtoolkit.core import cache_integrity
from qtoolkit.report import layout_memo
from qtoolkit.report.blocks import Anchor, Figure, Heading, PageBreak, Text
from qtoolkit.report.builder import _document_parts
from qtoolkit.report.figure_pdf import FigurePrinter, figure_style
from qtoolkit.report.layout_memo import MAGIC, document_key, recall, remember
from qtoolkit.report.render import PassInput, PdfRenderer

#: A key this test's "installation" signs with (the real one is never read).
KEY = bytes(range(32))


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch) -> Path:
    monkeypatch.setenv("QTOOLKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("QTOOLKIT_NO_CACHE", raising=False)
    monkeypatch.setattr(layout_memo, "installation_key", lambda: KEY)
    monkeypatch.setattr(cache_integrity, "_warned", set())
    return tmp_path / "cache"


def _figure(height: float = 3.0) -> MplFigure:
    figure = MplFigure(figsize=(5.0, height), layout="constrained")
    figure.add_subplot().plot([0, 1, 2], [0, 1, 4])
    return figure


def _document(figure: MplFigure) -> dict:
    """Page references that depend on the layout (the summary prints the anchors' pages)."""
    def summary(layout) -> list:
        return [Text(f"The evidence is on page {layout.pages.get('evidence', '?')} of {layout.page_count}.")]

    blocks = [Heading("Evidence"), *(Text(f"Paragraph {index} of the argument. " * 12) for index in range(30)),
              Anchor("evidence"), Figure(figure, caption="The evidence."), PageBreak(), Text("The end.")]
    return {"front": [Text("Title", "title")], "summary": summary, "sections": [("Evidence", blocks)]}


def _render(document: dict, start: PassInput | None = None) -> tuple[bytes, PassInput, int]:
    renderer = PdfRenderer(footer="test", figures=FigurePrinter(background=False))
    passes = []
    build_once = renderer._build_once

    def counted(*arguments, **keywords):
        passes.append(keywords["draw"])
        return build_once(*arguments, **keywords)

    renderer._build_once = counted
    pdf, _layout = renderer.render(**document, start=start)
    return pdf, renderer.final_input, len(passes)


def test_the_final_input_typesets_the_same_document_in_one_pass_to_the_same_bytes() -> None:
    with figure_style():
        document = _document(_figure())
        scratch, final, passes = _render(document)
        again, final_again, one = _render(document, start=final)
    assert passes >= 2 and one == 1
    assert again == scratch and final_again == final
    assert final.pages["evidence"] > 1 and final.page_count >= final.pages["evidence"]


@pytest.mark.parametrize("wrong", ["another page", "another page count"])
def test_a_wrong_input_is_detected_and_the_passes_start_over(wrong: str) -> None:
    with figure_style():
        document = _document(_figure())
        scratch, final, _passes = _render(document)
        start = {
            "another page": PassInput({**final.pages, "evidence": final.pages["evidence"] + 1}, final.page_count,
                                      final.deferred),
            "another page count": PassInput(final.pages, final.page_count + 3, final.deferred),
        }[wrong]
        pdf, final_again, passes = _render(document, start=start)
    assert (pdf, final_again) == (scratch, final) and passes >= 3


def test_the_document_key_follows_every_block_and_every_figure_size() -> None:
    printer = FigurePrinter(background=False)
    renderer = PdfRenderer(footer="test", figures=printer)
    with figure_style():
        figure, taller = _figure(), _figure(3.5)
        base = _document(figure)
        keys = {document_key(_document_parts(document, (), (), renderer, printer)) for document in (
            base, base, _document(taller),
            {**base, "front": [Text("Another title", "title")]},
            {**base, "sections": [("Evidence", [*base["sections"][0][1], Text("One more line.")])]},
        )}
    assert len(keys) == 4  # the first two are the same document


def test_an_entry_is_remembered_recalled_and_checked(cache: Path, capsys) -> None:
    start = PassInput({"evidence": 3, "heading-1": 2}, 7, frozenset({2}))
    key, other = "a" * 64, "b" * 64
    assert recall(key) is None
    remember(key, start)
    assert recall(key) == start and recall(other) is None
    (entry,) = sorted(cache.glob("layouts-*/layout-*.json"))
    assert entry.read_bytes().startswith(MAGIC)
    entry.write_bytes(cache_integrity.signed_entry(b"\0" * 32, MAGIC, entry.name,
                                                   entry.read_bytes()[len(MAGIC) + cache_integrity.TAG_BYTES:]))
    assert recall(key) is None and not entry.exists()
    warnings = [line for line in capsys.readouterr().err.splitlines() if "layout cache entry" in line]
    assert len(warnings) == 1


def test_at_most_max_entries_are_kept(cache: Path, monkeypatch) -> None:
    monkeypatch.setattr(layout_memo, "MAX_ENTRIES", 2)
    for index in range(4):
        remember(str(index) * 64, PassInput({}, index + 1, frozenset()))
    assert len(list(cache.glob("layouts-*/layout-*.json"))) == 2
    assert recall("3" * 64) == PassInput({}, 4, frozenset())

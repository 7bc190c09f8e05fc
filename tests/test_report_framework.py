"""The report's machinery on small synthetic sections: typesetting, page references, atomicity."""

from __future__ import annotations

import datetime
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.figure import Figure as MplFigure
from pypdf import PdfReader

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.builder import build_report
from qtoolkit.report.context import Section
from qtoolkit.report.figure_pdf import FigurePrinter, figure_pdf, figure_style

DATE = datetime.date(2026, 1, 1)


def _quiet(_line: str) -> None:
    pass


def _figure() -> MplFigure:
    figure = MplFigure(figsize=(4, 2))
    axes = figure.add_subplot()
    axes.plot([0, 1, 2], [0, 1, 4])
    axes.set_xlabel("t [s]")
    axes.set_ylabel("x1 [rad]")
    return figure


def _section(key: str, verdict: str = "holds") -> Section:
    def build(_context) -> SectionOutput:
        return SectionOutput(
            blocks=[
                Heading(f"Section {key}"),
                Text("A paragraph with θ, ζ and ẋ."),
                Anchor(f"{key}-evidence"),
                Table(header=("a", "b"), rows=(("1", "2"), ("3", "4"))),
                Math(r"\dot{y}_1 = \frac{y_2}{c_1 + c_2 + 2 c_3 \cos y_3}", label="(9)"),
                Figure(_figure(), caption="A figure."),
            ],
            claims=[Claim(f"claim_{key}", f"statement {key}", verdict, f"reason {key}", f"{key}-evidence")],
        )

    return Section(key, f"Section {key}", build)


def _text(path: Path) -> str:
    return "\n".join(page.extract_text() for page in PdfReader(str(path)).pages)


def test_sections_claims_and_page_references_are_typeset(tmp_path: Path) -> None:
    out = tmp_path / "report.pdf"
    result = build_report(out, sections=[_section("one"), _section("two", "fails")], progress=_quiet, date=DATE)
    text = _text(out)
    assert result.page_count == len(PdfReader(str(out)).pages)
    for expected in ("Summary of claims", "Contents", "statement one", "statement two", "Section one", "fails"):
        assert expected in text
    assert f"page 1 of {result.page_count}" in text


def test_a_failing_section_is_named_and_nothing_is_written(tmp_path: Path) -> None:
    def broken(_context) -> SectionOutput:
        raise ZeroDivisionError("boom")

    out = tmp_path / "report.pdf"
    with pytest.raises(ComputationFailed, match="section 'Broken' failed: ZeroDivisionError: boom"):
        build_report(out, sections=[_section("one"), Section("broken", "Broken", broken)], progress=_quiet, date=DATE)
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_build_leaves_the_previous_report_untouched(tmp_path: Path) -> None:
    def interrupted(_context) -> SectionOutput:
        raise KeyboardInterrupt

    out = tmp_path / "report.pdf"
    out.write_bytes(b"previous report")
    with pytest.raises(KeyboardInterrupt):
        build_report(out, sections=[_section("one"), Section("stop", "Stop", interrupted)], progress=_quiet, date=DATE)
    assert out.read_bytes() == b"previous report"
    assert [path.name for path in tmp_path.iterdir()] == ["report.pdf"]


def test_a_claim_without_its_anchor_is_refused(tmp_path: Path) -> None:
    def dangling(_context) -> SectionOutput:
        return SectionOutput(blocks=[Heading("x")], claims=[Claim("c", "s", "holds", "r", "nowhere")])

    with pytest.raises(ComputationFailed, match="missing anchor"):
        build_report(tmp_path / "r.pdf", sections=[Section("d", "D", dangling)], progress=_quiet, date=DATE)


@pytest.mark.parametrize("name", ["report.txt", "missing-dir-is-fine/report.pdf"])
def test_output_path_checks(tmp_path: Path, name: str) -> None:
    out = tmp_path / name
    if out.suffix != ".pdf":
        with pytest.raises(InputError, match="must end in .pdf"):
            build_report(out, sections=[], progress=_quiet, date=DATE)
    else:
        build_report(out, sections=[_section("one")], progress=_quiet, date=DATE)
        assert out.exists()


def test_unwritable_out_fails_with_one_line_and_exit_2(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    completed = subprocess.run(
        [sys.executable, "-m", "qtoolkit", "report", "--quick", "--out", str(blocker / "report.pdf")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert completed.returncode == 2
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert "cannot write the report" in lines[0]
    assert "Traceback" not in completed.stderr


def test_a_figure_saved_in_the_background_is_byte_identical_to_one_saved_in_place() -> None:
    with figure_style():
        figure = _figure()
        in_place = figure_pdf(figure)
        with FigurePrinter() as printer:
            printer.submit([figure])
            background = printer.pdf(figure)
            workers = list(printer._executor._processes.values())
            assert printer.pdf(figure) is background  # saved once
        assert all(not process.is_alive() for process in workers)
        assert FigurePrinter(background=False).pdf(figure) == in_place
    assert background.startswith(b"%PDF") and background == in_place


def test_an_interrupt_swallowed_inside_a_section_still_stops_the_build(tmp_path: Path) -> None:
    """Ctrl-C that lands in code which catches KeyboardInterrupt (as a Python callback run from
    compiled code can) still ends the build at the section's end, and nothing is written."""
    import os
    import signal
    import time

    def swallowing(_context) -> SectionOutput:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        return SectionOutput(blocks=[Heading("Swallowing")])

    out = tmp_path / "report.pdf"
    previous = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        build_report(out, sections=[Section("swallow", "Swallowing", swallowing), _section("after")],
                     progress=_quiet, date=DATE)
    assert not out.exists()
    assert signal.getsignal(signal.SIGINT) is previous

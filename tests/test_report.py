"""The quick validation report, built for real: contents, determinism, interruption.

Building the quick report takes about a minute on the project's 2-core machine, so the two
builds the determinism test needs are made once for the module.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pypdf import PdfReader

from qtoolkit.checks.display import readable
from qtoolkit.core.verdicts import VERDICTS
from qtoolkit.report import front_matter, registry
from qtoolkit.report.builder import build_report
from qtoolkit.report.render import MAX_EMPTY_FRACTION

pytestmark = pytest.mark.slow


def _quiet(_line: str) -> None:
    pass


def _text(path: Path) -> str:
    return "\n".join(page.extract_text() for page in PdfReader(str(path)).pages)


@pytest.fixture(scope="module")
def two_quick_reports(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reports")
    results = [build_report(folder / f"report-{index}.pdf", quick=True, seed=3, progress=_quiet) for index in (0, 1)]
    return results


def test_the_text_of_the_run_and_study_sections_has_no_code(two_quick_reports) -> None:
    """test_report_front's scan for code in typeset text (which builds the symbolic sections in full
    mode) over this module's whole quick report: the sections of runs and studies have the same
    text in both modes (the full mode adds rows and states), so their integrators, cross-check,
    criteria and table columns are in words or typeset, not as the code names them."""
    from test_report_front import STUDY_SECTIONS, _code_in

    text = _text(two_quick_reports[0].path)
    for section in registry.SECTIONS:
        if section.key in STUDY_SECTIONS:
            assert section.title in text, section.title
    problems = _code_in(text)
    assert not problems, problems[:10]


def test_every_section_and_claim_is_present_with_a_verdict(two_quick_reports) -> None:
    result = two_quick_reports[0]
    text = _text(result.path)
    for section in registry.SECTIONS:
        assert section.title in text, section.title
    # The summary starts at its count sentence (the table of contents names it too).
    start = text.index("claims checked.")
    summary = text[start: text.index(registry.SECTIONS[0].title, start)]
    flat = " ".join(summary.split())
    verdict_pattern = "|".join(sorted((re.escape(verdict) for verdict in VERDICTS), key=len, reverse=True))
    assert len(result.claims) >= 40
    compact = flat.replace(" ", "")
    for claim in result.claims:
        # Rows name a claim by its statement, typeset (subscripts, ℓ); a cell wraps, so compare
        # without whitespace, on the first words.
        shown = re.sub(r"<[^>]*>", "", readable(claim.statement)).replace(" ", "")
        assert shown[:40] in compact, claim.statement
        assert claim.verdict in VERDICTS
    assert len(re.findall(verdict_pattern, flat)) >= len(result.claims)


def test_the_findings_page_follows_the_title_and_names_every_topic(two_quick_reports) -> None:
    result = two_quick_reports[0]
    pages = [page.extract_text() for page in PdfReader(str(result.path)).pages]
    assert "Findings" in [line.strip() for line in pages[1].splitlines()[:3]], pages[1][:200]
    joined = "\n".join(pages[1:])
    # The findings, before the table of contents, whitespace collapsed (a page reference may wrap).
    second_page = " ".join(joined[: joined.index("\nContents\n")].split())
    shown = front_matter.selected_findings(result.findings)
    assert 6 <= len(shown) <= front_matter.MAX_FINDINGS
    bands = {finding.rank // front_matter.RANK_BAND for finding in result.findings
             if finding.rank < front_matter.TOPIC_RANKS_END}
    assert bands <= {finding.rank // front_matter.RANK_BAND for finding in shown}
    for finding in shown:
        assert f"(page {result.pages[finding.anchor]})" in second_page


def test_no_page_is_more_than_a_third_empty_except_before_a_major_part(two_quick_reports) -> None:
    result = two_quick_reports[0]
    assert len(result.page_fill) == result.page_count
    empty = [(page.page, round(page.used, 2)) for page in result.page_fill
             if page.used < 1 - MAX_EMPTY_FRACTION and not page.before_major_part and page.page != result.page_count]
    assert not empty, empty


def test_figures_are_numbered_one_after_another(two_quick_reports) -> None:
    text = _text(two_quick_reports[0].path)
    numbers = [int(number) for number in re.findall(r"(?m)^Figure (\d+)\. ", text)]
    assert numbers and numbers == list(range(1, len(numbers) + 1))


def test_the_same_seed_gives_the_same_numbers(two_quick_reports) -> None:
    first, second = (_text(result.path) for result in two_quick_reports)
    number = re.compile(r"[-−+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
    assert number.findall(first) == number.findall(second)
    assert first == second


def test_pages_are_numbered_with_the_total(two_quick_reports) -> None:
    result = two_quick_reports[0]
    reader = PdfReader(str(result.path))
    assert len(reader.pages) == result.page_count
    last = reader.pages[-1].extract_text()
    assert f"page {result.page_count} of {result.page_count}" in last


def test_an_interrupted_build_leaves_no_file_and_keeps_the_previous_one(tmp_path: Path) -> None:
    out = tmp_path / "validation-report.pdf"
    out.write_bytes(b"the previous report")
    process = subprocess.Popen(
        [sys.executable, "-m", "qtoolkit", "report", "--quick", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Wait until the build is under way (its first progress line), then press Ctrl-C.
    assert process.stderr is not None
    first_line = process.stderr.readline()
    assert "qtoolkit report" in first_line
    time.sleep(3.0)
    process.send_signal(signal.SIGINT)
    _stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr
    assert "Traceback" not in stderr
    assert out.read_bytes() == b"the previous report"
    assert sorted(path.name for path in tmp_path.iterdir()) == ["validation-report.pdf"]


def test_the_text_equals_the_golden_report(two_quick_reports) -> None:
    """The quick report for seed 3 says what it said before the restructure (see
    :func:`capture.normalised_report_text` for what is masked).

    Exact on the machine the golden text was made on. On another processor (other vector units
    can change the last digits of chaotic batch runs) only the words are compared, numbers masked,
    and the test says so.
    """
    import sys as _sys

    _sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
    import capture

    golden_machine, golden = (capture.HERE / "report_quick_seed3.txt").read_text().split("\n", 1)
    assert capture.REPORT_SEED == 3  # the seed of the module's fixture
    text = capture.normalised_report_text(_text(two_quick_reports[0].path))
    golden = capture.normalised_report_text(golden)
    if golden_machine == f"machine: {capture.machine()}":
        assert text == golden
    else:
        import warnings

        warnings.warn(f"golden report made on {golden_machine}, this is {capture.machine()}: comparing words only")
        number = re.compile(r"[-−+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")
        assert number.sub("N", text) == number.sub("N", golden), f"words differ (golden made on {golden_machine})"

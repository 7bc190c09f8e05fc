"""The report a reader trusts at a glance: findings first, two summary tables, one verdict per claim,
typeset mathematics, numbered figures, full pages, conclusions and the reproducibility block.

The synthetic builds take a few seconds; the scan of the full-mode text of the report's own
sections (conventions to eigenvalues) builds them once for real (about a minute, marked slow).
"""

from __future__ import annotations

import datetime
import re
from pathlib import Path

import pytest
from matplotlib.figure import Figure as MplFigure
from pypdf import PdfReader

from qtoolkit.checks.display import formula_markup, readable, report_latex
from qtoolkit.core.errors import ComputationFailed
from qtoolkit.report import front_matter
from qtoolkit.report.blocks import Anchor, Claim, Figure, Finding, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.builder import build_report
from qtoolkit.report.context import Section
from qtoolkit.report.render import MAX_EMPTY_FRACTION, PdfRenderer, column_widths

DATE = datetime.date(2026, 1, 1)
#: The sections this test file holds to "no code in the typeset text" (the others' text is theirs).
TYPESET_SECTIONS = ("conventions", "crosscheck", "paper_claims", "sweep", "zeta", "involutivity", "eigenvalues")
#: The sections of runs and studies, held to the same (their text and tables name integrators,
#: criteria and table columns: Drake's runge_kutta5, SciPy's solve_ivp, zero_order_hold, t_up, k_e);
#: scanned in test_report.py, over the quick report that module builds anyway.
STUDY_SECTIONS = ("simulations", "comparison", "doa", "gains", "robustness")
#: What code looks like in typeset text: powers and products written with stars, snake_case
#: identifiers (runge_kutta5, solve_ivp, t_up, k_e, observation_1), Greek letters spelt out, square
#: roots as calls, a call with empty parentheses (``simulate()``) and a dotted call (``np.mod(``).
CODE_PATTERNS = {
    "power": re.compile(r"\*\*"),
    "product": re.compile(r"[\w)]\s?\*\s?[\w(]"),
    "snake_case": re.compile(r"(?<![\w/.-])[A-Za-z][A-Za-z0-9]*_[A-Za-z0-9_]+(?![\w/-]*\.(?:toml|urdf|py)\b)"),
    "spelt-out Greek": re.compile(r"\b(?:Delta|Phi|phi|psi|zeta|gamma|lambda|theta|sigma|pi)\d*\b"),
    "call of sqrt": re.compile(r"\bsqrt\("),
    "empty call": re.compile(r"\b[A-Za-z]\w*\(\)"),
    "dotted call": re.compile(r"\b[a-z]\w*\.[A-Za-z_]\w*\("),
}


@pytest.mark.parametrize(("text", "pattern"), [
    ("runge_kutta5 (error-controlled, accuracy 1e-09)", "snake_case"),
    ("each checked against solve_ivp", "snake_case"),
    ("RK4, h = 0.002 s, zero_order_hold control", "snake_case"),
    ("t_up [s]", "snake_case"),
    ("k_e = 5", "snake_case"),
    ("x**2", "power"),
    ("m2*g*lc2", "product"),
    ("as simulate() does", "empty call"),
    ("the wrap np.mod(x, 2π)", "dotted call"),
])
def test_the_code_patterns_catch_code(text: str, pattern: str) -> None:
    assert CODE_PATTERNS[pattern].search(text)


@pytest.mark.parametrize("text", [
    "Drake's fifth-order Runge–Kutta integrator (error-controlled, accuracy 1e-09, max step 0.01 s)",
    "ΔV = V(upright) − V(hanging)", "Energy E(t) of the arm", "time to upright [s]", "file quotient_paper_section2.toml",
    "k<sub>e</sub> and x1 mod 2π", "ends at (−0.71, 1.66)", "(qtoolkit.control.spong)",
])
def test_the_code_patterns_pass_mathematics_and_words(text: str) -> None:
    assert not [name for name, pattern in CODE_PATTERNS.items() if pattern.search(text)]


def _quiet(_line: str) -> None:
    pass


def _text(path: Path) -> str:
    return "\n".join(page.extract_text() for page in PdfReader(str(path)).pages)


def _page_texts(path: Path) -> list[str]:
    return [page.extract_text() for page in PdfReader(str(path)).pages]


def _figure(height: float = 2.0) -> MplFigure:
    figure = MplFigure(figsize=(5, height))
    axes = figure.add_subplot()
    axes.plot([0, 1, 2], [0, 1, 4])
    return figure


def _section(key: str, *, findings=(), claims=(), figures: int = 0, caption: str = "A figure.") -> Section:
    def build(_context) -> SectionOutput:
        blocks = [Heading(f"Section {key}"), Anchor(f"{key}-evidence"), Text(f"What {key} shows.")]
        for number in range(figures):
            blocks.append(Figure(_figure(), caption=f"{caption} ({key}, {number})" if caption else ""))
        return SectionOutput(blocks=blocks, claims=list(claims), findings=list(findings))

    return Section(key, f"Section {key}", build)


# -- the findings page --------------------------------------------------------------------------------


def test_the_findings_page_covers_every_band_then_the_best_ranked() -> None:
    ranks = (10, 12, 16, 20, 26, 30, 31, 40, 42, 44, 50, 52, 60, 61, 65, 75, 95)
    findings = tuple(Finding(f"finding {rank}", "a", rank) for rank in ranks)
    chosen = [finding.rank for finding in front_matter.selected_findings(findings)]
    assert len(chosen) == front_matter.MAX_FINDINGS
    assert chosen == sorted(chosen)
    assert {rank // front_matter.RANK_BAND for rank in chosen} >= {1, 2, 3, 4, 5, 6}  # every topic
    assert 75 not in chosen and 95 not in chosen  # details only when there is room


def test_findings_come_right_after_the_title_with_their_pages(tmp_path: Path) -> None:
    findings = [Finding(f"Result number {rank} of this run.", "two-evidence", rank) for rank in (14, 33, 61)]
    claims = [Claim("claim_two", "A claim of the paper", "fails", "because", "two-evidence")]
    result = build_report(tmp_path / "r.pdf", sections=[_section("one"), _section("two", findings=findings,
                                                                                     claims=claims)],
                          progress=_quiet, date=DATE)
    pages = _page_texts(result.path)
    assert "Findings" in pages[1] and "Contents" in pages[2]  # page 2, before the contents
    positions = [pages[1].index(f"Result number {rank}") for rank in (14, 33, 61)]
    assert positions == sorted(positions)
    evidence_page = result.pages["two-evidence"]
    assert pages[1].count(f"(page {evidence_page})") == 3
    assert tuple(result.findings) == tuple(findings)


def test_a_finding_must_point_at_a_placed_anchor_and_known_claims(tmp_path: Path) -> None:
    with pytest.raises(ComputationFailed, match="missing anchor"):
        build_report(tmp_path / "r.pdf", sections=[_section("one", findings=[Finding("x", "nowhere", 10)])],
                     progress=_quiet, date=DATE)
    with pytest.raises(ComputationFailed, match="unknown claims"):
        build_report(tmp_path / "r.pdf",
                     sections=[_section("one", findings=[Finding("x", "one-evidence", 10, claims=("ghost",))])],
                     progress=_quiet, date=DATE)


# -- the summary ---------------------------------------------------------------------------------------


def test_the_summary_has_the_papers_claims_and_the_toolkits_checks_in_two_tables(tmp_path: Path) -> None:
    claims = [
        Claim("p1", "Paper claim alpha", "holds", "r", "one-evidence", origin="paper"),
        Claim("t1", "Toolkit check beta", "fails", "r", "one-evidence", origin="toolkit"),
        Claim("p2", "Paper claim three", "holds with qualification", "r", "one-evidence", origin="paper"),
    ]
    result = build_report(tmp_path / "r.pdf", sections=[_section("one", claims=claims)], progress=_quiet, date=DATE)
    text = _text(result.path)
    summary = text[text.index("claims checked"):]
    paper, toolkit = summary.index("The paper's claims\n"), summary.index("The toolkit's own checks\n")
    assert paper < summary.index("Paper claim alpha") < summary.index("Paper claim three") < toolkit
    assert toolkit < summary.index("Toolkit check beta")
    assert "p1" not in summary.split("Section one")[0].split()  # rows by their statements, not ids


def test_a_claim_of_unknown_origin_is_refused() -> None:
    with pytest.raises(ValueError, match="origin"):
        Claim("c", "s", "holds", "r", "a", origin="reviewer")


def test_one_verdict_per_equation_in_section_iii() -> None:
    """Section III's table and the summary show the same verdict: qualified where a reading fails."""
    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.report.context import ReportContext
    from qtoolkit.report.sections import sweep

    context = ReportContext(seed=0, quick=True, params=AcrobotParams.table1(), date=DATE, progress=_quiet)
    output = sweep.build(context)
    table = next(block for block in output.blocks if isinstance(block, Table) and block.header[0] == "equation")
    assert [row[1] for row in table.rows] == [claim.verdict for claim in output.claims]
    report = context.cached("equations", lambda: None)
    qualified = [check.id for check in report.checks if check.verdict == "holds" and check.failing_readings]
    assert qualified, "some printed equation holds only under its main premise"
    verdicts = {claim.id: claim.verdict for claim in output.claims}
    assert all(verdicts[identifier] == "holds with qualification" for identifier in qualified)
    headings = [block.text for block in output.blocks if isinstance(block, Heading)]
    assert not any(re.search(r"\beq\d+_|_", re.sub(r"<[^>]*>", "", heading)) for heading in headings), headings


# -- figures --------------------------------------------------------------------------------------------


def test_figures_are_numbered_in_reading_order(tmp_path: Path) -> None:
    result = build_report(tmp_path / "r.pdf", sections=[_section("one", figures=2), _section("two", figures=1)],
                          progress=_quiet, date=DATE)
    text = " ".join(_text(result.path).split())
    positions = [text.index(f"Figure {number}. A figure. ({key}, {index})")
                 for number, (key, index) in enumerate((("one", 0), ("one", 1), ("two", 0)), start=1)]
    assert positions == sorted(positions)


def test_a_figure_without_a_caption_is_refused_naming_its_section(tmp_path: Path) -> None:
    with pytest.raises(ComputationFailed, match="section 'Section bare'.*without a caption"):
        build_report(tmp_path / "r.pdf", sections=[_section("one", figures=1), _section("bare", figures=1, caption="")],
                     progress=_quiet, date=DATE)
    assert list(tmp_path.iterdir()) == []


# -- layout ---------------------------------------------------------------------------------------------


def _fill_problems(fill, page_count) -> list:
    return [page for page in fill
            if page.used < 1 - MAX_EMPTY_FRACTION and not page.before_major_part and page.page != page_count]


def test_no_page_is_left_a_third_empty_by_a_figure_that_does_not_fit(tmp_path: Path) -> None:
    """A paragraph, then a tall figure that does not fit the rest of the page, then more text: the
    figure is drawn a little smaller or the text after it flows first; either way the page is full."""
    def build(_context) -> SectionOutput:
        blocks = [Heading("Floats"), Anchor("floats")]
        for number in range(3):
            blocks += [Text("A long paragraph that fills the top half of a page before the figure. " * 30),
                       Text("A paragraph of text that introduces the figure below. " * 4),
                       Figure(_figure(4.2), caption=f"Tall figure {number}."),
                       *[Text(f"Text after the figure, which may flow before it ({paragraph}). " * 12)
                         for paragraph in range(4)]]
        return SectionOutput(blocks=blocks)

    result = build_report(tmp_path / "r.pdf", sections=[Section("floats", "Floats", build)], progress=_quiet, date=DATE)
    assert result.page_fill and not _fill_problems(result.page_fill, result.page_count)


def test_text_stays_with_the_formula_it_introduces(tmp_path: Path) -> None:
    def build(_context) -> SectionOutput:
        blocks = [Heading("Formulas")]
        for number in range(12):
            blocks += [Text("Filler text. " * 40), Anchor(f"before-{number}"), Text("The formula:"),
                       Math(r"\dot{y}_1 = \frac{y_2}{c_1 + c_2 + 2 c_3 \cos y_3}"), Anchor(f"after-{number}")]
        return SectionOutput(blocks=blocks)

    result = build_report(tmp_path / "r.pdf", sections=[Section("f", "Formulas", build)], progress=_quiet, date=DATE)
    assert all(result.pages[f"before-{number}"] == result.pages[f"after-{number}"] for number in range(12))


def test_table_columns_are_never_narrower_than_their_longest_word() -> None:
    from reportlab.pdfbase.pdfmetrics import stringWidth

    PdfRenderer(footer="x")  # registers the fonts
    rows = [["a", "b"], ["x", "an-unbreakable-identifier-of-some-length"]]
    widths = column_widths((5.0, 1.0), rows, 8.0, 300.0)
    assert widths is not None and abs(sum(widths) - 300.0) < 1e-6
    assert widths[1] >= stringWidth("an-unbreakable-identifier-of-some-length", "DejaVuSans", 8.0)
    assert column_widths((1.0, 1.0), rows, 8.0, 100.0) is None  # cannot fit: the renderer sets it smaller


def test_no_word_is_broken_inside_a_table_cell(tmp_path: Path) -> None:
    word = "holds-with-qualification-and-more"
    def build(_context) -> SectionOutput:
        return SectionOutput(blocks=[Heading("T"), Table(header=("claim", "verdict"), rows=((("text " * 30), word),),
                                                         widths=(10.0, 0.5))])

    result = build_report(tmp_path / "r.pdf", sections=[Section("t", "T", build)], progress=_quiet, date=DATE)
    assert word in _text(result.path).split()


# -- conclusions and reproducibility ------------------------------------------------------------------


def test_conclusions_and_reproducibility_are_computed(tmp_path: Path) -> None:
    claims = [Claim("a", "Section II: alpha", "fails", "r", "one-evidence"),
              Claim("b", "Section IV: beta", "holds", "r", "one-evidence"),
              Claim("c", "toolkit check three", "holds", "r", "one-evidence", origin="toolkit")]
    result = build_report(tmp_path / "r.pdf", sections=[_section("one", claims=claims)], progress=_quiet, date=DATE,
                          command_line="qtoolkit report --quick --seed 7")
    text = _text(result.path)
    conclusions = text[text.rindex("Conclusions"):]
    assert "Of the paper's 2 claims checked here, 1 hold, 1 fail" in " ".join(conclusions.split())
    assert re.search(r"Section II\s+1\s+0\s+0\s+1\s+alpha", conclusions)
    block = " ".join(conclusions[conclusions.index("Reproducibility"):].split())
    assert "qtoolkit report --quick --seed 7" in block
    assert re.search(r"source (commit [0-9a-f]{40} \((working tree as committed|with uncommitted changes)"
                     rf"|{front_matter.NOT_A_GIT_CHECKOUT})", block)
    for name in ("Drake", "Pinocchio", "MuJoCo", "sympy", "numpy", "scipy", "matplotlib", "reportlab", "numba", "dask"):
        assert name in block, name
    assert front_matter.machine_description().split(",")[0] in block
    assert re.search(r"\d+ cores?", block) and "seed 0" in block


def test_a_copy_outside_git_says_so(tmp_path: Path, monkeypatch) -> None:
    import qtoolkit

    package = tmp_path / "qtoolkit"
    package.mkdir()
    (package / "__init__.py").write_text("")
    monkeypatch.setattr(qtoolkit, "__file__", str(package / "__init__.py"))
    assert front_matter.source_revision() == front_matter.NOT_A_GIT_CHECKOUT


def test_the_machine_is_named_as_lscpu_names_it() -> None:
    cpuinfo = Path("/proc/cpuinfo")
    if not cpuinfo.is_file():
        pytest.skip("no /proc/cpuinfo here")
    model = next(line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                 if line.lower().startswith("model name"))
    assert front_matter.machine_description().startswith(model)


def test_the_speed_probe_is_the_least_of_its_timings_of_a_fixed_workload(monkeypatch) -> None:
    """What the benchmarks print beside their figures to compare sessions: seconds, positive, and the
    smallest of the repeats (so one timing disturbed by other work does not count)."""
    from qtoolkit.core import machine

    clock = iter([0.0, 3.0, 10.0, 11.0, 20.0, 22.0])  # timings 3, 1 and 2 s
    monkeypatch.setattr(machine, "SPEED_PROBE_ITERATIONS", 10)
    monkeypatch.setattr(machine.time, "perf_counter", lambda: next(clock))
    assert machine.speed_probe(repeats=3) == 1.0
    monkeypatch.undo()
    probe = machine.speed_probe(repeats=1)
    assert 0.0 < probe < 60.0


# -- mathematics typeset ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("code", "typeset"), [
    ("lc2**2*(m1 - m2)", "ℓ<sub>c2</sub>² (m<sub>1</sub> − m<sub>2</sub>)"),
    ("c2*c4*sin(x1)", "c<sub>2</sub> c<sub>4</sub> sin x<sub>1</sub>"),
    ("-2*zeta(x2) + pi/2", "−2 ζ(x<sub>2</sub>) + π/2"),
    ("(x3 + x4)**(-1)", "(x<sub>3</sub> + x<sub>4</sub>)⁻¹"),
    ("sqrt(c1*c2)", "√(c<sub>1</sub> c<sub>2</sub>)"),
])
def test_formulas_in_code_form_are_typeset(code: str, typeset: str) -> None:
    assert formula_markup(code) == typeset


@pytest.mark.parametrize(("prose", "typeset"), [
    ("printed − derived = lc2**2*(m1 - m2)", "printed − derived = ℓ<sub>c2</sub>² (m<sub>1</sub> − m<sub>2</sub>)"),
    ("Delta1 = span{g, [f, g]} is involutive", "Δ<sub>1</sub> = span{g, [f, g]} is involutive"),
    ("(0, pi, 0, 0) is an equilibrium", "(0, π, 0, 0) is an equilibrium"),
    ("the printed eq9 and eq10 both hold", "the printed eq. (9) and eq. (10) both hold"),
    ("ż4 = f_z4 + g_z4 u", "ż<sub>4</sub> = f<sub>z4</sub> + g<sub>z4</sub> u"),
    ("I1 = m1 l1²/12", "I<sub>1</sub> = m<sub>1</sub> ℓ<sub>1</sub>²/12"),
    ("a step-halving test at 1e-09 and 2.6e-09 with a torque of 1e3", "a step-halving test at 1e-09 and 2.6e-09 "
                                                                     "with a torque of 1e3"),
])
def test_prose_keeps_its_words_and_gets_its_mathematics_typeset(prose: str, typeset: str) -> None:
    assert readable(prose) == typeset


def test_lengths_and_inertias_are_told_apart_in_formulas() -> None:
    from qtoolkit.core import notation

    latex = report_latex(notation.m1 * notation.lc1**2 + notation.m2 * notation.l1**2 + notation.I1)
    assert r"\ell_{c1}" in latex and r"\ell_{1}" in latex and "I_{1}" in latex


@pytest.mark.slow
def test_the_full_text_of_the_typeset_sections_has_no_code(tmp_path: Path) -> None:
    """Every page of the title, findings, summary and the sections this file covers, built in full
    mode, extracted with pypdf: no powers or products in code form, no snake_case ids, no Greek
    letters spelt out (file names and the reproducibility block's command line excepted)."""
    from qtoolkit.report import registry

    sections = [section for section in registry.SECTIONS if section.key in TYPESET_SECTIONS]
    assert len(sections) == len(TYPESET_SECTIONS)
    result = build_report(tmp_path / "full.pdf", quick=False, sections=sections, progress=_quiet, date=DATE)
    problems = _code_in(_text(result.path))
    assert not problems, problems[:10]
    assert not _fill_problems(result.page_fill, result.page_count), _fill_problems(result.page_fill, result.page_count)


def _code_in(text: str) -> list[tuple[str, str, str]]:
    text = text[: text.rindex("Reproducibility")]  # command lines and versions are what they are
    return [(name, match.group(0), text[max(0, match.start() - 40): match.end() + 40].replace("\n", " "))
            for name, pattern in CODE_PATTERNS.items() for match in pattern.finditer(text)]


"""Build the validation report: run every section, collect the claims and findings, typeset, write atomically.

Every number and figure in the PDF is computed during the run. A section that raises makes the
whole build fail with the section named (exit 1); nothing is written unless the PDF is complete,
and an existing report at the output path is replaced only at the very end, atomically.

The document: the title page; the findings (the best-ranked :class:`~qtoolkit.report.blocks.Finding`
of all sections, each with its page); the contents; the summary of claims (the paper's claims and the
toolkit's own checks, two tables); the sections; the conclusions, computed from the claims and
findings, with the reproducibility block (command line, source revision, seed, software, machine).
"""

from __future__ import annotations

import contextlib
import datetime
import shlex
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.files import check_output_file, write_atomically
from qtoolkit.core.processes import available_cores
from qtoolkit.core.params import AcrobotParams
from qtoolkit.report import front_matter, layout_memo, registry
from qtoolkit.report.blocks import Anchor, Claim, Figure, Finding, SectionOutput, Text
from qtoolkit.report.context import Progress, ReportContext, Section, print_progress
from qtoolkit.report.figure_pdf import FigurePrinter, figure_style
from qtoolkit.report.render import PageFill, PdfRenderer
from qtoolkit.report.schedule import plan_sections, run_sections

__all__ = ["DEFAULT_OUTPUT", "ReportResult", "build_report", "check_output_path", "command_line_of"]

DEFAULT_OUTPUT = Path("reports/out/validation-report.pdf")

@dataclass(frozen=True)
class ReportResult:
    """What a build produced: the file, its pages, the claims, the findings, per-section times [s],
    and how full each page is (:class:`~qtoolkit.report.render.PageFill`)."""

    path: Path
    page_count: int
    claims: tuple[Claim, ...]
    section_seconds: dict[str, float]
    total_seconds: float
    findings: tuple[Finding, ...] = ()
    page_fill: tuple[PageFill, ...] = ()
    #: The anchors' (and headings') pages.
    pages: dict[str, int] | None = None


def command_line_of(argv: list[str] | None = None) -> str:
    """The command that runs this build, as a shell line (``qtoolkit report --quick``)."""
    argv = sys.argv if argv is None else argv
    return shlex.join(["qtoolkit", *argv[1:]])


def check_output_path(out: Path) -> Path:
    """Fail early, with one line, if the report could not be written to ``out``."""
    out = Path(out)
    if out.exists() and out.is_dir():
        raise InputError(f"--out is a directory, expected a PDF file path: {out}")
    if out.suffix.lower() != ".pdf":
        raise InputError(f"--out must end in .pdf: {out}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out.parent, prefix=".qtoolkit-probe-", delete=True)
        probe.close()
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise InputError(f"cannot write the report to {out}: {reason}") from None
    return out


def build_report(
    out: Path = DEFAULT_OUTPUT, *, quick: bool = False, seed: int = 0, progress: Progress = print_progress,
    sections: list[Section] | None = None, date: datetime.date | None = None, command_line: str | None = None,
    html: Path | None = None, workers: int | None = None,
) -> ReportResult:
    """Compute every section and write the PDF to ``out`` (atomically).

    ``command_line`` is printed in the reproducibility block (the command line passes its own; by
    default the Python call, without the output path). ``html``: also write the same report as
    one self-contained HTML file there (:mod:`qtoolkit.report.html`), with a Meshcat animation
    of each of the paper's runs; both files are checked before any computation and written only
    when both are complete. ``workers``: processes that compute sections side by side (default:
    the machine's cores, at most 2 used; 1 computes every section here, in order; see
    :mod:`qtoolkit.report.schedule`). The contents do not depend on it.

    Raises
    ------
    InputError
        when ``out`` cannot be written (checked before any computation).
    ComputationFailed
        when a section fails; the message names it. No file is written.
    """
    out = check_output_path(out)
    if html is not None:
        html = check_output_file(Path(html), what="--html")
        if html.suffix.lower() not in (".html", ".htm"):  # so never the PDF's own path
            raise InputError(f"--html must end in .html: {html}")
    sections = registry.SECTIONS if sections is None else sections
    context = ReportContext(
        seed=seed, quick=quick, params=AcrobotParams.table1(), date=date or datetime.date.today(), progress=progress
    )
    # Figures are saved in a second process while later sections compute (see figure_pdf).
    with _interrupts_remembered() as interrupted, figure_style(), FigurePrinter() as figures:
        started = time.perf_counter()
        seconds: dict[str, float] = {}
        mode = "quick" if quick else "full"
        plan = plan_sections(sections, workers=available_cores() if workers is None else workers,
                             keep_here=("simulations",) if html is not None else ())
        side = f", {len(plan.worker)} of them in a second process" if plan.worker else ""
        progress(f"qtoolkit report ({mode}, seed {seed}): {len(sections)} sections{side} → {out}")
        numbers = {section.key: number for number, section in enumerate(sections, start=1)}
        built: dict[str, SectionOutput] = {}

        def build_here(section: Section) -> SectionOutput:
            try:
                return section.build(context)
            except (KeyboardInterrupt, InputError):
                raise
            except Exception as error:  # noqa: BLE001 - any failure names its section
                raise ComputationFailed(
                    f"report section '{section.title}' failed: {type(error).__name__}: {error}"
                ) from error

        def finished(section: Section, output: SectionOutput, section_seconds: float) -> None:
            interrupted.check()
            _check_figures(section, output)
            seconds[section.key] = section_seconds
            progress(f"[{numbers[section.key]:2d}/{len(sections)}] {section.title:<52s} {section_seconds:7.1f} s")
            built[section.key] = output
            figures.submit(block.figure for block in output.blocks if isinstance(block, Figure))

        run_sections(plan, context, build_here=build_here, finished=finished)
        outputs = [(section, built[section.key]) for section in sections]
        seconds = {section.key: seconds[section.key] for section in sections}  # report order

        claims = tuple(claim for _section, output in outputs for claim in output.claims)
        findings = tuple(finding for _section, output in outputs for finding in output.findings)
        _check_claims(claims, outputs)
        _check_findings(findings, claims, outputs)
        if command_line is None:
            command_line = f"python: qtoolkit.report.builder.build_report(quick={quick}, seed={seed})"
        typeset_start = time.perf_counter()
        renderer = PdfRenderer(footer=f"qtoolkit validation report · seed {seed} · {mode}", figures=figures)
        reproducibility = front_matter.reproducibility(context, command_line)  # asks git once

        def closing(page_layout) -> list:
            return front_matter.conclusions(claims, findings, page_layout.pages) + reproducibility

        document = dict(
            front=lambda page_layout: front_matter.title_page(context, page_layout),
            findings=lambda page_layout: front_matter.findings_page(findings, claims, page_layout.pages),
            summary=lambda page_layout: front_matter.summary_of_claims(claims, page_layout.pages),
            sections=[(section.title, output.blocks) for section, output in outputs] + [("Conclusions", closing)],
        )
        # A rebuild of the same document typesets in one pass from the last one's final input.
        key = layout_memo.document_key(_document_parts(document, claims, findings, renderer, figures))
        start = layout_memo.recall(key)
        pdf, layout = renderer.render(**document, start=start)
        if renderer.final_input is not None and renderer.final_input != start:
            layout_memo.remember(key, renderer.final_input)
        interrupted.check()
        seconds["typesetting"] = time.perf_counter() - typeset_start
        progress(f"[ ✓] typeset {layout.page_count} pages{'':<37s} {seconds['typesetting']:7.1f} s")
        page = None
        if html is not None:
            html_start = time.perf_counter()
            page = _html_report(context, outputs, claims, findings, layout, reproducibility, closing, mode, seed)
            interrupted.check()
            seconds["html"] = time.perf_counter() - html_start
            progress(f"[ ✓] HTML version{'':<43s} {seconds['html']:7.1f} s")
    if page is not None:
        write_atomically(html, page.encode("utf-8"))
        progress(f"wrote {html}")
    write_atomically(out, pdf)
    total = time.perf_counter() - started
    progress(f"wrote {out} ({layout.page_count} pages, {len(claims)} claims) in {total:.1f} s")
    return ReportResult(
        path=out, page_count=layout.page_count, claims=claims, section_seconds=seconds, total_seconds=total,
        findings=findings, page_fill=layout.fill, pages=dict(layout.pages),
    )


def _document_parts(document: dict, claims, findings, renderer: PdfRenderer, figures: FigurePrinter) -> list[str]:
    """Texts that together determine every block the typesetting's passes see
    (:func:`qtoolkit.report.layout_memo.document_key`): the footer, the claims and findings the
    front matter prints, and every part's blocks at a layout without pages (a figure by its
    caption, width and page size, the size being all the layout takes from it)."""
    no_pages = SimpleNamespace(pages={}, page_count=0)

    def block_text(block) -> str:
        return repr(("Figure", block.caption, block.width, figures.box(block.figure))) if isinstance(block, Figure) \
            else repr(block)

    def blocks_of(part) -> list:
        return list(part(no_pages) if callable(part) else part)

    parts = [renderer.footer, repr(claims), repr(findings)]
    for name in ("front", "findings", "summary"):
        if document.get(name) is not None:
            parts += [name, *map(block_text, blocks_of(document[name]))]
    for title, blocks in document["sections"]:
        parts += [title, *map(block_text, blocks_of(blocks))]
    return parts


class _LinkedPages(dict):
    """The PDF's page of each anchor, as a link to the anchor in the HTML version."""

    def get(self, key, default=None):
        return f'<a href="#{key}">{self[key]}</a>' if key in self else default


def _html_report(context, outputs, claims, findings, layout, reproducibility, closing, mode: str, seed: int) -> str:
    """The HTML version: the same blocks, page references linked, and the paper's runs animated."""
    from qtoolkit.report.html import Animation, HtmlRenderer
    from qtoolkit.sim.animation import run_animation_html

    linked = type(layout)(pages=_LinkedPages(layout.pages), page_count=layout.page_count)
    runs = context.computed("paper_simulations")  # the simulations section's runs, if it ran
    animations = []
    for paper_run in (runs.runs if runs is not None else ()):
        context.progress(f"      animating {paper_run.label} ({paper_run.angles})")
        animations.append(Animation(f"{paper_run.label}, angles {paper_run.angles}: {paper_run.summary.outcome.describe()}",
                                    run_animation_html(paper_run.run, context.params)))
    note = Text("The page numbers in this file are those of the PDF version; each is a link to its place here.",
                "small")
    renderer = HtmlRenderer(title=f"{front_matter.PAPER_TITLE}: validation report")
    return renderer.render(
        front=front_matter.title_page(context, linked) + [note],
        findings=front_matter.findings_page(findings, claims, linked.pages),
        after_front=front_matter.summary_of_claims(claims, linked.pages),
        sections=[(section.title, output.blocks) for section, output in outputs] + [("Conclusions", closing(linked))],
        animations=animations, footer=f"qtoolkit validation report · seed {seed} · {mode}",
    )


class _Interrupts:
    """Whether Ctrl-C (or a handled SIGTERM) arrived during the build; :meth:`check` raises it again.

    The exception raised is the one the signal's previous handler raises (KeyboardInterrupt for
    Ctrl-C; for SIGTERM, whatever the caller installed, e.g. the command line's ``Terminated``).
    """

    def __init__(self, previous_handlers: dict[int, object]) -> None:
        self.received: int | None = None
        self._previous_handlers = previous_handlers

    def handle(self, signal_number: int, frame) -> None:
        self.received = signal_number
        self._raise(signal_number, frame)

    def check(self) -> None:
        if self.received is not None:
            self._raise(self.received, None)

    def _raise(self, signal_number: int, frame) -> None:
        previous = self._previous_handlers.get(signal_number)
        if callable(previous):
            previous(signal_number, frame)
        raise KeyboardInterrupt


@contextlib.contextmanager
def _interrupts_remembered():
    """Ctrl-C raises KeyboardInterrupt as usual and is also remembered, so that the build stops
    at the next section even when the interrupt lands inside a library that catches it (a Python
    callback run from compiled code can lose it); the previous handlers are restored afterwards.

    SIGTERM is remembered the same way when the caller handles it in Python (the command line
    does: exit code 143); left at its default it ends the process at once, and the figure worker
    with it (see :mod:`qtoolkit.report.figure_pdf`)."""
    if threading.current_thread() is not threading.main_thread():
        yield _Interrupts({})
        return
    watched = [signal.SIGINT] if signal.getsignal(signal.SIGINT) is not None else []  # None: not Python's to restore
    if callable(signal.getsignal(signal.SIGTERM)):
        watched.append(signal.SIGTERM)
    previous_handlers = {number: signal.getsignal(number) for number in watched}
    interrupts = _Interrupts(previous_handlers)
    for number in watched:
        signal.signal(number, interrupts.handle)
    try:
        yield interrupts
    finally:
        for number, previous in previous_handlers.items():
            signal.signal(number, previous)


def _check_figures(section: Section, output: SectionOutput) -> None:
    """Every figure of a section has a caption (the renderer numbers it "Figure N.")."""
    missing = [index for index, block in enumerate(output.blocks) if isinstance(block, Figure) and not block.caption.strip()]
    if missing:
        raise ComputationFailed(
            f"report section '{section.title}': {len(missing)} figure(s) without a caption (block(s) "
            f"{', '.join(str(index) for index in missing)}); every figure needs one"
        )


def _check_findings(findings: tuple[Finding, ...], claims: tuple[Claim, ...], outputs) -> None:
    """Every finding points at a placed anchor and names only claims the report has."""
    anchors = {block.key for _section, output in outputs for block in output.blocks if isinstance(block, Anchor)}
    ids = {claim.id for claim in claims}
    for finding in findings:
        if finding.anchor not in anchors:
            raise ComputationFailed(f"report: a finding points at a missing anchor {finding.anchor!r}: {finding.text[:60]}")
        unknown = [claim for claim in finding.claims if claim not in ids]
        if unknown:
            raise ComputationFailed(f"report: a finding names unknown claims {unknown}: {finding.text[:60]}")


def _check_claims(claims: tuple[Claim, ...], outputs) -> None:
    """Every claim id is unique and points at an anchor that some section placed."""
    seen: set[str] = set()
    anchors = {block.key for _section, output in outputs for block in output.blocks if isinstance(block, Anchor)}
    for claim in claims:
        if claim.id in seen:
            raise ComputationFailed(f"report: claim id {claim.id!r} appears twice")
        seen.add(claim.id)
        if claim.anchor not in anchors:
            raise ComputationFailed(f"report: claim {claim.id!r} points at a missing anchor {claim.anchor!r}")

"""Build the validation report: run every section, collect the claims, typeset, write atomically.

Every number and figure in the PDF is computed during the run. A section that raises makes the
whole build fail with the section named (exit 1); nothing is written unless the PDF is complete,
and an existing report at the output path is replaced only at the very end, atomically.
"""

from __future__ import annotations

import contextlib
import datetime
import signal
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.files import write_atomically
from qtoolkit.core.params import AcrobotParams
from qtoolkit.report import front_matter, registry
from qtoolkit.report.blocks import Anchor, Claim, Figure, SectionOutput
from qtoolkit.report.context import Progress, ReportContext, Section, print_progress
from qtoolkit.report.figure_pdf import FigurePrinter, figure_style
from qtoolkit.report.render import PdfRenderer

__all__ = ["DEFAULT_OUTPUT", "ReportResult", "build_report", "check_output_path"]

DEFAULT_OUTPUT = Path("reports/out/validation-report.pdf")

@dataclass(frozen=True)
class ReportResult:
    """What a build produced: the file, its pages, the claims and per-section times [s]."""

    path: Path
    page_count: int
    claims: tuple[Claim, ...]
    section_seconds: dict[str, float]
    total_seconds: float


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
    sections: list[Section] | None = None, date: datetime.date | None = None,
) -> ReportResult:
    """Compute every section and write the PDF to ``out`` (atomically).

    Raises
    ------
    InputError
        when ``out`` cannot be written (checked before any computation).
    ComputationFailed
        when a section fails; the message names it. No file is written.
    """
    out = check_output_path(out)
    sections = registry.SECTIONS if sections is None else sections
    context = ReportContext(
        seed=seed, quick=quick, params=AcrobotParams.table1(), date=date or datetime.date.today(), progress=progress
    )
    # Figures are saved in a second process while later sections compute (see figure_pdf).
    with _interrupts_remembered() as interrupted, figure_style(), FigurePrinter() as figures:
        started = time.perf_counter()
        outputs: list[tuple[Section, SectionOutput]] = []
        seconds: dict[str, float] = {}
        mode = "quick" if quick else "full"
        progress(f"qtoolkit report ({mode}, seed {seed}): {len(sections)} sections → {out}")
        for number, section in enumerate(sections, start=1):
            section_start = time.perf_counter()
            try:
                output = section.build(context)
            except (KeyboardInterrupt, InputError):
                raise
            except Exception as error:  # noqa: BLE001 - any failure names its section
                raise ComputationFailed(
                    f"report section '{section.title}' failed: {type(error).__name__}: {error}"
                ) from error
            interrupted.check()
            seconds[section.key] = time.perf_counter() - section_start
            progress(f"[{number:2d}/{len(sections)}] {section.title:<52s} {seconds[section.key]:7.1f} s")
            outputs.append((section, output))
            figures.submit(block.figure for block in output.blocks if isinstance(block, Figure))

        claims = tuple(claim for _section, output in outputs for claim in output.claims)
        _check_claims(claims, outputs)
        typeset_start = time.perf_counter()
        renderer = PdfRenderer(footer=f"qtoolkit validation report · seed {seed} · {mode}", figures=figures)
        pdf, layout = renderer.render(
            front=front_matter.title_page(context),
            summary=lambda page_layout: front_matter.summary_of_claims(claims, page_layout.pages),
            sections=[(section.title, output.blocks) for section, output in outputs],
        )
        interrupted.check()
        seconds["typesetting"] = time.perf_counter() - typeset_start
        progress(f"[ ✓] typeset {layout.page_count} pages{'':<37s} {seconds['typesetting']:7.1f} s")
    write_atomically(out, pdf)
    total = time.perf_counter() - started
    progress(f"wrote {out} ({layout.page_count} pages, {len(claims)} claims) in {total:.1f} s")
    return ReportResult(
        path=out, page_count=layout.page_count, claims=claims, section_seconds=seconds, total_seconds=total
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

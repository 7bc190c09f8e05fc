"""Report figures as one-page vector PDFs, saved in a second process while the sections compute.

Saving a figure with embedded TrueType text is slow (font subsetting dominates: its results are
kept on disk, :mod:`qtoolkit.report.font_subsets`) and, done in place, a fifth of the quick
report's time runs on one core while the other idles (the README's benchmark gives the
figures). :class:`FigurePrinter` hands each section's figures, pickled, to one worker process as soon as the section is done, so the saving overlaps
the next sections' computation. The worker saves under the same matplotlib settings
(:data:`FIGURE_STYLE`), and a pickled-then-saved figure gives byte-identical PDF to one saved in
place (tested), so the report does not depend on where a figure was saved.

The worker never outlives the build: it ignores Ctrl-C and SIGTERM (the parent handles them and
stops it), and it asks the kernel to kill it when the parent dies, so that even a SIGKILL of the
parent leaves nothing running (:func:`qtoolkit.core.processes.die_with_parent`). multiprocessing's resource tracker,
which the pool's locks start, then exits by itself: it ends when every process holding its pipe
(the parent and the worker) has ended. While the worker starts, Ctrl-C and SIGTERM are held
back and delivered right after (:func:`qtoolkit.core.processes.interrupts_held`), so that neither process is caught
half-way through the hand-over.

The typesetting's first pass needs only each figure's size, not its PDF. A figure with a layout
engine is saved at its own size, so :func:`figure_box` gives its page size from the figure alone,
exactly as the saved PDF states it; only a figure without one (saved with
``bbox_inches="tight"``, its size known only after a draw) waits for its PDF. The drawing passes
need the bytes, and by then the worker has had the first pass's time to finish.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import pickle
from concurrent.futures import Future, ProcessPoolExecutor

import matplotlib

from qtoolkit.core.processes import interrupts_held, start_pool_worker
from qtoolkit.report.font_subsets import cached_subsets

__all__ = ["FIGURE_STYLE", "FigurePrinter", "figure_box", "figure_pdf", "figure_style", "pdf_box", "use_bundled_fonts"]

matplotlib.use("Agg")
from matplotlib import rc_context  # noqa: E402


def use_bundled_fonts() -> None:
    """Let matplotlib find only its own copy of the DejaVu fonts, never a system copy.

    The report's text is set in the DejaVu fonts shipped with matplotlib; figures and formulas
    find theirs through matplotlib's font manager, which prefers a system copy when one is
    installed (``/usr/share/fonts/truetype/dejavu``, another version with other glyph metrics),
    so the same report would differ with the machine's fonts. Dropping the system DejaVu
    entries makes the report the same bits wherever it is built (measured: a system copy moved
    the radical signs' spacing of the ζ formulas).
    """
    from pathlib import Path

    from matplotlib import font_manager

    folder = (Path(matplotlib.get_data_path()) / "fonts" / "ttf").resolve()
    manager = font_manager.fontManager
    kept = [entry for entry in manager.ttflist
            if not entry.name.startswith("DejaVu") or Path(entry.fname).resolve().parent == folder]
    known = {Path(entry.fname).resolve() for entry in kept}
    missing = [path for path in sorted(folder.glob("*.ttf")) if path not in known]
    if len(kept) == len(manager.ttflist) and not missing:
        return
    manager.ttflist = kept
    # matplotlib's font cache is shared by every environment of the same matplotlib version; one
    # built by another environment (since deleted) can lack this installation's own fonts.
    for path in missing:
        manager.addfont(str(path))
    font_manager.FontManager._findfont_cached.cache_clear()
    font_manager._get_font.cache_clear()


use_bundled_fonts()

#: matplotlib settings of every report figure: the report's font, embedded TrueType text.
FIGURE_STYLE = {
    "font.family": "DejaVu Sans", "mathtext.fontset": "dejavusans", "pdf.fonttype": 42,
    "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9,
    "legend.fontsize": 8, "xtick.labelsize": 8, "ytick.labelsize": 8,
    "figure.dpi": 100, "axes.grid": True, "grid.alpha": 0.3,
}


def figure_style():
    """A context in which figures are made and saved in the report's style.

    Used around the whole build, so that figures made by the sections and their saving see the
    same settings, and nothing leaks into the caller's matplotlib state.
    """
    return rc_context(FIGURE_STYLE)


def figure_pdf(figure) -> bytes:
    """``figure`` as a one-page vector PDF without a creation date (so the bytes are reproducible).

    A figure with a layout engine (constrained, or the placeholder that a call of
    ``tight_layout`` leaves) already fits its canvas and is saved at its own size
    (:func:`figure_box`); one without is cropped to its drawn content (``bbox_inches="tight"``).
    """
    buffer = io.BytesIO()
    with cached_subsets():  # the fonts' subsets from the cache: the same bytes, half the time
        figure.savefig(buffer, format="pdf", bbox_inches="tight" if _saved_tight(figure) else None,
                       metadata={"CreationDate": None})
    return buffer.getvalue()


def _saved_tight(figure) -> bool:
    """Whether :func:`figure_pdf` crops ``figure`` to its drawn content (it has no layout engine)."""
    return figure.get_layout_engine() is None


def figure_box(figure) -> tuple[float, float] | None:
    """The page size [pt] (width, height) of :func:`figure_pdf` of ``figure``, without saving it;
    None for a figure cropped to its content (its size is known only after a draw).

    An uncropped figure's page is its size in inches × 72 pt, written by matplotlib's PDF backend
    with ten decimals (:func:`~matplotlib.backends.backend_pdf.pdfRepr`): the value is read back
    from those digits, as :func:`pdf_box` reads them from the file, so that the two agree to the
    bit (72 × 6.2 is 446.40000000000003; the page says 446.4).
    """
    if _saved_tight(figure):
        return None
    from matplotlib.backends.backend_pdf import pdfRepr

    width, height = figure.get_size_inches()
    return float(pdfRepr(72 * width)), float(pdfRepr(72 * height))


def pdf_box(data: bytes) -> tuple[float, float]:
    """The size [pt] (width, height) of the first page of a PDF (its MediaBox)."""
    from pypdf import PdfReader

    box = PdfReader(io.BytesIO(data)).pages[0].mediabox
    return float(box.width), float(box.height)


def _pickled_figure_pdf(data: bytes) -> bytes:
    """Worker side: unpickle and save under the report's style."""
    with figure_style():
        return figure_pdf(pickle.loads(data))


class FigurePrinter:
    """Figures → PDF bytes, each saved once, in a background process unless ``background=False``.

    Use as a context manager (the worker is stopped on exit, also on an error or Ctrl-C).
    :meth:`submit` starts saving; :meth:`pdf` returns the bytes, saving in place whatever was not
    submitted; :meth:`box` gives the page size, waiting only for a cropped figure's PDF. Figures
    are keyed by identity, so they must stay alive (a report block holds them).
    """

    def __init__(self, *, background: bool = True) -> None:
        self._background = background
        self._executor: ProcessPoolExecutor | None = None
        self._pending: dict[int, Future] = {}
        self._done: dict[int, bytes] = {}

    def __enter__(self) -> FigurePrinter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker; unfinished saves are abandoned."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        self._pending.clear()

    def submit(self, figures) -> None:
        """Start saving ``figures`` (in the background when enabled; otherwise nothing to do yet)."""
        if not self._background:
            return
        pickled = {id(figure): pickle.dumps(figure) for figure in figures
                   if id(figure) not in self._pending and id(figure) not in self._done}
        with interrupts_held():  # the first submit starts the worker
            if self._executor is None:
                # spawn: a fork would copy the parent's threads and half-initialised library state.
                self._executor = ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=start_pool_worker,
                    initargs=(os.getpid(),),
                )
            for key, data in pickled.items():
                self._pending[key] = self._executor.submit(_pickled_figure_pdf, data)

    def box(self, figure) -> tuple[float, float]:
        """The figure's page size [pt] (width, height): from the figure itself where that is exact
        (:func:`figure_box`), else from its PDF (waiting for it)."""
        box = figure_box(figure)
        return box if box is not None else pdf_box(self.pdf(figure))

    def pdf(self, figure) -> bytes:
        """The figure's PDF bytes (waits for a background save; saves in place if none was started)."""
        key = id(figure)
        if key not in self._done:
            future = self._pending.pop(key, None)
            self._done[key] = future.result() if future is not None else figure_pdf(figure)
        return self._done[key]

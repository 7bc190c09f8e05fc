"""Run the report's sections side by side: the calling process and one section worker.

A report's sections are mostly independent: the batch studies (numba, both cores in bursts) share
nothing with the Drake runs (one core, single-threaded), and the symbolic sections share nothing
with either. :func:`plan_sections` splits them into two lanes, and :func:`run_sections` computes one
lane in this process while a second process (spawned, so no thread or half-initialised library
state is copied) computes the other.

Which sections must share a process is declared, not guessed: a section lists in
:attr:`~qtoolkit.report.context.Section.uses` the sections whose cached results it reuses
(``ReportContext.cached``), and every group of sections joined that way runs in one process, so
nothing is computed twice. The groups are then balanced between the lanes by their
:attr:`~qtoolkit.report.context.Section.cost` (a hint of each section's share of a full build;
results never depend on it: every section computes the same numbers in either process, from the
same seed). A section whose ``build`` is not a module-level function (a test's local function)
cannot be named to another process and stays here, with its group.

The worker never outlives the build (it ignores Ctrl-C and SIGTERM, asks the kernel to kill it
when the parent dies, and is terminated when the build ends early). Its results come back pickled
through a pipe that only this process and its own child hold; nothing a user wrote is unpickled.
The worker's progress lines are forwarded to the build's progress sink as they arrive.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import pickle
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.processes import interrupts_held, start_pool_worker
from qtoolkit.report.blocks import SectionOutput
from qtoolkit.report.context import ReportContext, Section

__all__ = ["SectionPlan", "plan_sections", "run_sections", "WORKER_POLL_SECONDS"]

#: How often [s] the waiting build checks that the worker is still alive (a worker killed from
#: outside is reported within this time instead of being waited for).
WORKER_POLL_SECONDS = 0.2


@dataclass(frozen=True)
class SectionPlan:
    """Which sections run here (``local``) and which in the worker (``worker``), each in report order."""

    local: tuple[Section, ...]
    worker: tuple[Section, ...]


def _importable(section: Section) -> bool:
    build = section.build
    module, name = getattr(build, "__module__", None), getattr(build, "__qualname__", "")
    if module is None or "<" in name:
        return False
    try:
        return _resolve(module, name) is build
    except (ImportError, AttributeError):
        return False


def _resolve(module: str, qualname: str):
    target = importlib.import_module(module)
    for part in qualname.split("."):
        target = getattr(target, part)
    return target


def _groups(sections: Sequence[Section]) -> list[list[Section]]:
    """Sections joined by ``uses`` (transitively), each group in report order."""
    index = {section.key: position for position, section in enumerate(sections)}
    parent = list(range(len(sections)))

    def root(position: int) -> int:
        while parent[position] != position:
            parent[position] = parent[parent[position]]
            position = parent[position]
        return position

    for position, section in enumerate(sections):
        for used in section.uses:
            if used in index:
                parent[root(position)] = root(index[used])
    grouped: dict[int, list[Section]] = {}
    for position, section in enumerate(sections):
        grouped.setdefault(root(position), []).append(section)
    return list(grouped.values())


def plan_sections(sections: Sequence[Section], *, workers: int, keep_here: Sequence[str] = ()) -> SectionPlan:
    """Split ``sections`` into the two lanes (all here when ``workers`` < 2 or nothing can move).

    ``keep_here``: keys of sections whose cached results this process needs afterwards (the HTML
    version's animations need the paper's runs); their groups stay here.
    """
    sections = tuple(sections)
    if workers < 2 or len(sections) < 2:
        return SectionPlan(local=sections, worker=())
    local_load = worker_load = 0.0
    local: set[str] = set()
    movable = []
    for group in _groups(sections):
        if any(section.key in keep_here or not _importable(section) for section in group):
            local.update(section.key for section in group)
            local_load += sum(section.cost for section in group)
        else:
            movable.append(group)
    # Largest first, each to the lighter lane (ties here: this process starts at once, the worker
    # only after its imports).
    for group in sorted(movable, key=lambda group: -sum(section.cost for section in group)):
        cost = sum(section.cost for section in group)
        if local_load <= worker_load:
            local.update(section.key for section in group)
            local_load += cost
        else:
            worker_load += cost
    return SectionPlan(local=tuple(section for section in sections if section.key in local),
                       worker=tuple(section for section in sections if section.key not in local))


# -- the worker ------------------------------------------------------------------------------------


def _section_worker(parent_pid: int, settings: dict, tasks: list[tuple[str, str, str]], messages) -> None:
    """The worker process: compute each task's section in order, sending back what it produced
    through ``messages`` (the writing end of a pipe: this process is its only writer)."""
    start_pool_worker(parent_pid)
    from qtoolkit.report.figure_pdf import figure_style

    context = ReportContext(progress=lambda line: messages.send(("progress", line)), **settings)
    with figure_style():
        for key, module, qualname in tasks:
            started = time.perf_counter()
            try:
                output = _resolve(module, qualname)(context)
                data = pickle.dumps(output)
            except InputError as error:
                messages.send(("input_error", key, str(error)))
                return
            except Exception as error:  # noqa: BLE001 - the parent names the section
                messages.send(("failed", key, f"{type(error).__name__}: {error}"))
                return
            messages.send(("done", key, time.perf_counter() - started, data))


class _Worker:
    """The running worker and what it has sent so far (read by a thread, so that progress lines flow
    while this process computes; the results are handed over on the main thread, see :meth:`finished`)."""

    def __init__(self, sections: Sequence[Section], context: ReportContext) -> None:
        self._sections = {section.key: section for section in sections}
        self._progress = context.progress
        self._arrived: list[tuple[Section, SectionOutput, float]] = []
        self._lock = threading.Lock()
        self._received = 0
        self.error: BaseException | None = None
        spawn = multiprocessing.get_context("spawn")
        # A pipe, not a Queue: one writer needs no lock, and a pipe holds no named semaphore that a
        # killed worker could leave for the resource tracker to warn about.
        self._messages, writer = spawn.Pipe(duplex=False)
        settings = {"seed": context.seed, "quick": context.quick, "params": context.params, "date": context.date}
        tasks = [(section.key, section.build.__module__, section.build.__qualname__) for section in sections]
        # Started from the main thread: the kernel's parent-death signal follows the starting thread.
        self._process = spawn.Process(target=_section_worker, args=(os.getpid(), settings, tasks, writer),
                                      name="qtoolkit-section-worker", daemon=True)
        with interrupts_held():
            self._process.start()
        writer.close()  # the worker's end: this process only reads, and sees the pipe end with the worker
        self._reader = threading.Thread(target=self._read, name="qtoolkit-section-results", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while self._received < len(self._sections) and self.error is None:
            try:
                if not self._messages.poll(WORKER_POLL_SECONDS):
                    continue
                message = self._messages.recv()
            except (EOFError, OSError):  # the worker ended (or was stopped) before sending everything
                self._process.join(timeout=WORKER_POLL_SECONDS)
                self.error = ComputationFailed(
                    f"the report's section worker ended unexpectedly (exit code {self._process.exitcode})")
                continue
            kind, key = message[0], message[1]
            if kind == "progress":
                self._progress(key)
            elif kind == "done":
                output = pickle.loads(message[3])  # our own child's bytes, through our own pipe
                with self._lock:
                    self._arrived.append((self._sections[key], output, message[2]))
                self._received += 1
            elif kind == "input_error":
                self.error = InputError(message[2])
            else:
                self.error = ComputationFailed(f"report section '{self._sections[key].title}' failed: {message[2]}")

    def finished(self) -> list[tuple[Section, SectionOutput, float]]:
        """The sections that arrived since the last call (raises the worker's error, if any)."""
        if self.error is not None:
            raise self.error
        with self._lock:
            arrived, self._arrived = self._arrived, []
        return arrived

    def running(self) -> bool:
        return self._reader.is_alive()

    def stop(self) -> None:
        """End the worker at once: it ignores SIGTERM (the group's signals are this process's to
        handle) and holds nothing that needs a clean-up, so SIGKILL (its children die with it)."""
        if self._process.is_alive():
            self._process.kill()
        self._process.join()
        self._reader.join(timeout=2 * WORKER_POLL_SECONDS)
        self._messages.close()


def run_sections(
    plan: SectionPlan, context: ReportContext, *, build_here: Callable[[Section], SectionOutput],
    finished: Callable[[Section, SectionOutput, float], None],
) -> None:
    """Compute every section of ``plan``: ``build_here(section)`` for the local lane, the worker
    lane in the worker. ``finished(section, output, seconds)`` is called on this (the main) thread
    as each section is done: a worker's section after the local section during which it arrived,
    and at the end as each arrives."""
    worker = _Worker(plan.worker, context) if plan.worker else None
    try:
        for section in plan.local:
            started = time.perf_counter()
            output = build_here(section)
            finished(section, output, time.perf_counter() - started)
            for arrived in (worker.finished() if worker is not None else ()):
                finished(*arrived)
        while worker is not None and worker.running():
            time.sleep(WORKER_POLL_SECONDS)
            for arrived in worker.finished():
                finished(*arrived)
        for arrived in (worker.finished() if worker is not None else ()):
            finished(*arrived)
    finally:
        if worker is not None:
            worker.stop()

"""Run the report's sections side by side: the calling process and one section worker.

A report's sections are mostly independent: the batch studies (numba, both cores in bursts) share
nothing with the Drake runs (one core, single-threaded), and the symbolic sections share nothing
with either. :func:`plan_sections` splits them into two lanes, and :func:`run_sections` computes one
lane in this process while a second process (spawned, so no thread or half-initialised library
state is copied) computes the other.

Which results a section reuses is declared, not guessed: a section lists in
:attr:`~qtoolkit.report.context.Section.uses` the sections whose cached results it reuses
(``ReportContext.cached``), and nothing is computed twice. A section in the worker runs with every
section it uses in the worker too; a section here may use one of the worker's: the worker sends
back, with each section, the results it cached, and the section here waits for them. The split
is the one with the shortest predicted build (:func:`plan_sections`: every split that keeps those
rules, at most 2^14, timed by the sections' :attr:`~qtoolkit.report.context.Section.cost`, a hint
of each one's share of a full build). Results never depend on the split: every section computes
the same numbers in either process, from the same seed. A section whose ``build`` is not a
module-level function (a test's local function) cannot be named to another process and stays
here.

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

__all__ = ["MAX_CANDIDATES", "SectionPlan", "WORKER_POLL_SECONDS", "WORKER_START_COST", "plan_sections",
           "predicted_seconds", "run_sections"]

#: How often [s] the waiting build checks that the worker is still alive (a worker killed from
#: outside is reported within this time instead of being waited for).
WORKER_POLL_SECONDS = 0.2


@dataclass(frozen=True)
class SectionPlan:
    """Which sections run here (``local``, in the order they run: see :func:`plan_sections`) and
    which in the worker (``worker``, in report order)."""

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


#: The predicted delay [s] before the worker's first section starts (a spawned interpreter's
#: imports): with it, a tie goes to this process, which starts at once.
WORKER_START_COST = 2.0
#: At most this many sections (the costliest) are candidates for the worker: the plan tries every
#: split of them (2^14 ≈ 16 000, a tenth of a second); the rest stay here.
MAX_CANDIDATES = 14


def _lane_order(local: Sequence[Section], worker_keys: frozenset[str]) -> tuple[Section, ...]:
    """This process's order: the sections that need nothing from the worker first, then those
    that wait for the worker's results, each group in report order."""
    free = [section for section in local if not set(section.uses) & worker_keys]
    waiting = [section for section in local if set(section.uses) & worker_keys]
    return (*free, *waiting)


def predicted_seconds(local: Sequence[Section], worker: Sequence[Section]) -> float:
    """When a build with this split would end, by the sections' costs: the worker runs its
    sections one after the other from :data:`WORKER_START_COST`; this process runs :func:`_lane_order`,
    each waiting section starting no earlier than the worker sections it uses have ended."""
    ends: dict[str, float] = {}
    clock = WORKER_START_COST
    for section in worker:
        clock += section.cost
        ends[section.key] = clock
    worker_end = clock
    clock = 0.0
    for section in _lane_order(local, frozenset(ends)):
        clock = max([clock, *(ends[key] for key in section.uses if key in ends)]) + section.cost
    return max(clock, worker_end if worker else 0.0)


def plan_sections(sections: Sequence[Section], *, workers: int, keep_here: Sequence[str] = ()) -> SectionPlan:
    """Split ``sections`` into this process's lane and the worker's, the split with the shortest
    :func:`predicted_seconds` (all here when ``workers`` < 2 or nothing can move; of equal splits,
    the first found, so the plan is the same every time).

    A split is allowed when every worker section's ``uses`` are worker sections too (the worker
    gets no results from here). ``keep_here``: keys of sections whose cached results this process
    needs afterwards (the HTML version's animations need the paper's runs): they stay here.
    """
    sections = tuple(sections)
    keys = {section.key for section in sections}
    if workers < 2 or len(sections) < 2:
        return SectionPlan(local=sections, worker=())
    pinned = {section.key for section in sections if section.key in keep_here or not _importable(section)}
    candidates = sorted((section for section in sections if section.key not in pinned),
                        key=lambda section: -section.cost)[:MAX_CANDIDATES]
    position = {section.key: index for index, section in enumerate(candidates)}
    # A candidate may move only with the candidates it uses (a pinned or non-candidate use: never).
    needs = []
    for section in candidates:
        used = [key for key in section.uses if key in keys]
        needs.append(None if any(key not in position for key in used)
                     else sum(1 << position[key] for key in used))
    best, best_mask = predicted_seconds(sections, ()), 0
    for mask in range(1, 1 << len(candidates)):
        if any((mask >> index) & 1 and (needs[index] is None or needs[index] & ~mask)
               for index in range(len(candidates))):
            continue
        moved = {candidates[index].key for index in range(len(candidates)) if (mask >> index) & 1}
        local = [section for section in sections if section.key not in moved]
        worker = [section for section in sections if section.key in moved]
        seconds = predicted_seconds(local, worker)
        if seconds < best - 1e-9:
            best, best_mask = seconds, mask
    moved = {candidates[index].key for index in range(len(candidates)) if (best_mask >> index) & 1}
    worker = tuple(section for section in sections if section.key in moved)
    local = _lane_order([section for section in sections if section.key not in moved], frozenset(moved))
    return SectionPlan(local=local, worker=worker)


# -- the worker ------------------------------------------------------------------------------------


def _section_worker(parent_pid: int, settings: dict, tasks: list[tuple[str, str, str]], messages) -> None:
    """The worker process: compute each task's section in order, sending back what it produced
    through ``messages`` (the writing end of a pipe: this process is its only writer)."""
    start_pool_worker(parent_pid)
    from qtoolkit.report.figure_pdf import figure_style

    context = ReportContext(progress=lambda line: messages.send(("progress", line)), **settings)
    try:
        with figure_style():
            for key, module, qualname in tasks:
                started = time.perf_counter()
                before = context.cache_keys()
                try:
                    output = _resolve(module, qualname)(context)
                    data = pickle.dumps((output, context.cache_entries(context.cache_keys() - before)))
                except InputError as error:
                    messages.send(("input_error", key, str(error)))
                    return
                except BrokenPipeError:
                    raise
                except Exception as error:  # noqa: BLE001 - the parent names the section
                    messages.send(("failed", key, f"{type(error).__name__}: {error}"))
                    return
                messages.send(("done", key, time.perf_counter() - started, data))
    except BrokenPipeError:
        # The parent stopped reading (interrupted, it is ending, and this process dies with it):
        # nobody is left to tell, so no traceback either.
        return


class _Worker:
    """The running worker and what it has sent so far (read by a thread, so that progress lines flow
    while this process computes; the results are handed over on the main thread, see :meth:`finished`)."""

    def __init__(self, sections: Sequence[Section], context: ReportContext) -> None:
        self._sections = {section.key: section for section in sections}
        self._progress = context.progress
        self._arrived: list[tuple[Section, SectionOutput, float, dict]] = []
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
        self._reader: threading.Thread | None = None
        try:
            with interrupts_held():
                self._process.start()
            writer.close()  # the worker's end: this process only reads, and sees the pipe end with the worker
            self._reader = threading.Thread(target=self._read, name="qtoolkit-section-results", daemon=True)
            self._reader.start()
        except BaseException:
            # A signal held during the start, or one that arrives just after it, is raised here,
            # before the caller holds this worker (so its clean-up cannot stop it): stop it now. A
            # worker left running ignores SIGTERM, and multiprocessing's exit handler would wait
            # for it for ever after terminating it (measured: a cold-cache report hung after
            # printing "interrupted").
            writer.close()
            self.stop()
            raise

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
                output, entries = pickle.loads(message[3])  # our own child's bytes, through our own pipe
                with self._lock:
                    self._arrived.append((self._sections[key], output, message[2], entries))
                self._received += 1
            elif kind == "input_error":
                self.error = InputError(message[2])
            else:
                self.error = ComputationFailed(f"report section '{self._sections[key].title}' failed: {message[2]}")

    def finished(self) -> list[tuple[Section, SectionOutput, float, dict]]:
        """The sections that arrived since the last call, each with the results it cached (raises
        the worker's error, if any)."""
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
        if self._process.pid is not None:  # started
            if self._process.is_alive():
                self._process.kill()
            self._process.join()
        if self._reader is not None and self._reader.ident is not None:  # the reader was started
            self._reader.join(timeout=2 * WORKER_POLL_SECONDS)
        self._messages.close()


def run_sections(
    plan: SectionPlan, context: ReportContext, *, build_here: Callable[[Section], SectionOutput],
    finished: Callable[[Section, SectionOutput, float], None],
) -> None:
    """Compute every section of ``plan``: ``build_here(section)`` for the local lane, in its order,
    the worker lane in the worker. ``finished(section, output, seconds)`` is called on this (the
    main) thread as each section is done: a worker's section after the local section during which
    it arrived (its cached results then adopted by ``context``), and while a local section waits
    for the worker sections it uses, and at the end, as each arrives."""
    worker = _Worker(plan.worker, context) if plan.worker else None
    in_worker = frozenset(section.key for section in plan.worker)
    arrived_keys: set[str] = set()

    def hand_over() -> None:
        for section, output, seconds, entries in (worker.finished() if worker is not None else ()):
            context.adopt(entries)
            arrived_keys.add(section.key)
            finished(section, output, seconds)

    try:
        for section in plan.local:
            waiting_for = set(section.uses) & in_worker
            while not waiting_for <= arrived_keys:
                hand_over()  # raises the worker's error, if it failed
                if waiting_for <= arrived_keys:
                    break
                if not worker.running():
                    hand_over()
                    if not waiting_for <= arrived_keys:
                        raise ComputationFailed("the report's section worker ended without the sections "
                                                f"{sorted(waiting_for - arrived_keys)}")
                    break
                time.sleep(WORKER_POLL_SECONDS / 4)
            started = time.perf_counter()
            output = build_here(section)
            finished(section, output, time.perf_counter() - started)
            hand_over()
        while worker is not None and worker.running():
            time.sleep(WORKER_POLL_SECONDS)
            hand_over()
        hand_over()
    finally:
        if worker is not None:
            worker.stop()

"""Run a :class:`~qtoolkit.studies.batch.simulator.BatchProblem` locally on all cores, or on a Dask cluster.

Local (the default): the problem is cut into chunks (for progress and Ctrl-C granularity); each
chunk runs on a thread per core (:func:`~qtoolkit.studies.batch.simulator.simulate`), so both cores work.
With ``scheduler="tcp://host:port"`` the same chunks go to an existing ``dask.distributed``
cluster, where each task runs one chunk on one worker thread without the GIL (``threads=1``) and
the workers' threads provide the parallelism.

Results do not depend on the chunking or the number of workers: a run's outcome depends only on
its own inputs, including its run index (its noise stream), and chunks are reassembled in order.

Interrupts: a Ctrl-C stops between chunks (a chunk is a few seconds at most) and propagates as
``KeyboardInterrupt``; nothing is written by this module, and the studies write their files
atomically only after the last chunk.

Faults: a scheduler address is checked for its form (:func:`check_scheduler_address`) before any
connection is tried, so a malformed one is one line at once (exit code 2) and an unreachable one
one line after :data:`CONNECT_TIMEOUT_S`. A scheduler (or its workers) lost mid-run is
:class:`~qtoolkit.core.errors.ComputationFailed` (one line, exit code 1), and so is a cluster left
without workers for :data:`WORKERLESS_TIMEOUT_S`. While a client is open,
``distributed``'s own log lines are held back (:data:`QUIET_LOGGERS`): the one line says it.
"""

from __future__ import annotations

import logging
import math
import re
import sys
import time
from collections.abc import Iterator

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.studies.batch.simulator import BatchProblem, BatchResult, available_cores, simulate

__all__ = [
    "CLOSE_TIMEOUT_S", "COMPLETION_POLL_S", "CONNECT_TIMEOUT_S", "MINIMUM_CHUNK", "QUIET_LOGGERS", "SCHEDULER_SCHEMES",
    "TARGET_CHUNKS", "WORKERLESS_TIMEOUT_S", "WORKER_POLL_S", "Runner", "check_scheduler_address", "chunk_bounds",
    "connect", "run_batch",
]

#: Seconds to wait for a scheduler before reporting it unreachable.
CONNECT_TIMEOUT_S = 3.0
#: Seconds a client may take to close (a lost scheduler cannot acknowledge; the default would wait 6 s more).
CLOSE_TIMEOUT_S = 1.0
#: How long a run waits on a cluster without workers before failing [s] (its tasks would wait for
#: ever): long enough for a nanny to restart a killed worker or an autoscaler to add one.
WORKERLESS_TIMEOUT_S = 30.0
#: How often a run that sees no chunk finish asks the scheduler whether it still has workers [s].
WORKER_POLL_S = 1.0
#: How often finished chunks are collected [s]: a chunk takes seconds, so this delays nothing.
COMPLETION_POLL_S = 0.02
#: Address schemes of ``dask.distributed`` comms that reach a scheduler in another process (and
#: ``inproc://host/process/number``, a scheduler in this one, is accepted too).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
#: Loggers of ``dask.distributed`` silenced (CRITICAL only) while a client is open: on a lost
#: connection they print tracebacks on stderr, where the command's contract is one line.
QUIET_LOGGERS = ("distributed", "tornado", "asyncio")
#: Chunks per problem aimed at (progress granularity), and the smallest chunk [runs].
TARGET_CHUNKS = 24
MINIMUM_CHUNK = 64


def chunk_bounds(size: int, chunk_size: int | None = None) -> list[tuple[int, int]]:
    """Consecutive (start, stop) ranges covering 0 … size − 1."""
    if chunk_size is None:
        chunk_size = max(MINIMUM_CHUNK, math.ceil(size / TARGET_CHUNKS))
    if chunk_size < 1:
        raise InputError(f"chunk size must be positive, got {chunk_size}")
    return [(start, min(start + chunk_size, size)) for start in range(0, size, chunk_size)]


def _progress_bar(total: int, description: str, enabled: bool):
    from tqdm import tqdm

    # disable=None: bars only when stderr is a terminal (no bar noise in pipes and logs).
    return tqdm(total=total, desc=description, unit="run", disable=None if enabled else True, file=sys.stderr,
                leave=False, dynamic_ncols=True)


def _simulate_on_worker(problem: BatchProblem) -> BatchResult:
    """A Dask task: one chunk on the worker thread (the workers' threads run chunks concurrently)."""
    return simulate(problem, threads=1)


def check_scheduler_address(scheduler: object) -> str:
    """``scheme://host:port`` (scheme one of :data:`SCHEDULER_SCHEMES`; ``host:port`` means tcp), or a
    one-line InputError.

    Checked before any connection: ``dask.distributed`` given a malformed address fails inside
    its client's constructor and then prints a traceback from the half-made client's ``__del__``.
    """
    from distributed.comm.addressing import parse_host_port

    example = "tcp://host:8786"
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError(f"the scheduler address must be a non-empty string such as {example}")
    address = scheduler.strip()
    scheme, separator, location = address.partition("://")
    if not separator:
        scheme, location = "tcp", address
    if scheme == "inproc":  # a scheduler in this very process (a LocalCluster with processes=False)
        if not re.fullmatch(r"[^/]+/\d+/\d+", location):
            raise InputError(f"scheduler address {scheduler!r} is not inproc://host/process/number")
        return address
    if scheme not in SCHEDULER_SCHEMES:
        raise InputError(f"scheduler address {scheduler!r}: unknown scheme {scheme!r} (expected "
                         f"{', '.join(SCHEDULER_SCHEMES)}, as in {example})")
    try:
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else "not host:port"
        raise InputError(f"scheduler address {scheduler!r} is not scheme://host:port ({reason}), "
                         f"as in {example}") from None
    if not host:
        raise InputError(f"scheduler address {scheduler!r} has no host, as in {example}")
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise InputError(f"scheduler address {scheduler!r}: the port must be an integer from 1 to 65535, got {port!r}")
    return f"{scheme}://{location}"


class _QuietLogs:
    """Hold ``dask.distributed``'s log lines back (CRITICAL only) until :meth:`restore`."""

    def __init__(self) -> None:
        # distributed's logging configuration gives child loggers levels of their own
        # ("distributed.client": warning), so every existing descendant is quietened too.
        import distributed  # noqa: F401  (configures its loggers on import; they must exist first)

        names = {name for name in logging.root.manager.loggerDict
                 if any(name == prefix or name.startswith(prefix + ".") for prefix in QUIET_LOGGERS)}
        names.update(QUIET_LOGGERS)
        self._levels = {name: logging.getLogger(name).level for name in names}
        for name in names:
            logging.getLogger(name).setLevel(logging.CRITICAL)

    def restore(self) -> None:
        for name, level in self._levels.items():
            logging.getLogger(name).setLevel(level)


def connect(scheduler: str, *, timeout: float = CONNECT_TIMEOUT_S):
    """A ``dask.distributed.Client`` of the scheduler at ``scheduler``, or a one-line InputError."""
    address = check_scheduler_address(scheduler)
    from dask.distributed import Client

    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"cannot reach the Dask scheduler at {scheduler!r}: {reason}") from None


def _lost_connection_errors() -> tuple[type[BaseException], ...]:
    """What a future raises when the scheduler or its workers went away (not what a task raised)."""
    import asyncio
    import concurrent.futures

    from distributed.comm.core import CommClosedError
    from distributed.scheduler import KilledWorker

    return (concurrent.futures.CancelledError, asyncio.CancelledError, CommClosedError, KilledWorker, OSError,
            TimeoutError)


def _close_quietly(client) -> None:
    """Close a client within :data:`CLOSE_TIMEOUT_S`, whatever state its scheduler is in."""
    try:
        client.close(timeout=CLOSE_TIMEOUT_S)
    except Exception:  # a dead scheduler cannot acknowledge: the client is gone either way
        pass


def _local_chunks(problem: BatchProblem, bounds, bar) -> Iterator[BatchResult]:
    for start, stop in bounds:
        yield simulate(problem.subset(start, stop))
        bar.update(stop - start)


def _workerless_since(client, since: float | None, remaining: int) -> float | None:
    """When the cluster last had no workers (now, if it has none now), or a ComputationFailed once that
    has lasted :data:`WORKERLESS_TIMEOUT_S` (tasks would wait for a worker for ever)."""
    if client.scheduler_info(n_workers=1).get("workers"):
        return None
    now = time.monotonic()
    since = now if since is None else since
    if now - since >= WORKERLESS_TIMEOUT_S:
        raise ComputationFailed(f"the Dask cluster has had no workers for {now - since:.0f} s, with {remaining} "
                                f"chunks still to run; nothing was written")
    return since


def _dask_chunks(problem: BatchProblem, bounds, bar, client) -> list[BatchResult]:
    from dask.distributed import as_completed

    chunks = [problem.subset(start, stop) for start, stop in bounds]
    futures = []
    try:
        futures = client.map(_simulate_on_worker, chunks, pure=False)
        completed = as_completed(futures, loop=client.loop)
        workerless, last_progress = None, time.monotonic()
        while not completed.is_empty():
            batch = completed.next_batch(block=False)
            for future in batch:
                bar.update(future.result().size)
            if batch:
                workerless, last_progress = None, time.monotonic()
            elif time.monotonic() - last_progress >= WORKER_POLL_S:  # nothing finished: is anyone working?
                workerless = _workerless_since(client, workerless, completed.count())
                last_progress = time.monotonic()
            else:
                time.sleep(COMPLETION_POLL_S)
        return [future.result() for future in futures]
    except _lost_connection_errors() as error:
        text = str(error).strip()
        reason = getattr(error, "reason", None) or (text.splitlines()[0] if text else "no message")
        raise ComputationFailed(f"the Dask cluster was lost mid-run ({type(error).__name__}: {reason}); "
                                f"nothing was written") from None
    finally:
        try:
            client.cancel(futures)
        except Exception:  # the scheduler is gone: nothing left to cancel
            pass


def run_batch(problem: BatchProblem, *, scheduler: str | None = None, client=None, chunk_size: int | None = None,
              progress: bool = False, description: str = "runs") -> BatchResult:
    """Simulate ``problem`` locally (``scheduler=None``) or on a Dask cluster; results in problem order.

    Parameters
    ----------
    problem : BatchProblem
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); unreachable → InputError
        within :data:`CONNECT_TIMEOUT_S`.
    client : dask.distributed.Client, optional
        An already connected client (instead of ``scheduler``; kept open).
    chunk_size : int, optional
        Runs per chunk (default: about :data:`TARGET_CHUNKS` chunks, at least :data:`MINIMUM_CHUNK` runs).
    progress : bool
        A tqdm bar on stderr.
    description : str
        The bar's label.
    """
    if scheduler is not None and client is not None:
        raise InputError("give either a scheduler address or a client, not both")
    bounds = chunk_bounds(problem.size, chunk_size)
    if not bounds:
        raise InputError("the problem has no runs")
    own_client = quiet = None
    if scheduler is not None:
        quiet = _QuietLogs()
        try:
            own_client = client = connect(scheduler)
        except BaseException:
            quiet.restore()
            raise
    try:
        with _progress_bar(problem.size, description, progress) as bar:
            if client is None:
                parts = list(_local_chunks(problem, bounds, bar))
            else:
                parts = _dask_chunks(problem, bounds, bar, client)
    finally:
        if own_client is not None:
            _close_quietly(own_client)
        if quiet is not None:
            quiet.restore()
    return BatchResult.concatenate(parts)


class Runner:
    """Where a study's batches run: one connection reused for every batch of the study.

    ``Runner(scheduler=None)`` runs locally; ``Runner(scheduler=ADDRESS)`` connects once (an
    unreachable address is an InputError right away) and is closed by :meth:`close` or ``with``.
    """

    def __init__(self, *, scheduler: str | None = None, progress: bool = False, chunk_size: int | None = None):
        self.scheduler = scheduler
        self.progress = progress
        self.chunk_size = chunk_size
        self._client = self._quiet = None
        if scheduler is not None:
            self._quiet = _QuietLogs()
            try:
                self._client = connect(scheduler)
            except BaseException:
                self._quiet.restore()
                self._quiet = None
                raise

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the Dask client, if any (within :data:`CLOSE_TIMEOUT_S`, even if its scheduler is gone)."""
        if self._client is not None:
            _close_quietly(self._client)
            self._client = None
        if self._quiet is not None:
            self._quiet.restore()
            self._quiet = None

    @property
    def where(self) -> str:
        """A description for reports: local with its cores, or the scheduler and its workers."""
        if self._client is None:
            return f"local, {available_cores()} threads"
        workers = self._client.scheduler_info().get("workers", {})
        threads = sum(info.get("nthreads", 0) for info in workers.values())
        return f"Dask scheduler {self.scheduler} ({len(workers)} workers, {threads} threads)"

    def run(self, problem: BatchProblem, *, description: str = "runs") -> BatchResult:
        """:func:`run_batch` with this runner's place, progress setting and chunk size."""
        return run_batch(problem, client=self._client, chunk_size=self.chunk_size, progress=self.progress,
                         description=description)

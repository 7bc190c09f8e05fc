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
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator

from qtoolkit.core.errors import InputError
from qtoolkit.studies.batch.simulator import BatchProblem, BatchResult, available_cores, simulate

__all__ = ["CONNECT_TIMEOUT_S", "MINIMUM_CHUNK", "TARGET_CHUNKS", "Runner", "chunk_bounds", "connect", "run_batch"]

#: Seconds to wait for a scheduler before reporting it unreachable.
CONNECT_TIMEOUT_S = 3.0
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


def connect(scheduler: str, *, timeout: float = CONNECT_TIMEOUT_S):
    """A ``dask.distributed.Client`` of the scheduler at ``scheduler``, or a one-line InputError."""
    from dask.distributed import Client

    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError("the scheduler address must be a non-empty string such as tcp://host:8786")
    try:
        return Client(scheduler, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise InputError(f"cannot reach the Dask scheduler at {scheduler!r}: {reason}") from None


def _local_chunks(problem: BatchProblem, bounds, bar) -> Iterator[BatchResult]:
    for start, stop in bounds:
        yield simulate(problem.subset(start, stop))
        bar.update(stop - start)


def _dask_chunks(problem: BatchProblem, bounds, bar, client) -> list[BatchResult]:
    from dask.distributed import as_completed

    chunks = [problem.subset(start, stop) for start, stop in bounds]
    futures = client.map(_simulate_on_worker, chunks, pure=False)
    try:
        for future in as_completed(futures, loop=client.loop):
            bar.update(future.result().size)
        return [future.result() for future in futures]
    finally:
        client.cancel(futures)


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
    own_client = None
    if scheduler is not None:
        own_client = client = connect(scheduler)
    try:
        with _progress_bar(problem.size, description, progress) as bar:
            if client is None:
                parts = list(_local_chunks(problem, bounds, bar))
            else:
                parts = _dask_chunks(problem, bounds, bar, client)
    finally:
        if own_client is not None:
            own_client.close()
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
        self._client = connect(scheduler) if scheduler is not None else None

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the Dask client, if any."""
        if self._client is not None:
            self._client.close()
            self._client = None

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

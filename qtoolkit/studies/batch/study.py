"""Pieces every batch study shares: the step and horizon, the controllers, progress, the runner of
a study, grid and range checks, the work and memory budget, output files.

A study's progress is either ``True`` / ``False`` (tqdm bars on stderr, for the CLI) or a
callable taking one line (the report's progress sink, which gets one line per batch instead).

Budget: before anything is allocated or simulated, a study estimates its work (state-steps: runs
× RK4 steps per run, every run taken at full length, since early stops only shorten it) and its
peak memory (the largest batch held at once × :data:`BYTES_PER_RUN`), and refuses with one line
past :data:`MAX_STATE_STEPS` or :data:`MAX_MEMORY_BYTES` (:class:`Budget`; the commands'
``--max-work`` and ``--max-memory`` raise them deliberately).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.files import atomic_output_set, check_output_targets, write_atomically
from qtoolkit.core.jsonable import json_ready
from qtoolkit.core.sampling import duration_text
from qtoolkit.paper.section4 import SIMULATION_DURATION
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.simulator import IntegrationSettings

__all__ = [
    "BENCHMARK_STATE_STEPS_PER_SECOND", "BYTES_PER_RUN", "DEFAULT_BUDGET", "DEFAULT_DURATION", "DEFAULT_STEP",
    "MAX_MEMORY_BYTES", "MAX_STATE_STEPS", "STUDIED_CONTROLLERS", "Budget", "Progress", "WorkEstimate", "announce",
    "check_grid_size", "check_output_set", "check_range", "default_settings", "memory_guard", "output_names",
    "steps_per_run", "study_runner", "write_json", "write_outputs"
]

#: The RK4 step [s] of every study, justified by every map's own step check
#: (:func:`qtoolkit.studies.batch.doa.halving_check`): halving it changes fewer than 1 % of the quotient law's verdicts in either
#: treatment (at twice the step, some runs diverge). Spong's 30-s verdicts change under *any*
#: perturbation (chaos; see :class:`~qtoolkit.studies.batch.doa.StepHalving`), so no step can make
#: them reproducible run by run.
DEFAULT_STEP = 2e-3
#: Horizon of every study [s]: the paper's Figs. 2 and 3.
DEFAULT_DURATION = SIMULATION_DURATION
#: The controllers every study compares: the quotient law with the paper's gains in both angle
#: treatments, and the re-implemented Spong controller.
STUDIED_CONTROLLERS: tuple[ControllerChoice, ...] = (
    ControllerChoice.quotient("unwrapped"), ControllerChoice.quotient("wrapped"), ControllerChoice.spong(),
)

Progress = Union[bool, Callable[[str], None], None]

#: Largest work of one study [state-steps: runs × RK4 steps per run, at full length]: about seven
#: minutes at :data:`BENCHMARK_STATE_STEPS_PER_SECOND` on this project's 2-core machine, and the
#: same limit as ``qtoolkit check --doa``
#: (:data:`qtoolkit.studies.batch.derivation_doa.MAX_DOA_STATE_STEPS`). The default studies need
#: 1.8e8 (doa, its step check included), 1.8e8 (tune) and 7.8e7 (robustness, its longer reruns
#: included). ``--max-work`` raises it.
MAX_STATE_STEPS = 3e9
#: Peak memory of a batch [bytes per run]: measured 400 B (doa, 1e6 runs), 760 B (robustness,
#: 1.1e6 runs per controller) and 900 B per gain set (tune's eigenvalue stage, 1e6 sets) on this
#: project's machine (the inputs, their kernel copies, the outputs, their concatenation and the
#: npz arrays); rounded up, so that the estimate errs on the safe side.
BYTES_PER_RUN = 1024
#: Largest estimated peak memory of one study [bytes]: 4 GiB, a sixth of this project's 24 GiB
#: machine, so that a study never pushes it into swap or the OOM killer (the default studies need
#: at most 10 MB). ``--max-memory`` raises it.
MAX_MEMORY_BYTES = 4 * 2**30
#: Batch throughput [state-steps/s] used to turn a work estimate into time (the quotient law,
#: unwrapped, on this project's 2-core machine: ``python analysis/bench_batch.py``, README).
BENCHMARK_STATE_STEPS_PER_SECOND = 7.2e6


def steps_per_run(step: float, duration: float) -> float:
    """RK4 steps of a full-length run, T/h, as a float (no rounding: a huge T/h is refused, not overflowed)."""
    return float(duration) / float(step)


def _format_bytes(value: float) -> str:
    for unit, size in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if value >= size:
            return f"{value / size:.3g} {unit}"
    return f"{value:.0f} B"


@dataclass(frozen=True)
class WorkEstimate:
    """What a study will cost, estimated before it starts.

    Attributes
    ----------
    description : str
        What is run, in words (``"10000×10000 runs over 30 s at h = 0.002 s"``).
    state_steps : float
        Total work [state-steps], every run at full length (an upper bound: early stops shorten runs).
    peak_runs : float
        The most runs (or gain sets) held in memory at once; the memory estimate is this ×
        :data:`BYTES_PER_RUN`.
    """

    description: str
    state_steps: float
    peak_runs: float

    @property
    def memory_bytes(self) -> float:
        """Estimated peak memory [bytes]."""
        return self.peak_runs * BYTES_PER_RUN

    @property
    def seconds(self) -> float:
        """Estimated wall time [s] at :data:`BENCHMARK_STATE_STEPS_PER_SECOND`."""
        return self.state_steps / BENCHMARK_STATE_STEPS_PER_SECOND

    def __add__(self, other: "WorkEstimate") -> "WorkEstimate":
        return WorkEstimate(f"{self.description}; {other.description}", self.state_steps + other.state_steps,
                            max(self.peak_runs, other.peak_runs))


@dataclass(frozen=True)
class Budget:
    """The most work [state-steps] and memory [bytes] a study may take (defaults: the documented limits)."""

    state_steps: float = MAX_STATE_STEPS
    memory_bytes: float = MAX_MEMORY_BYTES

    def __post_init__(self) -> None:
        for name in ("state_steps", "memory_bytes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or math.isnan(value):
                raise InputError(f"the {name.replace('_', ' ')} budget must be a positive number, got {value!r}")

    def check(self, estimate: WorkEstimate, what: str) -> WorkEstimate:
        """Refuse ``estimate`` with one line when it exceeds the budget (InputError); return it otherwise."""
        work, memory = estimate.state_steps, estimate.memory_bytes
        over = []
        if not math.isfinite(work):
            over.append(f"the work (runs × duration/step) overflows a float, far beyond the limit of "
                        f"{self.state_steps:.3g} state-steps (--max-work)")
        elif work > self.state_steps:
            over.append(f"{work:.3g} state-steps (about {duration_text(estimate.seconds)}) exceed the limit of "
                        f"{self.state_steps:.3g} (--max-work)")
        if not (math.isfinite(memory) and memory <= self.memory_bytes):
            over.append(f"about {_format_bytes(memory)} of memory exceeds the limit of "
                        f"{_format_bytes(self.memory_bytes)} (--max-memory)")
        if over:
            raise InputError(f"{what}: {estimate.description}: {' and '.join(over)}; ask for fewer runs, a shorter "
                             f"--duration or a larger --step, or raise the limit deliberately")
        return estimate


#: The documented limits.
DEFAULT_BUDGET = Budget()


@contextmanager
def memory_guard(estimate: WorkEstimate | None = None) -> Iterator[None]:
    """Turn a MemoryError (a budget raised past what the machine has) into one line, exit code 1."""
    try:
        yield
    except MemoryError:
        told = f" (the estimate was {_format_bytes(estimate.memory_bytes)})" if estimate is not None else ""
        raise ComputationFailed(f"out of memory{told}; ask for fewer runs, or keep --max-memory below the "
                                f"memory this machine has") from None


def default_settings(*, step: float = DEFAULT_STEP, duration: float = DEFAULT_DURATION, **options) -> IntegrationSettings:
    """The studies' settings: continuous control, the metrics' ball and hold, early stops."""
    return IntegrationSettings(step=step, duration=duration, control="continuous", **options)


def announce(progress: Progress, line: str) -> None:
    """Send one line to a callable progress sink (bars need no lines)."""
    if callable(progress):
        progress(line)


@contextmanager
def study_runner(runner: Runner | None, progress: Progress) -> Iterator[Runner]:
    """The study's runner: ``runner`` itself (left open), or a local one closed at the end."""
    if runner is not None:
        yield runner
        return
    with Runner(progress=progress is True) as own:  # tqdm bars only for progress=True
        yield own


def check_grid_size(name: str, value: int) -> int:
    """A grid or sample size: an integer ≥ 1 (a zero-size grid is an InputError)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_range(name: str, low: float, high: float) -> tuple[float, float]:
    """A finite interval with low < high and a finite width (an empty range is an InputError)."""
    low, high = float(low), float(high)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise InputError(f"{name} must be finite, got [{low}, {high}]")
    if not low < high:
        raise InputError(f"{name} is empty: [{low:g}, {high:g}] (the lower end must be below the upper)")
    if not math.isfinite(high - low):
        raise InputError(f"{name} [{low:g}, {high:g}] is too wide: its width overflows the largest float "
                         f"({np.finfo(float).max:.4g})")
    return low, high


def write_json(path: Path, data) -> None:
    """JSON (indented, UTF-8, non-finite numbers as null) atomically; creates the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n")


def output_names(stem: str, figure_names, figure_format: str = "pdf") -> list[str]:
    """The file names of a study's output set: ``<stem>.npz``, then ``<stem>_<name>.<format>`` per figure."""
    return [f"{stem}.npz", *(f"{stem}_{name}.{figure_format}" for name in figure_names)]


def check_output_set(out_dir: str | Path, *, stem: str, figure_names, figure_format: str = "pdf") -> list[Path]:
    """Check before computing that the whole output set can be written to ``out_dir`` (nothing is created).

    One-line InputError when the folder cannot be created or written, or a target is a folder or
    not a regular file (:func:`qtoolkit.core.files.check_output_targets`).
    """
    return check_output_targets(out_dir, output_names(stem, figure_names, figure_format))


def write_outputs(out_dir: Path, *, arrays: dict[str, np.ndarray], figures: dict[str, object], stem: str,
                  figure_format: str = "pdf") -> list[Path]:
    """Write ``<stem>.npz`` and ``<stem>_<name>.<format>`` for each figure as one set
    (:func:`qtoolkit.core.files.atomic_output_set`), creating the folder; returns the paths.

    Every file is written to a staging folder first and the set replaces the previous one only
    when all are complete: a failure (a blocked path, a full disk, Ctrl-C) leaves the previous set
    as it was, and an existing file's permissions are kept.
    """
    out_dir = Path(out_dir)
    names = output_names(stem, figures, figure_format)
    with atomic_output_set(out_dir, names) as temporaries:
        np.savez_compressed(temporaries[names[0]], **arrays)
        for name, (_, figure) in zip(names[1:], figures.items(), strict=True):
            figure.savefig(temporaries[name], format=figure_format, bbox_inches="tight")
    return [out_dir / name for name in names]

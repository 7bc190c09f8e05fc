"""Pieces every batch study shares: the step and horizon, the controllers, progress, the runner of
a study, grid and range checks, output files.

A study's progress is either ``True`` / ``False`` (tqdm bars on stderr, for the CLI) or a
callable taking one line (the report's progress sink, which gets one line per batch instead).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Union

import numpy as np

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path, write_atomically, write_figure
from qtoolkit.core.jsonable import json_ready
from qtoolkit.paper.section4 import SIMULATION_DURATION
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.simulator import IntegrationSettings

__all__ = [
    "DEFAULT_DURATION", "DEFAULT_STEP", "STUDIED_CONTROLLERS", "Progress", "announce", "check_grid_size",
    "check_range", "default_settings", "study_runner", "write_json", "write_outputs"
]

#: The RK4 step [s] of every study, justified by :func:`qtoolkit.studies.batch.doa.step_halving_study`,
#: which the report runs: halving it changes fewer than 1 % of the quotient law's verdicts in either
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
    """A finite interval with low < high (an empty range is an InputError)."""
    low, high = float(low), float(high)
    if not (np.isfinite(low) and np.isfinite(high)):
        raise InputError(f"{name} must be finite, got [{low}, {high}]")
    if not low < high:
        raise InputError(f"{name} is empty: [{low:g}, {high:g}] (the lower end must be below the upper)")
    return low, high


def write_json(path: Path, data) -> None:
    """JSON (indented, UTF-8, non-finite numbers as null) atomically; creates the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, json.dumps(json_ready(data), indent=2, allow_nan=False) + "\n")


def write_outputs(out_dir: Path, *, arrays: dict[str, np.ndarray], figures: dict[str, object], stem: str,
                  figure_format: str = "pdf") -> list[Path]:
    """Write ``<stem>.npz`` and ``<stem>_<name>.<format>`` for each figure, atomically
    (:mod:`qtoolkit.core.files`), creating the folder; returns the paths.

    Everything is computed before this is called, so an interrupt can only leave whole files.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir} exists and is not a directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / f"{stem}.npz"]
    with atomic_output_path(written[0]) as temporary:
        np.savez_compressed(temporary, **arrays)
    for name, figure in figures.items():
        written.append(out_dir / f"{stem}_{name}.{figure_format}")
        write_figure(written[-1], figure, bbox_inches="tight")
    return written

"""Pieces every batch study shares: progress, grid and range checks, atomic output files.

A study's progress is either ``True`` / ``False`` (tqdm bars on stderr, for the CLI) or a
callable taking one line (the report's progress sink, which gets one line per batch instead).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Union

import numpy as np

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path, write_atomically
from qtoolkit.core.files import write_figure as save_figure

Progress = Union[bool, Callable[[str], None], None]


def bars_enabled(progress: Progress) -> bool:
    """Whether to show tqdm bars (``progress is True``)."""
    return progress is True


def announce(progress: Progress, line: str) -> None:
    """Send one line to a callable progress sink (bars need no lines)."""
    if callable(progress):
        progress(line)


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


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``numpy.savez_compressed``, atomically (:mod:`qtoolkit.core.files`); creates the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with atomic_output_path(Path(path)) as temporary:
        np.savez_compressed(temporary, **arrays)


def write_figure(path: Path, figure) -> None:
    """Save a matplotlib figure atomically (format from the suffix); creates the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_figure(path, figure, bbox_inches="tight")


def write_json(path: Path, data) -> None:
    """JSON (indented, UTF-8) atomically; creates the folder."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(path, json.dumps(data, indent=2) + "\n")


def write_outputs(out_dir: Path, *, arrays: dict[str, np.ndarray], figures: dict[str, object], stem: str,
                  figure_format: str = "pdf") -> list[Path]:
    """Write ``<stem>.npz`` and ``<stem>_<name>.<format>`` for each figure; returns the paths.

    Everything is computed before this is called, so an interrupt can only leave whole files.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir} exists and is not a directory")
    written = []
    npz = out_dir / f"{stem}.npz"
    write_npz(npz, arrays)
    written.append(npz)
    for name, figure in figures.items():
        target = out_dir / f"{stem}_{name}.{figure_format}"
        write_figure(target, figure)
        written.append(target)
    return written


def format_table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    """A plain-text table with aligned columns."""
    table = [tuple(str(cell) for cell in header), *[tuple(str(cell) for cell in row) for row in rows]]
    widths = [max(len(row[column]) for row in table) for column in range(len(header))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in table]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def json_ready(value):
    """Replace non-finite floats by None (JSON has no NaN or infinity), recursively."""
    if isinstance(value, dict):
        return {key: json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(item) for item in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    return value

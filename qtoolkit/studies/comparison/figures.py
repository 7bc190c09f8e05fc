"""The comparison's figures: trajectories per plant and initial state, and peak torque / time to upright.

Each function takes a :class:`qtoolkit.studies.comparison.runner.ComparisonResult` and returns
``matplotlib.figure.Figure`` objects (not managed by pyplot, so nothing leaks).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_figure

__all__ = ["comparison_figures", "effort_figure", "trajectory_figure", "write_figures"]

#: The runs a trajectory figure overlays by default: the unlimited quotient law and both Spongs.
_FIGURE_CONTROLLERS = tuple(choice.label for choice in (ControllerChoice.quotient("unwrapped"), ControllerChoice.spong(),
                                                        ControllerChoice.drake_spong()))
#: Linear range of the symlog torque axis [N·m]: the Spong controllers' ±20 N·m bound, so that
#: their torques are drawn linearly and the quotient law's large peaks logarithmically.
_TORQUE_LINEAR_RANGE = 20.0


def trajectory_figure(result, *, plant: str, initial_state: str, controllers: Sequence[str] | None = None):
    """x1, x2 (wrapped), x3, x4 and u against time for the chosen controllers (matplotlib Figure)."""
    labels = [label for label in (controllers or _FIGURE_CONTROLLERS)
              if (plant, initial_state, label) in result.runs]
    if not labels:
        raise InputError(f"no runs for plant {plant!r} from {initial_state!r}")
    figure = Figure(figsize=(7.0, 8.0), constrained_layout=True)
    axes = figure.subplots(5, 1, sharex=True)

    def wrapped(run, column: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # Break the line where the wrapped angle jumps by 2π instead of drawing a vertical stroke.
        angle = wrap_paper_angles(run.x)[:, column]
        jumps = np.flatnonzero(np.abs(np.diff(angle)) > np.pi)
        return np.insert(angle, jumps + 1, np.nan), np.insert(run.t, jumps + 1, np.nan)

    quantities = (
        ("x1 (mod 2π) [rad]", lambda run: wrapped(run, 0)),
        ("x2 (mod 2π) [rad]", lambda run: wrapped(run, 1)),
        ("x3 [rad/s]", lambda run: (run.x[:, 2], run.t)),
        ("x4 [rad/s]", lambda run: (run.x[:, 3], run.t)),
        ("u [N·m]", lambda run: (run.u, run.t)),
    )
    for label in labels:
        run = result.runs[(plant, initial_state, label)]
        for axis, (_, quantity) in zip(axes, quantities):
            values, times = quantity(run)
            axis.plot(times, values, linewidth=0.8, label=label)
    for axis, (name, _) in zip(axes, quantities):
        axis.set_ylabel(name)
        axis.grid(True, linewidth=0.3)
    axes[-1].set_yscale("symlog", linthresh=_TORQUE_LINEAR_RANGE)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=7)
    figure.suptitle(f"{plant}: from {initial_state}", fontsize=10)
    return figure


def effort_figure(result):
    """Peak |u| and time to upright per run, grouped by plant and initial state (matplotlib Figure)."""
    groups = [(plant, state) for plant in result.plants for state in result.initial_states]
    labels = [choice.label for choice in result.controllers]
    rows = {(row.plant, row.initial_state, row.controller): row for row in result.rows}
    figure = Figure(figsize=(7.5, 7.0), constrained_layout=True)
    peak_axis, time_axis = figure.subplots(2, 1, sharex=True)
    width = 0.8 / max(len(labels), 1)
    positions = np.arange(len(groups))
    for index, label in enumerate(labels):
        offsets = positions - 0.4 + (index + 0.5) * width
        found = [rows.get((plant, state, label)) for plant, state in groups]
        peaks = [np.nan if row is None else row.summary.peak_abs_u for row in found]
        times = [np.nan if row is None or row.summary.time_to_upright is None else row.summary.time_to_upright
                 for row in found]
        peak_axis.bar(offsets, peaks, width=width, label=label)
        time_axis.bar(offsets, times, width=width, label=label)
    peak_axis.set_yscale("log")
    peak_axis.set_ylim(bottom=1.0)  # the Spong bars (20 N·m) must show on the log axis
    peak_axis.set_ylabel("peak |u| [N·m]")
    time_axis.set_ylabel("time to upright [s]\n(no bar: not upright)")
    time_axis.set_xticks(positions)
    time_axis.set_xticklabels([f"{plant}\n{state}" for plant, state in groups], rotation=90, fontsize=6)
    for axis in (peak_axis, time_axis):
        axis.grid(True, axis="y", linewidth=0.3)
    peak_axis.legend(fontsize=6, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 1.0))
    return figure


def comparison_figures(result) -> dict[str, Any]:
    """Name → matplotlib Figure: one trajectory figure per plant and initial state, and the effort bars."""
    figures = {"effort": effort_figure(result)}
    for plant in result.plants:
        for index, state in enumerate(result.initial_states):
            try:
                figures[f"trajectories_{plant}_{index}"] = trajectory_figure(result, plant=plant, initial_state=state)
            except InputError:
                continue  # a reduced comparison without those controllers
    return figures


def write_figures(figures: dict[str, Any], out_dir: str | Path, *, format: str = "svg") -> list[Path]:
    """Write each figure to ``out_dir/<name>.<format>`` atomically (:mod:`qtoolkit.core.files`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [write_figure(out_dir / f"{name}.{format}", figure) for name, figure in figures.items()]

"""Figs. 2 and 3 of the paper, redrawn from the rerun: x1, x3 / x2, x4 against time, then u(t)."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_figure

__all__ = ["plot_treatment", "treatment_figure"]

#: Linear range of the symlog torque axis [N·m]: small torques drawn linearly, the large peaks
#: of a swing-up logarithmically.
_TORQUE_LINEAR_RANGE = 10.0


def treatment_figure(simulations, angles: str):
    """Figs. 2 and 3 in one figure for one treatment: x1, x3 / x2, x4 against time, then u(t).

    ``simulations`` is a :class:`qtoolkit.studies.paper_runs.runs.PaperSimulations`. Returns a
    ``matplotlib.figure.Figure`` (not managed by pyplot, so nothing leaks).
    """
    runs = simulations.runs_for(angles)
    if not runs:
        raise InputError(f"no runs for the angle treatment {angles!r}")
    figure = Figure(figsize=(8.5, 9.0), constrained_layout=True)
    grid = figure.add_gridspec(3, 2)
    panels = [
        (figure.add_subplot(grid[0, 0]), 0, "x1 [rad]", "Fig. 2(a): x1"),
        (figure.add_subplot(grid[0, 1]), 2, "x3 = ẋ1 [rad/s]", "Fig. 2(b): x3"),
        (figure.add_subplot(grid[1, 0]), 1, "x2 [rad]", "Fig. 3(a): x2"),
        (figure.add_subplot(grid[1, 1]), 3, "x4 = ẋ2 [rad/s]", "Fig. 3(b): x4"),
    ]
    torque_axes = figure.add_subplot(grid[2, :])
    for run in runs:
        label = f"{run.label}: x0 = ({', '.join(f'{v:.3g}' for v in run.x0)})"
        for axes, column, _, _ in panels:
            axes.plot(run.run.t, run.run.x[:, column], linewidth=0.9, label=label)
        torque_axes.plot(run.run.t, run.run.u, linewidth=0.9, label=label)
    for axes, _, ylabel, title in panels:
        axes.set_xlabel("t [s]")
        axes.set_ylabel(ylabel)
        axes.set_title(title, fontsize=9)
        axes.grid(True, linewidth=0.3)
    torque_axes.set_yscale("symlog", linthresh=_TORQUE_LINEAR_RANGE)
    torque_axes.set_xlabel("t [s]")
    torque_axes.set_ylabel("u [N·m] (symlog)")
    torque_axes.set_title("elbow torque u(t)", fontsize=9)
    torque_axes.grid(True, linewidth=0.3)
    torque_axes.legend(fontsize=7, loc="upper right")
    figure.suptitle(
        f"Quotient controller, k = {simulations.gains}, Table I, angles {angles} (unwrapped angles plotted)", fontsize=10
    )
    return figure


def plot_treatment(simulations, angles: str, path: str | Path) -> Path:
    """Write :func:`treatment_figure` to ``path``; the format follows the suffix (``.pdf``,
    ``.svg``: vector). Written atomically."""
    return write_figure(path, treatment_figure(simulations, angles))

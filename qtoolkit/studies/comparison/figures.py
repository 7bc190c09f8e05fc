"""The comparison's figures: trajectories, energy against the target energy, and effort per run.

Each function takes a :class:`qtoolkit.studies.comparison.runner.ComparisonResult` and returns a
``matplotlib.figure.Figure`` (not managed by pyplot, so nothing leaks). Where runs are compared
they share one y-scale; legends sit outside the axes, above them. The trajectories draw the
angles as Section IV does (:mod:`qtoolkit.studies.paper_runs.figures`: modulo 2π, broken where they
wrap, with the upright band) and beside the whole run a zoom on its first seconds
(:func:`~qtoolkit.studies.paper_runs.figures.zoom_window`, the latest over the runs compared).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_figure
from qtoolkit.core.params import AcrobotParams
from qtoolkit.studies.paper_runs.figures import _angle_axis, broken_at_wraps, zoom_window

__all__ = [
    "PEAK_FLOOR", "comparison_figures", "default_labels", "effort_figure", "energy_figure", "trajectory_figure",
    "trajectory_zoom", "write_figures",
]

#: Linear range of the symlog torque axis [N·m]: the Spong controllers' bounds (±20, and the tuned
#: ±40) are drawn linearly, the quotient law's large peaks logarithmically.
_TORQUE_LINEAR_RANGE = 50.0
#: Lowest peak |u| drawn on the effort figure's log axis [N·m]: a run that cannot leave an
#: equilibrium has a peak of rounding size (1e-16), which would stretch the axis over 20
#: decades; such runs are drawn as downward triangles on this floor, marked as below it.
PEAK_FLOOR = 0.1
#: Font sizes [pt] of tick labels and axis labels, legends and titles in these figures: the report
#: prints them at about three quarters of their size, so that these come out at about 7 pt.
_TICK_SIZE = 9.0
_LABEL_SIZE = 9.5
#: Line styles cycled per controller, so that the lines differ in grey print too.
_DASHES = ("-", "--", "-.", ":")


def default_labels(result, *, plant: str, initial_state: str) -> list[str]:
    """The runs a figure compares by default: every controller without an external torque limit
    and, of the quotient law, the unwrapped treatment (in the comparison's order)."""
    return [choice.label for choice in result.controllers
            if choice.torque_limit is None and choice.angles in (None, "unwrapped")
            and (plant, initial_state, choice.label) in result.runs]


def _styles(result) -> dict[str, dict[str, Any]]:
    """One colour and dash per controller label, fixed over every figure of a result."""
    return {choice.label: {"color": f"C{index % 10}", "linestyle": _DASHES[index % len(_DASHES)]}
            for index, choice in enumerate(result.controllers)}


def _nice_above(value: float) -> float:
    """The smallest of 1, 2, 5 × 10^k at or above ``value`` (> 0)."""
    decade = 10.0 ** math.floor(math.log10(value))
    return next(step * decade for step in (1.0, 2.0, 5.0, 10.0) if step * decade >= value * (1 - 1e-12))


def _symlog(axis, linear_range: float, largest: float) -> None:
    """A symlog y-axis linear within ±``linear_range`` (rounded up to 1, 2 or 5 × 10^k) over as much
    height as two decades, with ticks at 0 and ±that range (and ±half of it when at most two decades
    follow) and at the decades from ten times it up to ``largest``: matplotlib's own symlog ticks
    crowd each other where the linear part meets the logarithmic one."""
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullLocator

    threshold = _nice_above(linear_range)
    axis.set_yscale("symlog", linthresh=threshold, linscale=2.0)
    decades = [10.0 ** k for k in range(math.ceil(math.log10(10 * threshold)),
                                         math.ceil(math.log10(max(largest, 1.0))) + 1)]
    ticks = sorted({0.0, threshold, *decades, *([threshold / 2] if len(decades) <= 2 else [])})
    if largest > threshold:  # end the axis on a labelled decade, so that its log part has a tick
        top = 10.0 ** math.ceil(math.log10(largest))
        bottom, current = axis.get_ylim()
        axis.set_ylim(bottom, max(current, top))
        ticks = sorted({*ticks, top})
    locator = FixedLocator(sorted({*ticks, *(-tick for tick in ticks)}))
    axis.yaxis.set_major_locator(locator)
    axis.yaxis.set_minor_locator(NullLocator())
    axis.yaxis.set_major_formatter(FixedFormatter([_tick_text(tick, threshold) for tick in locator.tick_values(0, 0)]))


def _tick_text(value: float, threshold: float) -> str:
    """A symlog tick: plain within ten times the linear range, a power of ten beyond."""
    if value == 0:
        return "0"
    magnitude = abs(value)
    text = f"{magnitude:g}" if magnitude < 10 * threshold else f"$10^{{{round(math.log10(magnitude))}}}$"
    return text if value > 0 else f"−{text}"


def _readable(figure, *, tick_size: float = _TICK_SIZE):
    """Set every axis' tick and axis labels, and the titles, to the sizes above; return the figure."""
    for axis in figure.axes:
        axis.tick_params(labelsize=tick_size)
        axis.xaxis.label.set_size(_LABEL_SIZE)
        axis.yaxis.label.set_size(_LABEL_SIZE)
        axis.title.set_size(_LABEL_SIZE)
    return figure


def _trajectory_labels(result, plant: str, initial_state: str, controllers: Sequence[str] | None) -> list[str]:
    labels = [label for label in (controllers or default_labels(result, plant=plant, initial_state=initial_state))
              if (plant, initial_state, label) in result.runs]
    if not labels:
        raise InputError(f"no runs for plant {plant!r} from {initial_state!r}")
    return labels


def trajectory_zoom(result, *, plant: str, initial_state: str, controllers: Sequence[str] | None = None) -> tuple[float, float]:
    """The time range [s] of the trajectories' zoom: Section IV's
    (:func:`qtoolkit.studies.paper_runs.figures.zoom_window`: at least the first 3 s, and 1 s past
    the largest |u|) for each run compared, the latest end over them."""
    runs = [result.runs[(plant, initial_state, label)]
            for label in _trajectory_labels(result, plant, initial_state, controllers)]
    windows = [zoom_window(run.t, run.u) for run in runs]
    return min(start for start, _ in windows), max(end for _, end in windows)


def trajectory_figure(result, *, plant: str, initial_state: str, controllers: Sequence[str] | None = None):
    """x1, x2 (mod 2π, with the upright band), x3, x4 and u against time for the chosen runs: the
    whole run on the left, its first seconds (:func:`trajectory_zoom`) on the right, each row on one
    y-scale."""
    labels = _trajectory_labels(result, plant, initial_state, controllers)
    zoom = trajectory_zoom(result, plant=plant, initial_state=initial_state, controllers=labels)
    styles = _styles(result)
    figure = Figure(figsize=(7.0, 7.2), layout="constrained")
    axes = figure.subplots(5, 2, sharex="col", sharey="row", gridspec_kw={"width_ratios": (1.25, 1.0)})
    names = ("x1 mod 2π [rad]", "x2 mod 2π [rad]", "x3 [rad/s]", "x4 [rad/s]", "u [N·m]")
    for label in labels:
        run = result.runs[(plant, initial_state, label)]
        wrapped = wrap_paper_angles(run.x)
        inside = run.t <= zoom[1] + 1e-9  # the zoom draws its own samples only (no lines beyond its edge)
        for column, part in ((0, slice(None)), (1, inside)):
            t, x, u = run.t[part], run.x[part], run.u[part]
            series = (broken_at_wraps(t, wrapped[part, 0]), broken_at_wraps(t, wrapped[part, 1]),
                      (t, x[:, 2]), (t, x[:, 3]), (t, u))
            for axis, (times, values) in zip(axes[:, column], series):
                axis.plot(times, values, linewidth=0.9, label=label, **styles.get(label, {}))
    for row, name in enumerate(names):
        if row < 2:
            for axis in axes[row]:
                _angle_axis(axis, name)
        axes[row, 0].set_ylabel(name)
        axes[row, 1].set_ylabel("")
    for axis in axes.flat:
        axis.grid(True, linewidth=0.3)
    largest = max(float(np.max(np.abs(result.runs[(plant, initial_state, label)].u), initial=0.0)) for label in labels)
    _symlog(axes[-1, 0], _TORQUE_LINEAR_RANGE, largest)
    for axis, (start, end) in zip(axes[-1], ((0.0, result.duration), zoom)):
        axis.set_xlabel("t [s]")
        axis.set_xlim(start, end)
    axes[0, 0].set_title(f"the whole run, 0–{result.duration:g} s")
    axes[0, 1].set_title(f"zoom: the first {zoom[1] - zoom[0]:.3g} s")
    handles, texts = axes[0, 0].get_legend_handles_labels()
    figure.legend(handles, texts, loc="outside upper center", ncol=min(len(texts), 4), fontsize=_LABEL_SIZE,
                  frameon=False)
    return _readable(figure)


def _energy_model(name: str):
    from qtoolkit.model.dynamics import AcrobotModel
    from qtoolkit.robots.registry import named_plant

    return AcrobotModel(named_plant(name).params)


def energy_figure(result, *, plant: str, initial_state: str, controllers: Sequence[str] | None = None):
    """E(t) of the arm against its target, E at rest upright, one panel per run on one y-scale.

    Drake's controller measures the energy with its internal model (Drake's default acrobot):
    its panel also shows that energy and that model's target, which is what it drives to.
    The y-axis is symlog, linear within twice the target, so that the quotient law's large
    excursions and the Spong controllers' approach to the target show on the same scale.
    """
    from qtoolkit.model.dynamics import AcrobotModel

    labels = [label for label in (controllers or default_labels(result, plant=plant, initial_state=initial_state))
              if (plant, initial_state, label) in result.runs]
    if not labels:
        raise InputError(f"no runs for plant {plant!r} from {initial_state!r}")
    model = _energy_model(plant)
    drake_model = AcrobotModel(AcrobotParams.drake_default())
    target = float(model.potential_energy(np.zeros(2)))
    drake_target = float(drake_model.potential_energy(np.zeros(2)))
    styles = _styles(result)
    columns = 2 if len(labels) > 1 else 1
    rows = -(-len(labels) // columns)
    figure = Figure(figsize=(7.0, 1.9 * rows + 0.8), layout="constrained")
    axes = np.atleast_1d(figure.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)).reshape(-1)
    kinds = {choice.label: choice.name for choice in result.controllers}
    largest = 0.0
    for axis, label in zip(axes, labels):
        run = result.runs[(plant, initial_state, label)]
        energy = model.total_energy(run.x)
        largest = max(largest, float(np.max(np.abs(energy), initial=0.0)))
        axis.plot(run.t, energy, linewidth=0.9, color=styles.get(label, {}).get("color"),
                  label="E(t) of the arm")
        axis.axhline(target, color="k", linestyle="--", linewidth=0.8, label="target: E at rest upright (arm)")
        if kinds.get(label) == "drake_spong":
            axis.plot(run.t, drake_model.total_energy(run.x), linewidth=0.9, color="0.25", linestyle=":",
                      label="E(t) by Drake's internal model")
            axis.axhline(drake_target, color="0.45", linestyle="-.", linewidth=0.8,
                         label="its target (Drake's default arm)")
        axis.set_title(label, fontsize=9)
        axis.grid(True, linewidth=0.3)
    for axis in axes[len(labels):]:
        axis.set_visible(False)
    _symlog(axes[0], 2.0 * max(abs(target), abs(drake_target)), largest)
    for axis in axes[::columns]:
        axis.set_ylabel("E [J]")
    for axis in axes[max(len(labels) - columns, 0):len(labels)]:
        axis.set_xlabel("t [s]")
        axis.set_xlim(0.0, result.duration)
    handles: dict[str, Any] = {}
    for axis in axes[:len(labels)]:
        for handle, text in zip(*axis.get_legend_handles_labels()):
            handles.setdefault(text, handle)
    figure.legend(list(handles.values()), list(handles), loc="outside upper center", ncol=2, fontsize=_LABEL_SIZE,
                  frameon=False)
    return _readable(figure)


def effort_figure(result):
    """Peak |u| (log axis, markers) and time to upright per run, grouped by plant and initial state.

    A run that is not upright at the end is drawn above the horizon line: an open marker at its
    estimated arrival when it is still approaching the upright (:mod:`qtoolkit.sim.outcomes`), a
    cross in the "not upright" band otherwise. A peak below :data:`PEAK_FLOOR` (a run that never
    left its equilibrium) is a downward triangle on the floor.
    """
    groups = [(plant, state) for plant in result.plants for state in result.initial_states
              if any(row.plant == plant and row.initial_state == state for row in result.rows)]
    rows = {(row.plant, row.initial_state, row.controller): row for row in result.rows}
    labels = [choice.label for choice in result.controllers
              if any(row.controller == choice.label for row in result.rows)]
    styles = _styles(result)
    figure = Figure(figsize=(7.5, 5.2), layout="constrained")
    peak_axis, time_axis = figure.subplots(2, 1, sharex=True)
    width = 0.8 / max(len(labels), 1)
    positions = np.arange(len(groups))
    estimates = [row.summary.outcome.approach.estimated_entry_time for row in result.rows
                 if row.summary.outcome.approach is not None and row.summary.outcome.approach.decaying]
    top = max([result.duration, *estimates]) * 1.08
    band = top * 1.06
    any_below = False
    for index, label in enumerate(labels):
        offsets = positions - 0.4 + (index + 0.5) * width
        colour = styles[label]["color"]
        found = [rows.get((plant, state, label)) for plant, state in groups]
        peaks = np.array([np.nan if row is None else row.summary.peak_abs_u for row in found])
        above = peaks >= PEAK_FLOOR
        peak_axis.plot(offsets[above], peaks[above], "o", color=colour, markersize=4, label=label)
        below = peaks < PEAK_FLOOR
        any_below = any_below or bool(below.any())
        if below.any():
            peak_axis.plot(offsets[below], np.full(int(below.sum()), PEAK_FLOOR), "v", color=colour, markersize=5)
        upright = [(x, row.summary.time_to_upright) for x, row in zip(offsets, found)
                   if row is not None and row.summary.converged]
        approaching = [(x, row.summary.outcome.approach.estimated_entry_time) for x, row in zip(offsets, found)
                       if row is not None and not row.summary.converged and row.summary.outcome.approach is not None
                       and row.summary.outcome.approach.decaying]
        failed = [x for x, row in zip(offsets, found) if row is not None and not row.summary.converged
                  and not (row.summary.outcome.approach is not None and row.summary.outcome.approach.decaying)]
        if upright:
            time_axis.plot(*zip(*upright), "o", color=colour, markersize=4)
        if approaching:
            time_axis.plot(*zip(*approaching), "o", markerfacecolor="none", color=colour, markersize=5)
        if failed:
            time_axis.plot(failed, [band] * len(failed), "x", color=colour, markersize=5)
    peak_axis.set_yscale("log")
    if any_below:
        peak_axis.set_ylim(bottom=PEAK_FLOOR / 1.5)
    peak_axis.set_ylabel("peak |u| [N·m]")
    time_axis.axhline(result.duration, color="k", linewidth=0.8, linestyle="--")
    time_axis.axhspan(top, band * 1.04, color="0.9", linewidth=0)
    time_axis.set_ylim(0.0, band * 1.04)
    ticks = [tick for tick in time_axis.get_yticks() if 0 <= tick < top]
    time_axis.set_yticks([*ticks, result.duration, band],
                         [*(f"{tick:g}" for tick in ticks), f"horizon {result.duration:g}", "not upright"])
    time_axis.set_ylabel("time to upright [s]")
    time_axis.set_xticks(positions)
    time_axis.set_xticklabels([f"{plant}\n{state}" for plant, state in groups], rotation=90)
    time_axis.set_xlim(-0.5, len(groups) - 0.5)
    for axis in (peak_axis, time_axis):
        axis.grid(True, axis="y", linewidth=0.3)
        for boundary in positions[:-1] + 0.5:
            axis.axvline(boundary, color="0.85", linewidth=0.6)
    handles, texts = peak_axis.get_legend_handles_labels()
    figure.legend(handles, texts, loc="outside upper center", ncol=min(len(texts), 4), fontsize=_LABEL_SIZE,
                  frameon=False)
    _readable(figure)
    time_axis.tick_params(axis="x", labelsize=_TICK_SIZE - 1)  # long two-line group names
    return figure


def comparison_figures(result) -> dict[str, Any]:
    """Name → matplotlib Figure: the effort figure, and per plant and initial state the trajectories
    and the energy against its target."""
    figures = {"effort": effort_figure(result)}
    for plant in result.plants:
        for index, state in enumerate(result.initial_states):
            if not default_labels(result, plant=plant, initial_state=state):
                continue  # a reduced comparison without those runs
            figures[f"trajectories_{plant}_{index}"] = trajectory_figure(result, plant=plant, initial_state=state)
            figures[f"energy_{plant}_{index}"] = energy_figure(result, plant=plant, initial_state=state)
    return figures


def write_figures(figures: dict[str, Any], out_dir: str | Path, *, format: str = "svg") -> list[Path]:
    """Write each figure to ``out_dir/<name>.<format>`` atomically (:mod:`qtoolkit.core.files`)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [write_figure(out_dir / f"{name}.{format}", figure) for name, figure in figures.items()]

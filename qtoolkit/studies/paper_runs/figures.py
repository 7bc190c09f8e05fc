"""Figures of closed-loop runs: Section IV's, and any one run's (``qtoolkit simulate --plot``).

Every time series shows the angles modulo 2π (wrapped to (−π, π], broken where they wrap, so no
vertical strokes) with the upright target band |x_i| ≤ :data:`qtoolkit.sim.metrics.UPRIGHT_BALL`
shaded, the rates on a symmetric-log axis (the swing-up's rates reach 100 rad/s for a fraction of
a second, then stay within a few), and the torque twice: linear over the first seconds, where the
spike is, and |u| on a log axis over the whole run (a sample where u = 0 is left out, never
placed at a floor). Runs that are compared share their axes; legends sit outside the data.

Functions return ``matplotlib.figure.Figure`` objects not managed by pyplot (nothing leaks).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_figure
from qtoolkit.sim.metrics import UPRIGHT_BALL

__all__ = [
    "PLOT_SUFFIXES", "RATE_LINEAR_RANGE", "RUN_COLOURS", "ZOOM_AFTER_PEAK", "ZOOM_MINIMUM", "broken_at_wraps",
    "check_plot_file", "crossing_figure", "largest_jump_crossing", "limited_runs_figure", "phase_portrait_figure", "plot_run", "plot_treatment",
    "run_figure", "run_label", "series_limits", "treatment_figure", "zoom_window",
]

#: Linear range of the symmetric-log rate axes [rad/s]: the balancing phase (rates below ~1 rad/s)
#: is drawn linearly, the swing-up's excursions to ~100 rad/s logarithmically.
RATE_LINEAR_RANGE = 1.0
#: The torque zoom covers at least the first this many seconds [s] ...
ZOOM_MINIMUM = 3.0
#: ... and at least this long after the largest logged |u| [s], so the spike and its aftermath show.
ZOOM_AFTER_PEAK = 1.0
#: Formats ``qtoolkit simulate --plot`` writes, by suffix.
PLOT_SUFFIXES = (".png", ".pdf")
#: Resolution of a PNG plot [dots per inch]: the 8-inch figure is 1200 pixels wide.
_PNG_DPI = 150
_ANGLE_TICKS = ([-math.pi, -math.pi / 2, 0.0, math.pi / 2, math.pi], ["−π", "−π/2", "0", "π/2", "π"])
_BAND_COLOUR = "0.82"
#: Colours of the runs in the order they are drawn (colour-blind safe, matplotlib's tab10 subset).
RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def broken_at_wraps(t, angle) -> tuple[np.ndarray, np.ndarray]:
    """(t, angle) with NaN inserted where a wrapped angle jumps by about 2π (no vertical strokes)."""
    t, angle = np.asarray(t, dtype=float), np.asarray(angle, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(angle)) > math.pi) + 1
    return np.insert(t, jumps, np.nan), np.insert(angle, jumps, np.nan)


def zoom_window(t, u) -> tuple[float, float]:
    """The first seconds of a run where its torque spike is: from the start to the later of
    :data:`ZOOM_MINIMUM` and :data:`ZOOM_AFTER_PEAK` past the largest logged |u|, within the run."""
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    magnitude = np.where(np.isfinite(u), np.abs(u), -np.inf)
    peak = float(t[int(np.argmax(magnitude))]) if len(t) else 0.0
    return float(t[0]), float(min(t[-1], max(t[0] + ZOOM_MINIMUM, peak + ZOOM_AFTER_PEAK)))


def _angle_axis(axis, label: str) -> None:
    axis.axhspan(-UPRIGHT_BALL, UPRIGHT_BALL, color=_BAND_COLOUR, zorder=0, linewidth=0)
    axis.set_ylim(-math.pi * 1.05, math.pi * 1.05)
    axis.set_yticks(*_ANGLE_TICKS)
    axis.set_ylabel(label)


def _rate_axis(axis, label: str) -> None:
    axis.set_yscale("symlog", linthresh=RATE_LINEAR_RANGE)
    axis.set_ylabel(label)


def _log_torque_axis(axis) -> None:
    axis.set_yscale("log")
    axis.set_ylabel("|u| [N·m] (log)")


def _positive(values) -> np.ndarray:
    """|values| with zeros and non-finite values masked (a log axis leaves them out)."""
    magnitude = np.abs(np.asarray(values, dtype=float))
    return np.where(np.isfinite(magnitude) & (magnitude > 0), magnitude, np.nan)


def _draw_series(axes: dict, t, x, u, *, style: dict, zoom: tuple[float, float]) -> None:
    """One run on the panels of :func:`_series_axes`."""
    wrapped = wrap_paper_angles(x)
    for key, column in (("x1", 0), ("x2", 1)):
        axes[key].plot(*broken_at_wraps(t, wrapped[:, column]), **style)
    for key, column in (("x3", 2), ("x4", 3)):
        axes[key].plot(t, x[:, column], **style)
    inside = (t >= zoom[0]) & (t <= zoom[1])
    axes["zoom"].plot(t[inside], u[inside], **style)
    axes["log"].plot(t, _positive(u), **style)


def _series_axes(figure) -> dict:
    """The six panels of a time-series figure: x1, x2 (mod 2π), x3, x4, u (zoom), |u| (log)."""
    grid = figure.add_gridspec(3, 2)
    axes = {
        "x1": figure.add_subplot(grid[0, 0]), "x2": figure.add_subplot(grid[0, 1]),
        "x3": figure.add_subplot(grid[1, 0]), "x4": figure.add_subplot(grid[1, 1]),
        "zoom": figure.add_subplot(grid[2, 0]), "log": figure.add_subplot(grid[2, 1]),
    }
    axes["x2"].sharex(axes["x1"])
    for key in ("x3", "x4", "log"):
        axes[key].sharex(axes["x1"])
    _angle_axis(axes["x1"], "x1 mod 2π [rad]")
    _angle_axis(axes["x2"], "x2 mod 2π [rad]")
    _rate_axis(axes["x3"], "x3 = ẋ1 [rad/s]")
    _rate_axis(axes["x4"], "x4 = ẋ2 [rad/s]")
    axes["zoom"].set_ylabel("u [N·m]")
    _log_torque_axis(axes["log"])
    for key in ("zoom", "log", "x3", "x4"):
        axes[key].set_xlabel("t [s]")
    for axis in axes.values():
        axis.grid(True, linewidth=0.3)
    return axes


def _title_lines(text: str, width: int = 110) -> str:
    return "\n".join(textwrap.wrap(text, width=width))


# -- one run (qtoolkit simulate --plot) ---------------------------------------------------------------------


def run_figure(run, summary, *, title: str) -> Figure:
    """One run: angles modulo 2π with the target band, rates, torque (zoom and log), the outcome
    in the title. ``run`` is a :class:`qtoolkit.sim.simulation.ClosedLoopRun`, ``summary`` its
    :class:`qtoolkit.sim.metrics.RunSummary`."""
    t, x, u = (np.asarray(value, dtype=float) for value in (run.t, run.x, run.u))
    figure = Figure(figsize=(8.0, 7.5), layout="constrained")
    axes = _series_axes(figure)
    zoom = zoom_window(t, u)
    _draw_series(axes, t, x, u, style={"linewidth": 0.9, "color": RUN_COLOURS[0]}, zoom=zoom)
    axes["zoom"].set_title(f"u over the first {zoom[1] - zoom[0]:.3g} s (linear)", fontsize=9)
    axes["log"].set_title("|u| over the whole run", fontsize=9)
    if run.torque_limit is not None:
        for sign in (-1.0, 1.0):
            axes["zoom"].axhline(sign * run.torque_limit, color="0.4", linestyle=":", linewidth=0.8)
        axes["log"].axhline(run.torque_limit, color="0.4", linestyle=":", linewidth=0.8)
    if summary.time_to_upright is not None:
        for key in ("x1", "x2", "x3", "x4", "log"):
            axes[key].axvline(summary.time_to_upright, color="0.4", linestyle="--", linewidth=0.8)
    axes["x1"].set_xlim(t[0], t[-1])
    outcome = summary.outcome.describe()
    if summary.time_to_upright is not None:
        outcome += f" (in the {UPRIGHT_BALL:g} ball for good from t = {summary.time_to_upright:.2f} s, dashed)"
    figure.suptitle(_title_lines(f"{title}. Outcome: {outcome}. Grey band: |angle| ≤ {UPRIGHT_BALL:g} rad."),
                    fontsize=9)
    return figure


def check_plot_file(path: str | Path) -> Path:
    """A ``--plot`` path with a supported suffix (:data:`PLOT_SUFFIXES`), else a one-line InputError."""
    path = Path(path)
    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise InputError(f"--plot {path}: the file must end in {' or '.join(PLOT_SUFFIXES)} (the format follows it)")
    return path


def plot_run(run, summary, path: str | Path, *, title: str) -> Path:
    """Write :func:`run_figure` to ``path`` (PNG or PDF, by suffix), atomically."""
    path = check_plot_file(path)
    options = {"dpi": _PNG_DPI} if path.suffix.lower() == ".png" else {"metadata": {"CreationDate": None}}
    return write_figure(path, run_figure(run, summary, title=title), **options)


# -- Section IV -----------------------------------------------------------------------------------------------


def run_label(run) -> str:
    """A run's legend text: its initial state and, when it does not reach the upright, how it ends."""
    text = f"{run.label}: x0 = ({', '.join(f'{v:.3g}' for v in run.x0)})"
    outcome = run.summary.outcome
    if outcome.name == "upright":
        return text
    if outcome.offset is not None:
        where = f"{outcome.name.replace('_', ' ')} at ({outcome.offset[0]:.2f}, {outcome.offset[1]:.2f})"
    else:
        where = outcome.description
    return f"{text} — FAILS: {where}"


def _run_style(index: int, run) -> dict:
    failed = run.summary.outcome.name != "upright"
    return {"linewidth": 1.3 if failed else 0.9, "color": RUN_COLOURS[index % len(RUN_COLOURS)],
            "linestyle": "--" if failed else "-"}


def series_limits(simulations) -> dict[str, tuple[float, float]]:
    """y-limits shared by every treatment's figure (one scale where runs are compared)."""
    runs = simulations.runs
    rates = max(float(np.nanmax(np.abs(run.run.x[:, 2:]))) for run in runs)
    magnitudes = np.concatenate([_positive(run.run.u) for run in runs])
    magnitudes = magnitudes[np.isfinite(magnitudes)]
    zooms = [zoom_window(run.run.t, run.run.u) for run in runs]
    zoom_end = max(end for _, end in zooms)
    inside = [np.abs(run.run.u[run.run.t <= zoom_end]) for run in runs]
    torque = max(float(np.nanmax(values)) for values in inside if len(values))
    return {"rate": (-1.15 * rates, 1.15 * rates), "zoom": (-1.1 * torque, 1.1 * torque),
            "log": (0.5 * float(magnitudes.min()) if len(magnitudes) else 1e-3,
                    2.0 * float(magnitudes.max()) if len(magnitudes) else 1.0),
            "zoom_t": (0.0, zoom_end)}


def treatment_figure(simulations, angles: str, *, limits: dict | None = None) -> Figure:
    """Figs. 2 and 3 redrawn for one angle treatment: the three runs overlaid, angles modulo 2π with
    the target band, rates, torque over the first seconds and |u| over the run.

    ``simulations`` is a :class:`qtoolkit.studies.paper_runs.runs.PaperSimulations`; ``limits``
    (:func:`series_limits`) gives both treatments' figures the same y-scales.
    """
    runs = simulations.runs_for(angles)
    if not runs:
        raise InputError(f"no runs for the angle treatment {angles!r}")
    limits = limits or series_limits(simulations)
    figure = Figure(figsize=(7.0, 6.2), layout="constrained")
    axes = _series_axes(figure)
    zoom = limits["zoom_t"]
    for index, run in enumerate(runs):
        style = _run_style(index, run)
        _draw_series(axes, run.run.t, run.run.x, run.run.u, style=style, zoom=zoom)
        end = wrap_paper_angles(run.run.x[-1])
        for key, column in (("x1", 0), ("x2", 1)):
            if run.summary.outcome.name != "upright":
                axes[key].plot([run.run.t[-1]], [end[column]], marker="x", markersize=7, color=style["color"],
                               clip_on=False)
        axes["x1"].plot([], [], label=run_label(run), **style)
    for key in ("x3", "x4"):
        axes[key].set_ylim(*limits["rate"])
    axes["zoom"].set_ylim(*limits["zoom"])
    axes["zoom"].set_xlim(*zoom)
    axes["zoom"].set_title(f"u over the first {zoom[1]:.3g} s (linear)", fontsize=9)
    axes["log"].set_ylim(*limits["log"])
    axes["log"].set_title("|u| over the whole run", fontsize=9)
    axes["x1"].set_xlim(0.0, simulations.duration)
    axes["x1"].set_title("Fig. 2(a): x1", fontsize=9)
    axes["x2"].set_title("Fig. 3(a): x2", fontsize=9)
    axes["x3"].set_title("Fig. 2(b): x3", fontsize=9)
    axes["x4"].set_title("Fig. 3(b): x4", fontsize=9)
    handles, texts = axes["x1"].get_legend_handles_labels()
    figure.legend(handles, texts, loc="outside upper center", ncol=1, fontsize=8, frameon=False)
    return figure


def plot_treatment(simulations, angles: str, path: str | Path) -> Path:
    """Write :func:`treatment_figure` to ``path``; the format follows the suffix (``.pdf``,
    ``.svg``: vector). Written atomically."""
    return write_figure(path, treatment_figure(simulations, angles))


def phase_portrait_figure(simulations) -> Figure:
    """Phase portraits (x1 mod 2π, x3) and (x2 mod 2π, x4) of every run, one row per treatment,
    on one scale; start ○, end ×, the upright ★."""
    treatments = list(dict.fromkeys(run.angles for run in simulations.runs))
    figure = Figure(figsize=(7.0, 2.3 * len(treatments) + 0.9), layout="constrained")
    axes = figure.subplots(len(treatments), 2, sharex=True, sharey=True, squeeze=False)
    for row, angles in enumerate(treatments):
        for index, run in enumerate(simulations.runs_for(angles)):
            style = _run_style(index, run)
            wrapped = wrap_paper_angles(run.run.x)
            for column in (0, 1):
                axis = axes[row, column]
                jumps = np.flatnonzero(np.abs(np.diff(wrapped[:, column])) > math.pi) + 1
                angle = np.insert(wrapped[:, column], jumps, np.nan)
                rate = np.insert(run.run.x[:, column + 2], jumps, np.nan)
                axis.plot(angle, rate, **(style | {"linewidth": 0.7}))
                axis.plot(wrapped[0, column], run.run.x[0, column + 2], marker="o", markersize=5,
                          markerfacecolor="none", color=style["color"])
                axis.plot(wrapped[-1, column], run.run.x[-1, column + 2], marker="x", markersize=7,
                          color=style["color"])
            if row == 0:
                axes[0, 0].plot([], [], label=run_label(run), **style)
        for column, (angle, rate) in enumerate((("x1", "x3"), ("x2", "x4"))):
            axis = axes[row, column]
            axis.plot(0.0, 0.0, marker="*", markersize=11, color="k", zorder=5)
            axis.set_yscale("symlog", linthresh=RATE_LINEAR_RANGE)
            axis.set_xticks(*_ANGLE_TICKS)
            axis.set_xlim(-math.pi * 1.02, math.pi * 1.02)
            axis.set_title(f"{angles} law: ({angle} mod 2π, {rate})", fontsize=9)
            axis.set_xlabel(f"{angle} mod 2π [rad]")
            axis.set_ylabel(f"{rate} [rad/s] (symlog)")
            axis.grid(True, linewidth=0.3)
    handles, texts = axes[0, 0].get_legend_handles_labels()
    figure.legend(handles, texts, loc="outside upper center", ncol=1, fontsize=8, frameon=False,
                  title="colour by initial state (the same in both rows), dashed: not upright at the end; "
                  "○ start, × end, ★ upright",
                  title_fontsize=8)
    return figure


def limited_runs_figure(limited) -> Figure:
    """The torque-limited runs (:class:`qtoolkit.studies.paper_runs.runs.PaperRun` with a limit),
    one row each on shared axes: angles modulo 2π with the band, rates, the torque against ±limit."""
    if not limited:
        raise InputError("no torque-limited runs to draw")
    rows = len(limited)
    figure = Figure(figsize=(7.0, 1.9 * rows + 0.6), layout="constrained")
    axes = figure.subplots(rows, 3, sharex=True, squeeze=False)
    for column in range(3):
        for row in range(1, rows):
            axes[row, column].sharey(axes[0, column])
    largest_limit = max(run.run.torque_limit for run in limited)
    for row, run in enumerate(limited):
        t, x, u = run.run.t, run.run.x, run.run.u
        wrapped = wrap_paper_angles(x)
        for column, (name, style) in enumerate((("x1", "-"), ("x2", "--"))):
            axes[row, 0].plot(*broken_at_wraps(t, wrapped[:, column]), linestyle=style, linewidth=0.8,
                              color=RUN_COLOURS[column], label=f"{name} mod 2π")
            axes[row, 1].plot(t, x[:, column + 2], linestyle=style, linewidth=0.8, color=RUN_COLOURS[column],
                              label=f"x{column + 3}")
        axes[row, 2].plot(t, u, linewidth=0.8, color=RUN_COLOURS[2])
        for sign in (-1.0, 1.0):
            axes[row, 2].axhline(sign * run.run.torque_limit, color="0.4", linestyle=":", linewidth=0.8)
        _angle_axis(axes[row, 0], "mod 2π [rad]")
        _rate_axis(axes[row, 1], "[rad/s] (symlog)")
        axes[row, 2].set_yscale("symlog", linthresh=10.0)
        axes[row, 2].set_ylim(-1.5 * largest_limit, 1.5 * largest_limit)
        axes[row, 2].set_ylabel("u [N·m] (symlog)")
        outcome = run.summary.outcome
        verdict = (f"upright from t = {run.summary.time_to_upright:.2f} s" if outcome.name == "upright"
                   else outcome.description)
        axes[row, 1].set_title(f"|u| ≤ {run.run.torque_limit:g} N·m: {verdict}", fontsize=9)
        for axis in axes[row]:
            axis.grid(True, linewidth=0.3)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
        axis.set_xlim(0.0, max(float(run.run.t[-1]) for run in limited))
    handles = axes[0, 0].get_legend_handles_labels()[0] + axes[0, 1].get_legend_handles_labels()[0]
    texts = axes[0, 0].get_legend_handles_labels()[1] + axes[0, 1].get_legend_handles_labels()[1]
    figure.legend(handles, texts, loc="outside upper center", ncol=4, fontsize=8, frameon=False)
    return figure


def largest_jump_crossing(runs):
    """The crossing to draw: among the runs' crossings with the largest |jump| (to 0.1 %: the x2
    crossings all jump by the same amount, which the one-sided limits give to ~1e-6 relative), the
    one where the jump is largest against the torque there (so that it shows)."""
    crossings = [(crossing, run) for run in runs for crossing in run.crossings]
    if not crossings:
        return None
    largest = max(abs(crossing.jump) for crossing, _ in crossings)
    candidates = [(crossing, run) for crossing, run in crossings if abs(crossing.jump) >= largest * (1 - 1e-3)]
    return max(candidates, key=lambda pair: abs(pair[0].jump) / (abs(pair[0].u_before) + abs(pair[0].u_after)))


def crossing_figure(crossing, *, controllers: dict, run) -> Figure:
    """The wrapped law's jump where an angle crosses an odd multiple of π.

    Left: the torque of each law (``controllers``: angle treatment → ControllerSpec) at the
    crossing state with the crossing angle moved through its level. Right: both laws along the
    run's logged trajectory around the crossing time (the log linearly interpolated to 1 ms).
    ``crossing`` is a :class:`qtoolkit.studies.paper_runs.crossings.WrapCrossing` of ``run``
    (a ClosedLoopRun).
    """
    index = int(crossing.angle[1]) - 1
    offsets = np.linspace(-0.25, 0.25, 1001)
    states = np.repeat(crossing.state[None, :], len(offsets), axis=0)
    states[:, index] = crossing.level + offsets
    times = np.arange(crossing.time - 0.15, crossing.time + 0.15, 1e-3)
    times = times[(times >= run.t[0]) & (times <= run.t[-1])]
    path = np.column_stack([np.interp(times, run.t, run.x[:, column]) for column in range(4)])
    figure = Figure(figsize=(7.0, 3.1), layout="constrained")
    left, right = figure.subplots(1, 2)
    styles = {"unwrapped": {"color": RUN_COLOURS[0], "linewidth": 1.1},
              "wrapped": {"color": RUN_COLOURS[1], "linewidth": 1.1, "linestyle": "--"}}
    for angles, controller in controllers.items():
        for axis, abscissa, values, at in ((left, offsets, states, 0.0), (right, times, path, crossing.time)):
            torque = np.asarray(controller.torque_paper(values), dtype=float)
            if angles == "wrapped":  # no stroke across the jump
                cut = int(np.searchsorted(abscissa, at))
                abscissa, torque = np.insert(abscissa, cut, np.nan), np.insert(torque, cut, np.nan)
            axis.plot(abscissa, torque, label=f"{angles} law" if axis is left else None, **styles.get(angles, {}))
    left.axvline(0.0, color="0.4", linestyle=":", linewidth=0.8)
    left.set_xlabel(f"{crossing.angle} − ({crossing.level / math.pi:+.0f}π) [rad], the rest of the state fixed")
    left.set_title("through the crossing state", fontsize=9)
    right.axvline(crossing.time, color="0.4", linestyle=":", linewidth=0.8)
    right.set_xlabel("t [s]")
    right.set_title("along the wrapped run", fontsize=9)
    for axis in (left, right):
        axis.set_ylabel("u [N·m]")
        axis.grid(True, linewidth=0.3)
    handles, texts = left.get_legend_handles_labels()
    figure.legend(handles, texts, loc="outside upper center", ncol=2, fontsize=8, frameon=False,
                  title=f"the wrapped law jumps by {crossing.jump:+.4g} N·m as {crossing.angle} passes "
                  f"{crossing.level / math.pi:+.0f}π (in the direction of motion); the unwrapped law is continuous",
                  title_fontsize=8)
    return figure

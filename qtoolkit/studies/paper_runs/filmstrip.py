"""Arm poses drawn from the kinematics: a filmstrip of a run at chosen times, or a row of states.

The poses are the forward kinematics of the logged state (:func:`qtoolkit.sim.animation.joint_positions`:
link 1 from the shoulder at angle x1 from the upward vertical, link 2 at x1 + x2), in the vertical
plane with z up, to the run's link lengths. Each frame also shows the tip's path since the previous
frame (faint), the time and the torque then.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.sim.animation import joint_positions

__all__ = ["FILMSTRIP_FRAMES", "filmstrip_figure", "filmstrip_times", "poses_figure"]

#: Frames of a filmstrip: two rows of six, each frame about 1.1 inches wide at print size.
FILMSTRIP_FRAMES = 12
#: The strip runs until this long after the run enters the upright ball for good [s], so the last
#: frames show it balancing.
_AFTER_ENTRY = 1.0


def filmstrip_times(t, u, *, entry: float | None, swing_end: float, frames: int = FILMSTRIP_FRAMES) -> np.ndarray:
    """Frame times, each one of the log's: half of them evenly over the swing, from the start to
    ``swing_end`` (the frame nearest the largest logged |u| moved onto it), the other half evenly
    from there to :data:`_AFTER_ENTRY` after ``entry`` (the end of the run when it never enters)."""
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    if len(t) < 2 or frames < 4:
        raise InputError("a filmstrip needs a run with at least two samples and four frames")
    end = min(float(t[-1]), (entry + _AFTER_ENTRY) if entry is not None else float(t[-1]))
    swing_end = min(max(float(swing_end), float(t[0])), end)
    first = frames // 2
    swing = np.linspace(float(t[0]), swing_end, first)
    peak = float(t[int(np.nanargmax(np.abs(np.where(np.isfinite(u), u, 0.0))))])
    if peak <= swing_end:
        swing[int(np.argmin(np.abs(swing[1:-1] - peak))) + 1] = peak
    rest = np.linspace(swing_end, end, frames - first + 1)[1:]
    indices = np.unique(np.clip(np.searchsorted(t, np.concatenate([swing, rest])), 0, len(t) - 1))
    return t[indices]


def filmstrip_figure(run, params: AcrobotParams, *, entry: float | None, swing_end: float, title: str = "",
                     frames: int = FILMSTRIP_FRAMES) -> Figure:
    """The poses of ``run`` (a :class:`qtoolkit.sim.simulation.ClosedLoopRun`) at
    :func:`filmstrip_times`, two rows of frames (the swing, then the approach to the upright),
    the same scale in each."""
    t, x, u = (np.asarray(value, dtype=float) for value in (run.t, run.x, run.u))
    times = filmstrip_times(t, u, entry=entry, swing_end=swing_end, frames=frames)
    columns = int(np.ceil(len(times) / 2))
    figure = Figure(figsize=(7.0, 3.2), layout="constrained")
    axes = figure.subplots(2, columns, squeeze=False).reshape(-1)
    reach = 1.08 * (params.l1 + params.l2)
    elbows, tips = joint_positions(x, params)
    previous = 0
    for axis, time in zip(axes, times):
        index = int(np.searchsorted(t, time))
        trail = slice(previous, index + 1)
        axis.plot(tips[trail, 0], tips[trail, 2], color="0.75", linewidth=0.6)
        _draw_pose(axis, elbows[index], tips[index], reach)
        axis.set_title(f"t = {time:.2f} s\nu = {u[index]:.3g} N·m", fontsize=8)
        previous = index
    for axis in axes[len(times):]:
        axis.set_visible(False)
    if title:
        figure.suptitle(title, fontsize=9)
    return figure


def _draw_pose(axis, elbow, tip, reach: float) -> None:
    """One arm pose: the links from the shoulder (black) through the elbow (red) to the tip."""
    axis.plot([0.0, elbow[0], tip[0]], [0.0, elbow[2], tip[2]], color="#1f77b4", linewidth=2.2,
              solid_capstyle="round")
    axis.plot([0.0], [0.0], marker="o", markersize=4, color="k")
    axis.plot([elbow[0]], [elbow[2]], marker="o", markersize=3.5, color="#d62728")
    axis.axhline(0.0, color="0.85", linewidth=0.5, zorder=0)
    axis.set_xlim(-reach, reach)
    axis.set_ylim(-reach, reach)
    axis.set_aspect("equal")
    axis.set_xticks([])
    axis.set_yticks([])


def poses_figure(states, params: AcrobotParams, titles) -> Figure:
    """Arm poses at the given paper states (n, 4), side by side at one scale, each titled (for
    example the closed loop's equilibria, with the torque that holds each)."""
    states = np.asarray(states, dtype=float).reshape(-1, 4)
    titles = list(titles)
    if len(states) == 0 or len(titles) != len(states):
        raise InputError("poses_figure needs one title per state, and at least one state")
    figure = Figure(figsize=(min(7.0, 1.75 * len(states)), 2.1), layout="constrained")
    axes = figure.subplots(1, len(states), squeeze=False).reshape(-1)
    reach = 1.08 * (params.l1 + params.l2)
    elbows, tips = joint_positions(states, params)
    for axis, elbow, tip, title in zip(axes, elbows, tips, titles):
        _draw_pose(axis, elbow, tip, reach)
        axis.set_title(title, fontsize=8)
    return figure

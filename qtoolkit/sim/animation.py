"""A self-contained HTML animation of a closed-loop run (Drake Meshcat recording, ``StaticHtml``).

The arm is drawn to the simulated parameters: link 1 of length l1 from the shoulder, link 2 of
length l2 from the elbow (:class:`qtoolkit.core.params.AcrobotParams`), in the vertical x–z plane,
z up. Angles are the paper's: x1 from the upward vertical, positive x1 tilting link 1 towards
+x (a rotation about +y, as in :mod:`qtoolkit.core.conventions`), x2 relative to link 1.

Meshcat serves on localhost while the recording is made; ``StaticHtml()`` then inlines its
JavaScript and the recorded animation, so the file opens with no network and no server.

Meshcat's recording carries geometry and transforms only, no text, so the page gets an overlay
(:func:`overlay_html`): a box over the viewer's top-left corner naming the controller and showing
the time and the torque of the frame on screen. A small script reads the time the viewer's
animation player is at (``viewer.animator.time``, which its play, pause and time slider all set)
at every repaint and shows that frame's values, so the text follows the arm whether the animation
plays, is paused or is dragged.
"""

from __future__ import annotations

import html
import json
import logging
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path
from qtoolkit.core.params import AcrobotParams

__all__ = [
    "FRAMES_PER_SECOND", "OVERLAY_ID", "controller_description", "frame_values", "joint_positions", "link_directions",
    "overlay_html", "resample", "run_animation_html", "write_run_html",
]

#: Drawn radius of the links [m]: thin against Table I's link lengths (1 m and 2 m).
_LINK_RADIUS = 0.03
#: Drawn radius of the elbow sphere [m]; the base and the tip are drawn relative to it.
_JOINT_RADIUS = 0.06
#: The view's half-width as a multiple of the arm's reach l1 + l2: the tip never touches the edge.
_VIEW_MARGIN = 1.1
#: Default animation rate [frames/s]: smooth playback at real time, small files.
FRAMES_PER_SECOND = 30.0
#: The HTML id of the overlay box that shows the controller, the time and the torque.
OVERLAY_ID = "qtoolkit-run-overlay"


def link_directions(x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit vectors (x, y, z) along link 1 and link 2 for paper states x of shape (..., 4)."""
    x = np.asarray(x, dtype=float)
    first, second = x[..., 0], x[..., 0] + x[..., 1]
    zeros = np.zeros_like(first)
    return (
        np.stack([np.sin(first), zeros, np.cos(first)], axis=-1),
        np.stack([np.sin(second), zeros, np.cos(second)], axis=-1),
    )


def joint_positions(x: ArrayLike, params: AcrobotParams) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Elbow and tip positions [m] (shoulder at the origin), each of shape (..., 3)."""
    first, second = link_directions(x)
    elbow = params.l1 * first
    return elbow, elbow + params.l2 * second


def resample(t: ArrayLike, x: ArrayLike, frames_per_second: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """States at uniform frame times (linear interpolation of the log; angles are unwrapped, so
    interpolation never jumps)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    count = int(np.floor((t[-1] - t[0]) * frames_per_second)) + 1
    times = t[0] + np.arange(count) / frames_per_second
    return times, np.column_stack([np.interp(times, t, x[:, column]) for column in range(x.shape[1])])


def controller_description(run) -> str:
    """The controller of ``run`` in words, for the overlay: its name, the quotient law's angle
    treatment and gains when the run records them, and the external torque limit if any, e.g.
    ``"quotient (unwrapped angles; k = 10, 1, 1, 1)"`` or ``"spong, |u| ≤ 20 N·m"``."""
    extras = getattr(run, "extras", None) or {}
    details = []
    if extras.get("angles") is not None:
        details.append(f"{extras['angles']} angles")
    if extras.get("gains") is not None:
        details.append("k = " + ", ".join(f"{float(k):g}" for k in extras["gains"]))
    text = str(run.controller) + (f" ({'; '.join(details)})" if details else "")
    if run.torque_limit is not None:
        text += f", |u| ≤ {run.torque_limit:g} N·m"
    return text


def frame_values(run, frames_per_second: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Frame times [s], paper states and torques [N·m] at ``frames_per_second``, from the run's
    finite samples (:func:`resample`: linear interpolation of the log)."""
    if not (np.isfinite(frames_per_second) and frames_per_second > 0):
        raise InputError(f"frames per second must be positive, got {frames_per_second!r}")
    x, u = np.asarray(run.x, dtype=float), np.asarray(run.u, dtype=float).reshape(-1)
    finite = np.all(np.isfinite(x), axis=1) & np.isfinite(u)
    if not finite.any():
        raise InputError("the run has no finite state to animate")
    times, values = resample(np.asarray(run.t, dtype=float)[finite], np.column_stack([x[finite], u[finite]]),
                             frames_per_second)
    return times, values[:, :4], values[:, 4]


def overlay_html(*, title: str, times: ArrayLike, torques: ArrayLike, frames_per_second: float) -> str:
    """The overlay box and its script (see the module docstring): ``title`` on the first line, then
    the time and torque of the frame the viewer's animation is at.

    The animation's frame n is at ``n / frames_per_second`` seconds of its clip, the run's time
    ``times[n]``; the script shows frame round(clip time × frames_per_second), clamped to the run.
    """
    data = {"t": [round(float(value), 6) for value in times], "u": [float(f"{value:.4g}") for value in torques],
            "fps": float(frames_per_second)}
    # "</" never occurs in the JSON's numbers; the title is escaped as HTML text, not put in the script.
    return (
        f'<div id="{OVERLAY_ID}" style="position: fixed; left: 8px; top: 8px; z-index: 10; pointer-events: none; '
        'padding: 4px 8px; background: rgba(255, 255, 255, 0.85); border: 1px solid #999; '
        'font: 14px/1.4 \'DejaVu Sans Mono\', monospace; color: #111; white-space: pre;">'
        f'<div>{html.escape(title)}</div><div class="frame">t = {float(times[0]):6.2f} s   u = {float(torques[0]):10.4g} N·m'
        "</div></div>\n"
        "<script>\n(function () {\n"
        f"  const run = {json.dumps(data, allow_nan=False)};\n"
        f'  const line = document.querySelector("#{OVERLAY_ID} .frame");\n'
        "  const last = run.t.length - 1;\n"
        "  function show() {\n"
        "    const clip = (window.viewer && window.viewer.animator) ? Number(window.viewer.animator.time) || 0 : 0;\n"
        "    const n = Math.min(last, Math.max(0, Math.round(clip * run.fps)));\n"
        "    line.textContent = \"t = \" + run.t[n].toFixed(2).padStart(6) + \" s   u = \" + "
        "run.u[n].toPrecision(4).padStart(10) + \" N\u00b7m\";\n"
        "    window.requestAnimationFrame(show);\n"
        "  }\n  show();\n})();\n</script>\n"
    )


def _with_overlay(page: str, overlay: str) -> str:
    """``page`` with ``overlay`` inserted just before its closing body tag (appended if it has none)."""
    closing = page.rfind("</body>")
    return page + overlay if closing < 0 else page[:closing] + overlay + page[closing:]


def run_animation_html(run, params: AcrobotParams, *, frames_per_second: float = FRAMES_PER_SECOND,
                       title: str | None = None) -> str:
    """The self-contained HTML page of a Meshcat recording of ``run`` (paper convention), the arm
    drawn with ``params.l1`` and ``params.l2``, played in real time at ``frames_per_second``, with
    the overlay of :func:`overlay_html`: ``title`` (default: the plant and
    :func:`controller_description`), the time and the torque."""
    from pydrake.geometry import Cylinder, Meshcat, MeshcatAnimation, MeshcatParams, Rgba, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    times, states, torques = frame_values(run, frames_per_second)
    if title is None:
        title = f"{controller_description(run)} on {run.plant}"

    # Meshcat announces its localhost server on Drake's log (pydrake routes it to the "drake"
    # Python logger); the file does not need it.
    drake_logger = logging.getLogger("drake")
    previous_level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)
    meshcat = Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))
    try:
        meshcat.SetObject("/acrobot/base", Sphere(_JOINT_RADIUS * 1.4), Rgba(0.2, 0.2, 0.2, 1.0))
        meshcat.SetObject("/acrobot/link1", Cylinder(_LINK_RADIUS, params.l1), Rgba(0.85, 0.2, 0.2, 1.0))
        meshcat.SetObject("/acrobot/link2", Cylinder(_LINK_RADIUS, params.l2), Rgba(0.2, 0.3, 0.85, 1.0))
        meshcat.SetObject("/acrobot/elbow", Sphere(_JOINT_RADIUS), Rgba(0.1, 0.1, 0.1, 1.0))
        meshcat.SetObject("/acrobot/tip", Sphere(_JOINT_RADIUS * 0.8), Rgba(0.1, 0.6, 0.1, 1.0))
        animation = MeshcatAnimation(frames_per_second)
        first, second = link_directions(states)
        elbow, tip = joint_positions(states, params)
        for frame, state in enumerate(states):
            # Drake's Cylinder lies along its frame's z axis; R_y(angle) turns z into the link direction.
            link1 = RigidTransform(RotationMatrix.MakeYRotation(state[0]), 0.5 * params.l1 * first[frame])
            link2 = RigidTransform(RotationMatrix.MakeYRotation(state[0] + state[1]), elbow[frame] + 0.5 * params.l2 * second[frame])
            animation.SetTransform(frame, "/acrobot/link1", link1)
            animation.SetTransform(frame, "/acrobot/link2", link2)
            animation.SetTransform(frame, "/acrobot/elbow", RigidTransform(elbow[frame]))
            animation.SetTransform(frame, "/acrobot/tip", RigidTransform(tip[frame]))
        meshcat.SetAnimation(animation)
        # An orthographic view of the arm's x–z plane, framed so that the whole arm (reach
        # l1 + l2) stays in view at every angle.
        reach = (params.l1 + params.l2) * _VIEW_MARGIN
        meshcat.Set2dRenderMode(RigidTransform([0.0, -1.0, 0.0]), -reach, reach, -reach, reach)
        page = meshcat.StaticHtml()
    finally:
        del meshcat
        drake_logger.setLevel(previous_level)
    return _with_overlay(page, overlay_html(title=title, times=times, torques=torques,
                                            frames_per_second=frames_per_second))


def write_run_html(
    run, params: AcrobotParams, path: str | Path, *, frames_per_second: float = FRAMES_PER_SECOND,
    title: str | None = None,
) -> Path:
    """Record ``run`` (a :class:`qtoolkit.sim.simulation.ClosedLoopRun`, paper convention) in
    Meshcat (:func:`run_animation_html`, with its overlay titled ``title``) and write its HTML to
    ``path`` atomically."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"folder for the HTML does not exist: {path.parent}")
    page = run_animation_html(run, params, frames_per_second=frames_per_second, title=title)
    with atomic_output_path(path) as temporary:
        temporary.write_text(page, encoding="utf-8")
    return path

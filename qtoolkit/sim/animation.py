"""A self-contained HTML animation of a closed-loop run (Drake Meshcat recording, ``StaticHtml``).

The arm is drawn to the simulated parameters: link 1 of length l1 from the shoulder, link 2 of
length l2 from the elbow (:class:`qtoolkit.core.params.AcrobotParams`), in the vertical x–z plane,
z up. Angles are the paper's: x1 from the upward vertical, positive x1 tilting link 1 towards
+x (a rotation about +y, as in :mod:`qtoolkit.core.conventions`), x2 relative to link 1.

Meshcat serves on localhost while the recording is made; ``StaticHtml()`` then inlines its
JavaScript and the recorded animation, so the file opens with no network and no server.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path
from qtoolkit.core.params import AcrobotParams

__all__ = ["FRAMES_PER_SECOND", "joint_positions", "link_directions", "resample", "run_animation_html", "write_run_html"]

#: Drawn radius of the links [m]: thin against Table I's link lengths (1 m and 2 m).
_LINK_RADIUS = 0.03
#: Drawn radius of the elbow sphere [m]; the base and the tip are drawn relative to it.
_JOINT_RADIUS = 0.06
#: The view's half-width as a multiple of the arm's reach l1 + l2: the tip never touches the edge.
_VIEW_MARGIN = 1.1
#: Default animation rate [frames/s]: smooth playback at real time, small files.
FRAMES_PER_SECOND = 30.0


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


def run_animation_html(run, params: AcrobotParams, *, frames_per_second: float = FRAMES_PER_SECOND) -> str:
    """The self-contained HTML page of a Meshcat recording of ``run`` (paper convention), the arm
    drawn with ``params.l1`` and ``params.l2``, played in real time at ``frames_per_second``."""
    from pydrake.geometry import Cylinder, Meshcat, MeshcatAnimation, MeshcatParams, Rgba, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    if not (np.isfinite(frames_per_second) and frames_per_second > 0):
        raise InputError(f"frames per second must be positive, got {frames_per_second!r}")
    finite = np.all(np.isfinite(np.asarray(run.x, dtype=float)), axis=1)
    if not finite.any():
        raise InputError("the run has no finite state to animate")
    times, states = resample(np.asarray(run.t)[finite], np.asarray(run.x)[finite], frames_per_second)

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
        return meshcat.StaticHtml()
    finally:
        del meshcat
        drake_logger.setLevel(previous_level)


def write_run_html(
    run, params: AcrobotParams, path: str | Path, *, frames_per_second: float = FRAMES_PER_SECOND
) -> Path:
    """Record ``run`` (a :class:`qtoolkit.sim.simulation.ClosedLoopRun`, paper convention) in
    Meshcat (:func:`run_animation_html`) and write its HTML to ``path`` atomically."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"folder for the HTML does not exist: {path.parent}")
    html = run_animation_html(run, params, frames_per_second=frames_per_second)
    with atomic_output_path(path) as temporary:
        temporary.write_text(html, encoding="utf-8")
    return path

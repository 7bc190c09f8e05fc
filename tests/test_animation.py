"""The self-contained HTML animation: written, offline, drawn to the run's parameters."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from qtoolkit.sim.animation import (
    OVERLAY_ID, controller_description, frame_values, joint_positions, overlay_html, resample, write_run_html,
)
from qtoolkit.sim.simulation import ClosedLoopRun
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams


def _run(duration=1.0):
    t = np.linspace(0.0, duration, 101)
    x = np.column_stack([np.pi - t, 0.5 * t, -np.ones_like(t), 0.5 * np.ones_like(t)])
    return ClosedLoopRun(t=t, x=x, u=np.zeros_like(t), controller="test", plant="table1", integrator="none",
                         torque_limit=None, status="ok", message="")


@pytest.mark.parametrize(
    "x, elbow, tip",
    [
        ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 3.0)),  # upright
        ((np.pi, 0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 0.0, -3.0)),  # hanging
        ((np.pi / 2, -np.pi / 2, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 0.0, 2.0)),  # link 1 to +x, link 2 up
    ],
)
def test_joint_positions_follow_the_paper_convention(x, elbow, tip):
    params = AcrobotParams.table1()  # l1 = 1 m, l2 = 2 m
    computed_elbow, computed_tip = joint_positions(np.array(x), params)
    np.testing.assert_allclose(computed_elbow, elbow, atol=1e-15)
    np.testing.assert_allclose(computed_tip, tip, atol=1e-15)


def test_resample_uniform_frames():
    times, states = resample([0.0, 1.0], [[0.0, 0, 0, 0], [1.0, 2, 3, 4]], 10.0)
    np.testing.assert_allclose(times, np.arange(11) / 10.0)
    np.testing.assert_allclose(states[5], [0.5, 1.0, 1.5, 2.0])


def test_html_is_written_self_contained(tmp_path):
    path = write_run_html(_run(), AcrobotParams.table1(), tmp_path / "run.html", frames_per_second=20.0)
    assert [p.name for p in tmp_path.iterdir()] == ["run.html"]
    html = path.read_text(encoding="utf-8")
    assert "<html" in html
    assert not re.search(r"<script[^>]*\bsrc\s*=\s*[\"']?https?:", html, flags=re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?https?:", html, flags=re.IGNORECASE)
    # The scene and its animation travel as base64 data URIs of msgpack commands.
    payloads = [base64.b64decode(chunk) for chunk in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)]
    blob = b"".join(payloads)
    assert b"/acrobot/link1" in blob and b"/acrobot/link2" in blob
    assert b"animation" in blob


def _torque_run():
    """A 2 s run whose torque is u = 100 t − 50 [N·m], by the quotient law with its angles and gains."""
    run = _run(duration=2.0)
    return ClosedLoopRun(t=run.t, x=run.x, u=100.0 * run.t - 50.0, controller="quotient", plant="table1",
                         integrator="none", torque_limit=20.0, status="ok", message="",
                         extras={"angles": "unwrapped", "gains": [10.0, 1.0, 1.0, 1.0]})


def _overlay_data(page: str) -> dict:
    return json.loads(re.search(r"const run = (\{.*?\});", page).group(1))


def test_the_animation_names_the_controller_and_carries_time_and_torque_per_frame(tmp_path):
    run = _torque_run()
    assert controller_description(run) == "quotient (unwrapped angles; k = 10, 1, 1, 1), |u| ≤ 20 N·m"
    page = write_run_html(run, AcrobotParams.table1(), tmp_path / "run.html", frames_per_second=10.0).read_text(
        encoding="utf-8")
    overlay = page[page.index(f'<div id="{OVERLAY_ID}"'):]
    assert "quotient (unwrapped angles; k = 10, 1, 1, 1), |u| ≤ 20 N·m on table1" in overlay
    assert overlay.index("</script>") < overlay.index("</body>")  # inside the page, after Meshcat's viewer
    data = _overlay_data(page)
    times, _, torques = frame_values(run, 10.0)
    assert data["fps"] == 10.0 and len(data["t"]) == len(times) == 21
    np.testing.assert_allclose(data["t"], times, rtol=0, atol=1e-6)
    np.testing.assert_allclose(data["u"], 100.0 * times - 50.0, rtol=1e-4, atol=1e-9)  # 4 significant digits
    np.testing.assert_allclose(torques, 100.0 * times - 50.0, rtol=1e-12, atol=1e-10)
    # The overlay reads the time of Meshcat's own animation player, which this Drake's viewer has.
    assert "viewer.animator.time" in overlay and "display_progress(A){this.time=A" in page


def test_a_title_is_escaped_as_text():
    page = overlay_html(title="<b>x</b> & y", times=[0.0, 0.1], torques=[1.0, 2.0], frames_per_second=10.0)
    assert "&lt;b&gt;x&lt;/b&gt; &amp; y" in page and "<b>x</b>" not in page


@pytest.mark.skipif(shutil.which("node") is None, reason="needs Node.js to run the overlay's script")
@pytest.mark.parametrize(("clip_time", "text"), [
    (0.0, "t =   0.00 s   u =     -50.00 N·m"),
    (0.54, "t =   0.50 s   u =      0.000 N·m"),  # frame 5 (rounded to the nearest frame)
    (0.56, "t =   0.60 s   u =      10.00 N·m"),
    (99.0, "t =   2.00 s   u =      150.0 N·m"),  # past the end: the last frame
    (-1.0, "t =   0.00 s   u =     -50.00 N·m"),
])
def test_the_overlay_shows_the_frame_the_player_is_at(clip_time, text):
    """The overlay's own script, run by Node.js against a stand-in for the page and for Meshcat's
    viewer at a given clip time: it shows that frame's run time and torque (u = 100 t − 50)."""
    times, _, torques = frame_values(_torque_run(), 10.0)
    overlay = overlay_html(title="t", times=times, torques=torques, frames_per_second=10.0)
    script = re.search(r"<script>(.*?)</script>", overlay, flags=re.DOTALL).group(1)
    harness = (
        "const line = {textContent: ''}; let repaints = 0;\n"
        "globalThis.document = {querySelector: () => line};\n"
        f"globalThis.window = {{viewer: {{animator: {{time: {clip_time}}}}},\n"
        "  requestAnimationFrame: () => { repaints += 1; }};\n"
        + script + "\nconsole.log(JSON.stringify({text: line.textContent, repaints}));\n"
    )
    completed = subprocess.run(["node", "-e", harness], capture_output=True, text=True, timeout=30)
    assert completed.returncode == 0, completed.stderr
    shown = json.loads(completed.stdout)
    assert shown == {"text": text, "repaints": 1}  # and it asks to run again at the next repaint


def test_missing_folder_is_input_error(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_run_html(_run(), AcrobotParams.table1(), tmp_path / "missing" / "run.html")


# -- the still drawings of a run (qtoolkit.studies.paper_runs: filmstrip and time series) --------------------


def test_filmstrip_poses_are_the_kinematics():
    from qtoolkit.studies.paper_runs.filmstrip import filmstrip_figure

    run, params = _run(duration=4.0), AcrobotParams.table1()
    figure = filmstrip_figure(run, params, entry=None, swing_end=2.0)
    frames = [axis for axis in figure.axes if axis.get_visible()]
    assert len(frames) >= 8
    for axis in frames:
        time = float(axis.get_title().split("t = ")[1].split(" s")[0])
        index = int(np.argmin(np.abs(run.t - time)))
        arm = axis.lines[1].get_xydata()  # shoulder, elbow, tip in the x–z plane
        elbow, tip = joint_positions(run.x[index], params)
        np.testing.assert_allclose(arm, [[0.0, 0.0], elbow[[0, 2]], tip[[0, 2]]], rtol=0, atol=1e-12)
        assert np.linalg.norm(arm[2] - arm[1]) == pytest.approx(params.l2, rel=1e-12)


def test_filmstrip_times_show_the_spike_and_the_balancing():
    from qtoolkit.studies.paper_runs.filmstrip import filmstrip_times

    t = np.linspace(0.0, 20.0, 2001)
    u = np.exp(-((t - 1.09) / 0.01) ** 2)
    times = filmstrip_times(t, u, entry=12.0, swing_end=3.0, frames=12)
    assert t[np.argmax(u)] in times
    assert np.all(np.diff(times) > 0) and times[0] == 0.0 and times[-1] == pytest.approx(13.0)
    assert np.sum(times <= 3.0) == 6  # half the frames over the swing


def test_wrapped_angles_are_broken_where_they_wrap_and_the_zoom_holds_the_spike():
    from qtoolkit.studies.paper_runs.figures import ZOOM_AFTER_PEAK, broken_at_wraps, zoom_window

    t = np.arange(5.0)
    angle = np.array([3.0, 3.1, -3.1, -3.0, 3.1])
    times, values = broken_at_wraps(t, angle)
    assert np.isnan(values).sum() == 2 and np.isnan(times).sum() == 2
    np.testing.assert_array_equal(values[~np.isnan(values)], angle)
    t = np.linspace(0.0, 30.0, 3001)
    u = np.where(np.abs(t - 5.0) < 0.01, 1e4, 1.0)
    start, end = zoom_window(t, u)
    assert start == 0.0 and end == pytest.approx(5.0 + ZOOM_AFTER_PEAK, abs=0.02)


def test_equilibrium_poses_are_the_kinematics_one_panel_per_state():
    from qtoolkit.studies.paper_runs.filmstrip import poses_figure

    params = AcrobotParams.table1()
    states = np.array([[-0.71, 1.66, 0.0, 0.0], [np.pi, 0.0, 0.0, 0.0]])
    figure = poses_figure(states, params, ["E1", "hanging"])
    elbows, tips = joint_positions(states, params)
    axes = [axis for axis in figure.axes if axis.get_visible()]
    assert [axis.get_title() for axis in axes] == ["E1", "hanging"]
    for axis, elbow, tip in zip(axes, elbows, tips):
        arm = axis.lines[0]
        np.testing.assert_allclose(arm.get_xdata(), [0.0, elbow[0], tip[0]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.get_ydata(), [0.0, elbow[2], tip[2]], rtol=0, atol=1e-12)
    with pytest.raises(InputError, match="one title per state"):
        poses_figure(states, params, ["only one"])

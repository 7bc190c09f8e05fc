"""Run summaries: the convergence criterion, time to upright, peaks, ∫u², wrap crossings."""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.sim.simulation import ClosedLoopRun
from qtoolkit.core.errors import InputError
from qtoolkit.sim.metrics import count_wrap_crossings, summarize_run, wrap_sheet_index


def _run(t, x, u, status="ok"):
    return ClosedLoopRun(
        t=np.asarray(t, float), x=np.asarray(x, float), u=np.asarray(u, float), controller="test", plant="test",
        integrator="none", torque_limit=None, status=status, message="",
    )


def _decaying(t, start, rate=1.0):
    return np.asarray(start, float)[None, :] * np.exp(-rate * np.asarray(t))[:, None]


def test_converged_run_and_time_to_upright():
    t = np.linspace(0.0, 10.0, 1001)
    x = _decaying(t, [1.0, 0.0, 0.0, 0.0])
    summary = summarize_run(_run(t, x, np.zeros_like(t)), ball=0.1, hold=2.0)
    assert summary.converged
    # ‖x(t)‖ = e^{−t} ≤ 0.1 from t = ln 10 on; the first logged sample at or after it.
    assert summary.time_to_upright == pytest.approx(t[np.searchsorted(t, np.log(10.0))], abs=1e-12)
    assert "0.1" in summary.criterion and "2 s" in summary.criterion


def test_upright_modulo_two_pi_counts_as_converged():
    t = np.linspace(0.0, 5.0, 501)
    x = _decaying(t, [0.5, 0.0, 0.0, 0.0]) + np.array([2 * np.pi, -4 * np.pi, 0.0, 0.0])
    summary = summarize_run(_run(t, x, np.zeros_like(t)))
    assert summary.converged
    np.testing.assert_allclose(summary.final_state[:2], [2 * np.pi, -4 * np.pi], atol=1e-2)
    np.testing.assert_allclose(summary.final_state_wrapped, 0.0, atol=1e-2)


@pytest.mark.parametrize(
    "last_seconds_inside, status, converged",
    [(3.0, "ok", True), (1.0, "ok", False), (3.0, "diverged", False)],
)
def test_hold_time_and_status(last_seconds_inside, status, converged):
    t = np.linspace(0.0, 10.0, 1001)
    x = np.where((t >= 10.0 - last_seconds_inside)[:, None], 0.01, 1.0) * np.ones((1, 4))
    summary = summarize_run(_run(t, x, np.zeros_like(t), status=status), ball=0.1, hold=2.0)
    assert summary.converged is converged
    assert (summary.time_to_upright is not None) is converged


def test_peaks_and_integral():
    t = np.linspace(0.0, 2.0, 201)
    x = np.column_stack([np.zeros_like(t), np.zeros_like(t), 3.0 * np.sin(t), -7.0 * t])
    u = np.full_like(t, 4.0)
    summary = summarize_run(_run(t, x, u))
    assert summary.peak_abs_x3 == pytest.approx(3.0 * np.sin(t[np.argmax(np.sin(t))]), rel=1e-15)
    assert summary.peak_abs_x4 == pytest.approx(14.0, rel=1e-15)
    assert summary.peak_abs_u == 4.0
    assert summary.integral_u_squared == pytest.approx(32.0, rel=1e-12)  # 4² · 2 s, exact for a constant


@pytest.mark.parametrize(
    "angles, crossings",
    [
        ([0.0, 3.0, 3.2, 3.3], 1),  # through π once
        ([3.2, 3.0, 3.2], 2),  # back and forth
        ([0.0, 7.0], 1),  # 7 rad passes π only (3π ≈ 9.42)
        ([0.0, 10.0], 2),  # one sample interval passing π and 3π counts both
        ([-3.0, -3.2, 3.2], 3),  # down through −π, then up through −π and π
    ],
)
def test_wrap_crossings(angles, crossings):
    x = np.zeros((len(angles), 4))
    x[:, 1] = angles
    assert count_wrap_crossings(x) == crossings


def test_wrap_sheet_index_boundaries():
    np.testing.assert_array_equal(wrap_sheet_index([np.pi, -np.pi + 1e-12, np.pi + 1e-12, 3 * np.pi + 1e-9]), [0, 0, 1, 2])


@pytest.mark.parametrize("options", [{"ball": 0.0}, {"ball": -1.0}, {"hold": -1.0}])
def test_bad_criterion(options):
    t = np.linspace(0, 1, 11)
    with pytest.raises(InputError):
        summarize_run(_run(t, np.zeros((11, 4)), np.zeros(11)), **options)


def test_as_dict_is_json_ready():
    import json

    t = np.linspace(0, 3, 31)
    summary = summarize_run(_run(t, np.zeros((31, 4)), np.zeros(31)))
    data = json.loads(json.dumps(summary.as_dict()))
    assert data["converged"] is True and data["wrap_crossings"] == 0
    assert data["outcome"]["class"] == "upright"


def test_outcome_from_the_samples_alone():
    # Without a Drake run's recorded ẋ the final acceleration is the last two samples' difference.
    t = np.linspace(0.0, 5.0, 501)
    resting = np.tile([0.3, -0.2, 0.0, 0.0], (len(t), 1))
    summary = summarize_run(_run(t, resting, np.full_like(t, -2.5)))
    assert summary.outcome.name == "offset_equilibrium" and summary.outcome.holding_torque == -2.5
    np.testing.assert_allclose(summary.outcome.offset, [0.3, -0.2], rtol=0, atol=1e-15)  # wrapping rounds
    swinging = np.column_stack([np.sin(t), np.zeros_like(t), np.cos(t), np.zeros_like(t)])
    moving = summarize_run(_run(t, swinging, np.zeros_like(t)))
    assert moving.outcome.name == "no_equilibrium" and moving.outcome.approach is None  # no Jacobian: no estimate
    diverged = summarize_run(_run(t, swinging, np.zeros_like(t), status="diverged"))
    assert diverged.outcome.name == "diverged"
    assert summarize_run(_run(t, _decaying(t, [1.0, 0, 0, 0], rate=3.0), np.zeros_like(t))).outcome.name == "upright"

"""``qtoolkit simulate``: the JSON contract, the files it writes, bad input, a diverging run."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

JSON_KEYS = {
    "final_state", "converged", "time_to_upright", "peak_abs_u", "peak_abs_x3", "peak_abs_x4",
    "integral_u_squared", "integrator", "wrap_crossings", "cross_validation", "outcome",
}
#: 0.05 rad from the upright: a gentle, quick run (see tests/test_closed_loop.py).
GENTLE = "0.05,-0.03,0.02,0"


def _simulate(*arguments, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "qtoolkit", "simulate", *arguments], capture_output=True, text=True, timeout=timeout
    )


def test_json_contract_and_npz(tmp_path):
    """Through a real process, as a user runs it (the other runs below go through ``main`` in this
    process: the same code without another interpreter's 1.5-2 s of imports)."""
    out = tmp_path / "run.npz"
    result = _simulate("--x0", GENTLE, "--duration", "3", "--angles", "wrapped", "--json", "--out", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert JSON_KEYS <= set(data)
    assert len(data["final_state"]) == 4 and all(isinstance(v, float) for v in data["final_state"])
    assert isinstance(data["converged"], bool) and isinstance(data["wrap_crossings"], int)
    assert data["converged"] == (data["time_to_upright"] is not None)
    assert "runge_kutta3" in data["integrator"] and data["angles"] == "wrapped"
    assert data["cross_validation"]["agree"] is True
    saved = np.load(out)
    assert saved["x"].shape == (len(saved["t"]), 4)
    np.testing.assert_allclose(saved["x"][-1], data["final_state"], rtol=0, atol=0)
    assert json.loads(str(saved["metadata"]))["angles"] == "wrapped"


def test_readable_output_csv_and_html(tmp_path, cli_in_process):
    csv, html = tmp_path / "run.csv", tmp_path / "run.html"
    result = cli_in_process("simulate", "--x0", GENTLE, "--duration", "2", "--torque-limit", "50", "--out", str(csv), "--html", str(html))
    assert result.returncode == 0, result.stderr
    assert "converged:" in result.stdout and "cross-validation with solve_ivp" in result.stdout
    assert "±50 N·m" in result.stdout
    assert any(line.startswith("outcome: no_equilibrium — ") for line in result.stdout.splitlines())  # ±50 N·m: it swings
    rows = [line for line in csv.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
    assert rows[0].startswith("t [s],x1 [rad]") and len(rows) > 100
    assert html.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.html"]


def test_spong_controller_runs(cli_in_process):
    result = cli_in_process("simulate", "--x0", GENTLE, "--controller", "spong", "--duration", "1", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["controller"] == "spong" and JSON_KEYS <= set(data)


def test_diverging_run_exits_1_with_partial_output(tmp_path, cli_in_process):
    out, plot = tmp_path / "partial.csv", tmp_path / "partial.png"
    result = cli_in_process("simulate", "--x0", "3.14159,0,0,0", "--duration", "5", "--integrator", "explicit_euler", "--out", str(out),
                       "--plot", str(plot))
    assert result.returncode == 1
    assert plot.read_bytes()[:4] == b"\x89PNG"  # the partial run drawn too
    assert "diverged" in result.stderr and "Traceback" not in result.stderr
    rows = [line for line in out.read_text(encoding="utf-8").splitlines() if not line.startswith("#")][1:]
    last_time = float(rows[-1].split(",")[0])
    assert 0.0 < last_time < 5.0
    assert '# status: "diverged"' in out.read_text(encoding="utf-8")


#: Near the end state of the quotient law's 30-s run from hanging on Drake's damped plant: the
#: slow decay of that plant's closed loop, still outside the upright ball after 4 s.
SLOW_DECAY = "-0.08,0.2,0,0"


@pytest.mark.slow
def test_still_approaching_warns_with_a_duration_that_shows_the_arrival():
    short = _simulate("--plant", "drake", "--x0", SLOW_DECAY, "--duration", "4", "--json")
    assert short.returncode == 0, short.stderr
    data = json.loads(short.stdout)
    assert data["outcome"]["class"] == "no_equilibrium" and data["outcome"]["approach"]["decaying"] is True
    warnings = [line for line in short.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "--duration 4 is too short" in warnings[0], short.stderr
    suggested = warnings[0].split("--duration ")[2].split()[0]
    assert float(suggested) > data["outcome"]["approach"]["estimated_entry_time_s"]
    text = _simulate("--plant", "drake", "--x0", SLOW_DECAY, "--duration", "4")
    assert "outcome: no_equilibrium — " in text.stdout and "still approaching the upright" in text.stdout
    long = _simulate("--plant", "drake", "--x0", SLOW_DECAY, "--duration", suggested, "--json")
    assert long.returncode == 0 and json.loads(long.stdout)["converged"] is True, "the suggested horizon shows it"
    assert "warning:" not in long.stderr


@pytest.mark.parametrize("suffix", [".png", pytest.param(".pdf", marks=pytest.mark.slow)])
def test_plot(tmp_path, suffix, cli_in_process):
    path = tmp_path / f"run{suffix}"
    result = cli_in_process("simulate", "--x0", GENTLE, "--duration", "2.5", "--plot", str(path))
    assert result.returncode == 0, result.stderr
    assert path.read_bytes()[:4] == (b"\x89PNG" if suffix == ".png" else b"%PDF")
    assert f"wrote {path}" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # written atomically, nothing left over


@pytest.mark.parametrize(
    "arguments",
    [
        ["--x0", "0,0,0,0", "--plot", "run.txt"],
        ["--x0", "0,0,0,0", "--plot", "missing/run.png"],
        ["--x0", "0,0,0,0", "--plot", "."],
        ["--x0", "0,0,0,0", "--html", "same.png", "--plot", "same.png"],
        ["--x0", "1,2,3"],
        ["--x0", "nan,0,0,0"],
        ["--x0", "0,0,0,0", "--duration", "-1"],
        ["--x0", "0,0,0,0", "--duration", "0"],
        ["--x0", "0,0,0,0", "--controller", "lqr"],
        ["--x0", "0,0,0,0", "--plant", "pendubot"],
        ["--x0", "0,0,0,0", "--gains", "10,1,0,1"],
        ["--x0", "0,0,0,0", "--gains=-10,1,1,1"],
        ["--x0", "0,0,0,0", "--gains", "10,1,1"],
        ["--x0", "0,0,0,0", "--angles", "modulo"],
        ["--x0", "0,0,0,0", "--torque-limit", "-5"],
        ["--x0", "0,0,0,0", "--integrator", "leapfrog"],
        ["--x0", "0,0,0,0", "--out", "run.txt"],
        ["--x0", "0,0,0,0", "--urdf", "/nonexistent/acrobot.urdf"],
        ["--x0", "0,0,0,0", "--plant", "drake", "--urdf", "x.urdf"],
        ["--x0", "0,0,0,0", "--controller", "spong", "--gains", "1,1,1,1"],
        [],
    ],
    ids=lambda arguments: " ".join(arguments) or "no-x0",
)
def test_bad_input_is_one_line_exit_2(arguments, tmp_path, monkeypatch, cli_in_process):
    monkeypatch.chdir(tmp_path)
    _assert_refused(cli_in_process("simulate", *arguments), tmp_path)


@pytest.mark.parametrize("arguments", [["--x0", "nan,0,0,0"], pytest.param([], marks=pytest.mark.slow)],
                         ids=["nan", "no-x0"])
def test_bad_input_through_the_real_process_is_one_line_exit_2(arguments, tmp_path):
    """Two of the cases above in a fresh interpreter, as a user runs them (the second in the slow suite)."""
    result = subprocess.run(
        [sys.executable, "-m", "qtoolkit", "simulate", *arguments], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    _assert_refused(result, tmp_path)


def _assert_refused(result, tmp_path) -> None:
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    assert list(tmp_path.iterdir()) == []

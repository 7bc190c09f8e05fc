"""``qtoolkit doa | tune | robustness`` through the real command line: bad input and the JSON contract."""

from __future__ import annotations

import json
import socket
import subprocess
import sys

import numpy as np
import pytest


def _run(*arguments: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qtoolkit", *arguments], capture_output=True, text=True,
                          timeout=timeout)


def _unused_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


BAD_INPUTS = [
    (("doa", "--grid", "0"), "zero size"),
    (("doa", "--grid", "5,0"), "zero size"),
    (("doa", "--range-a", "1,1"), "empty"),
    (("doa", "--range-b", "2,-2"), "empty"),
    (("doa", "--axes", "x1,x1"), "distinct"),
    (("doa", "--controller", "spong", "--gains", "1,1,1,1"), "quotient controller"),
    (("doa", "--gains", "10,1,0,1"), "positive"),
    (("tune", "--samples", "0"), "positive integer"),
    (("tune", "--k2-range", "3,1"), "empty"),
    (("tune", "--limits", "20,-5"), "positive"),
    (("robustness", "--repeats", "0"), "positive integer"),
    (("robustness", "--scale-range", "1.2,1.2"), "empty"),
    (("robustness", "--scale-range=-1,1"), "positive"),
]


@pytest.mark.parametrize("arguments, fragment", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_one_line_and_exit_code_2(arguments, fragment, tmp_path, cli_in_process):
    _assert_refused(cli_in_process(*arguments, "--out", str(tmp_path / "out")), fragment, tmp_path)


def test_bad_input_through_the_real_process_is_one_line_and_exit_code_2(tmp_path):
    """One of the cases above in a fresh interpreter, as a user runs it."""
    (arguments, fragment), = [case for case in BAD_INPUTS if case[0] == ("doa", "--grid", "0")]
    _assert_refused(_run(*arguments, "--out", str(tmp_path / "out")), fragment, tmp_path)


def _assert_refused(completed, fragment, tmp_path) -> None:
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert fragment in lines[0]
    assert "Traceback" not in completed.stderr
    assert not (tmp_path / "out").exists()  # nothing half-written


@pytest.mark.parametrize("command", ["doa", *(pytest.param(name, marks=pytest.mark.slow) for name in ("tune", "robustness"))])
def test_unreachable_scheduler_is_one_line_and_exit_code_2(command, tmp_path):
    completed = _run(command, "--scheduler", f"tcp://127.0.0.1:{_unused_port()}", "--out", str(tmp_path / "out"),
                     timeout=120.0)
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the Dask scheduler" in lines[0], completed.stderr
    assert not (tmp_path / "out").exists()


def test_doa_json_contract_on_a_tiny_grid(tmp_path):
    completed = _run("doa", "--grid", "3,2", "--duration", "30", "--angles", "wrapped", "--json", "--out", str(tmp_path))
    assert completed.returncode == 0, completed.stderr
    data = json.loads(completed.stdout)
    assert {"controller", "family", "slice", "runs", "fraction", "counts", "criterion", "equilibria", "wall_seconds",
            "state_steps", "seed", "written"} <= set(data)
    assert data["runs"] == 6 and data["family"] == "quotient_wrapped"
    assert sum(data["counts"].values()) == 6
    assert 0.0 <= data["fraction"] <= 1.0
    with np.load(tmp_path / "doa_quotient_wrapped.npz") as arrays:
        assert arrays["success"].shape == (3, 2)
        assert float(arrays["fraction"]) == pytest.approx(data["fraction"], abs=1e-15)
    assert (tmp_path / "doa_quotient_wrapped_map.pdf").stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["doa_quotient_wrapped.npz", "doa_quotient_wrapped_map.pdf"]


@pytest.mark.slow
def test_tune_json_contract_on_a_tiny_search(tmp_path):
    completed = _run("tune", "--samples", "3", "--doa-grid", "2", "--doa-candidates", "1", "--doa-screen-grid", "2",
                     "--limits", "20,inf",
                     "--json", "--out", str(tmp_path))
    assert completed.returncode == 0, completed.stderr
    data = json.loads(completed.stdout)
    assert {"search", "saturation", "claims", "seed", "written"} <= set(data)
    assert data["search"]["samples"] == 3
    assert data["search"]["chosen"][0]["name"] == "paper"
    assert data["search"]["chosen"][0]["gains"] == [10.0, 1.0, 1.0, 1.0]
    assert data["saturation"]["limits"] == [20.0, None]
    assert len(data["saturation"]["rows"]) == 9  # three controllers × the paper's three initial states
    assert {claim["verdict"] for claim in data["claims"]} <= {"holds", "fails", "holds with qualification"}
    assert (tmp_path / "tune.npz").exists() and (tmp_path / "tune_pareto.pdf").exists()


@pytest.mark.slow
def test_robustness_json_contract_quick(tmp_path):
    completed = _run("robustness", "--quick", "--repeats", "1", "--duration", "2", "--json", "--out", str(tmp_path))
    assert completed.returncode == 0, completed.stderr
    data = json.loads(completed.stdout)
    assert {"controllers", "repeats", "seed", "criterion", "score", "perturbations", "claims", "written"} <= set(data)
    names = [perturbation["name"] for perturbation in data["perturbations"]]
    assert names[:8] == ["m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2"]
    assert {"damping b1 = b2", "position noise", "velocity noise", "torque noise", "control delay",
            "torque limit"} <= set(names)
    for perturbation in data["perturbations"]:
        for rates in perturbation["success_rate"].values():
            assert len(rates) == len(perturbation["levels"])
            assert all(0.0 <= rate <= 1.0 for rate in rates)
    assert (tmp_path / "robustness.npz").exists()

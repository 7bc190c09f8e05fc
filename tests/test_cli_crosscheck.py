"""``qtoolkit crosscheck`` through the real command: bad input, exit codes, the JSON contract."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from qtoolkit.checks.crosscheck import DEFAULT_SAMPLES, DEFAULT_SEED
from qtoolkit.robots.registry import bundled_urdf_path

DATA = Path(__file__).parent / "data"
BUNDLED_URDF_PATH = bundled_urdf_path("acrobot")
REQUIRED_TERM_NAMES = {"c1", "c2", "c3", "c4", "c5", "gamma", "f3", "f4", "g3", "g4", "M", "h", "phi", "f", "g"}


def crosscheck(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qtoolkit", "crosscheck", *arguments],
        capture_output=True,
        text=True,
        timeout=300,
    )


def assert_one_line_input_error(completed: subprocess.CompletedProcess, fragment: str) -> None:
    assert completed.returncode == 2, completed.stderr
    assert completed.stdout == ""
    lines = completed.stderr.splitlines()
    assert len(lines) == 1, completed.stderr
    assert "Traceback" not in completed.stderr
    assert fragment in lines[0]


@pytest.mark.parametrize(
    "arguments, fragment",
    [
        (["--urdf", str(DATA / "does_not_exist.urdf")], "URDF file not found"),
        (["--urdf", str(DATA / "malformed.urdf")], "malformed XML"),
        (["--urdf", str(DATA / "entity_bomb.urdf")], "DOCTYPE or ENTITY"),
        (["--urdf", str(DATA / "not_a_robot.urdf")], "expected <robot>"),
        (["--urdf", str(DATA / "three_joints.urdf")], "exactly two revolute or continuous joints"),
        (["--urdf", str(DATA / "prismatic_elbow.urdf")], "exactly two revolute or continuous joints"),
        (["--urdf", str(DATA / "nonparallel_axes.urdf")], "joint axes are not parallel"),
        (["--urdf", str(DATA / "zero_mass.urdf")], "non-positive mass"),
        (["--urdf", str(DATA / "negative_mass.urdf")], "negative mass"),
        (["--urdf", str(DATA / "negative_inertia.urdf")], "negative moment of inertia"),
        (["--urdf", str(DATA / "zero_axis_inertia.urdf")], "non-positive moment of inertia"),
        (["--urdf", str(DATA / "invalid_inertia_tensor.urdf")], "physically invalid inertia"),
        (["--urdf", str(DATA / "revolute_without_limits.urdf")], "does not specify limits"),
        (["--urdf", str(DATA)], "not a file"),
        (["--robot", "nope"], "unknown robot 'nope'"),
        (["--samples", "0"], "--samples"),
        (["--samples", "ten"], "--samples"),
        (["--seed", "-1"], "--seed"),
        (["--robot", "bundled", "--urdf", str(BUNDLED_URDF_PATH)], "not allowed with"),
    ],
    ids=lambda value: value if isinstance(value, str) else Path(value[-1]).stem,
)
def test_bad_input_is_one_line_exit_two(arguments, fragment, cli_in_process):
    assert_one_line_input_error(cli_in_process("crosscheck", *arguments), fragment)


def test_bad_input_through_the_real_process_is_one_line_exit_two():
    """One of the cases above in a fresh interpreter, as a user runs it."""
    assert_one_line_input_error(crosscheck("--urdf", str(DATA / "does_not_exist.urdf")), "URDF file not found")


def test_unreadable_urdf_is_one_line_exit_two(tmp_path):
    target = tmp_path / "unreadable.urdf"
    shutil.copy(BUNDLED_URDF_PATH, target)
    target.chmod(0)
    try:
        try:
            target.open("rb").close()
        except PermissionError:
            pass
        else:
            pytest.skip("running with privileges that read a mode-000 file (root)")
        assert_one_line_input_error(crosscheck("--urdf", str(target)), "not readable")
    finally:
        target.chmod(0o644)


@pytest.fixture(scope="module")
def bundled_json() -> tuple[subprocess.CompletedProcess, dict]:
    completed = crosscheck("--robot", "bundled", "--samples", "50", "--seed", "3", "--json")
    return completed, json.loads(completed.stdout)


def test_json_is_one_object_and_exit_zero(bundled_json):
    completed, payload = bundled_json
    assert completed.returncode == 0, completed.stderr
    assert isinstance(payload, dict)
    assert completed.stdout.strip().startswith("{") and completed.stdout.strip().endswith("}")


def test_json_top_level_contract(bundled_json):
    _, payload = bundled_json
    assert {"urdf", "params", "model_class", "terms", "tolerance", "samples", "seed"} <= set(payload)
    assert Path(payload["urdf"]).resolve() == BUNDLED_URDF_PATH.resolve()
    assert payload["samples"] == 50 and payload["seed"] == 3 and payload["tolerance"] == 1e-9
    assert {"m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2", "g", "b1", "b2"} <= set(payload["params"])
    assert isinstance(payload["model_class"]["fits"], bool)
    assert isinstance(payload["model_class"]["departure"], dict)


def test_json_terms_contract(bundled_json):
    _, payload = bundled_json
    terms = payload["terms"]
    assert {term["name"] for term in terms} == REQUIRED_TERM_NAMES
    for term in terms:
        assert term["source"] in {"printed", "derived"}
        assert term["reference"] in {"pinocchio", "drake_acrobot_plant", "drake_multibody"}
        assert term["verdict"] in {"agrees", "disagrees"}
        assert isinstance(term["max_abs_error"], float) and isinstance(term["max_rel_error"], float)
        assert term["verdict"] == ("agrees" if term["max_rel_error"] <= payload["tolerance"] else "disagrees")
    printed = {term["name"] for term in terms if term["source"] == "printed"}
    assert printed == {"c1", "c2", "c3", "c4", "c5", "gamma", "f3", "f4", "g3", "g4"}
    references = {term["reference"] for term in terms if term["source"] == "derived"}
    assert references == {"pinocchio", "drake_acrobot_plant", "drake_multibody"}


def test_json_printed_disagreements_carry_locating_evidence(bundled_json):
    _, payload = bundled_json
    for term in payload["terms"]:
        if term["source"] == "printed" and term["verdict"] == "disagrees":
            assert term["evidence"]["corrected_form"]["printed_minus_derived"] != "0"


def test_exit_code_follows_the_derived_model(bundled_json):
    completed, payload = bundled_json
    derived_agrees = all(t["verdict"] == "agrees" for t in payload["terms"] if t["source"] == "derived")
    assert completed.returncode == (0 if derived_agrees else 1) == payload["exit_code"]


def test_urdf_outside_the_model_class_exits_one(cli_in_process):
    completed = cli_in_process("crosscheck", "--robot", "double_pendulum", "--samples", "50", "--json")
    assert completed.returncode == 1, completed.stderr
    payload = json.loads(completed.stdout)
    assert payload["model_class"]["fits"] is False
    assert payload["model_class"]["departure"]["link1_centre_offset_m"] > 0
    assert any(t["verdict"] == "disagrees" for t in payload["terms"] if t["source"] == "derived")


def test_default_output_is_a_readable_table(cli_in_process):
    completed = cli_in_process("crosscheck", "--urdf", str(DATA / "flipped_elbow.urdf"), "--samples", "50")
    assert completed.returncode == 0, completed.stderr
    assert "agrees when max relative error <= 1e-09" in completed.stdout
    header = next(line for line in completed.stdout.splitlines() if line.startswith("term"))
    assert header.split() == ["term", "source", "reference", "max", "abs", "err", "max", "rel", "err", "verdict"]
    assert "model class: fits" in completed.stdout
    assert completed.stderr == ""


def test_help_lists_the_options():
    completed = subprocess.run(
        [sys.executable, "-m", "qtoolkit", "crosscheck", "--help"], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0
    for option in ("--urdf", "--robot", "--samples", "--seed", "--json"):
        assert option in completed.stdout
    help_text = " ".join(completed.stdout.split())
    # The robot names come from the registry, the defaults from the cross-check itself.
    assert ("bundled (alias table1), drake_acrobot, double_pendulum, double_pendulum_continuous, "
            "double_pendulum_simple (default: bundled)") in help_text
    assert f"random states (default {DEFAULT_SAMPLES})" in help_text
    assert f"random seed (default {DEFAULT_SEED})" in help_text


@pytest.mark.skipif(os.environ.get("QTOOLKIT_SKIP_ANALYSIS") == "1", reason="analysis script run disabled")
def test_analysis_script_runs():
    script = Path(__file__).resolve().parent.parent / "analysis" / "crosscheck.py"
    completed = subprocess.run(
        [sys.executable, str(script), "--robot", "double_pendulum_simple", "--samples", "20"],
        capture_output=True, text=True, timeout=300,
    )
    assert completed.returncode == 0, completed.stderr
    assert "derived model agrees" in completed.stdout

"""``qtoolkit involutivity``: the JSON contract, the table, and bad input (one line, exit 2)."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from functools import lru_cache

import pytest

from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.registry import bundled_urdf_path
from qtoolkit.robots.urdf_gen import two_link_urdf_text

DISTRIBUTION_KEYS = {
    "name",
    "rank",
    "involutive",
    "method",
    "min_singular_value",
    "smallest_retained_relative",
    "largest_discarded_relative",
    "augmented_smallest_retained_relative",
    "augmented_largest_discarded_relative",
    "singular_values",
    "augmented_singular_values",
    "brackets_in_span",
}


def run_cli(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qtoolkit", "involutivity", *arguments],
        capture_output=True,
        text=True,
        timeout=600,
    )


@lru_cache(maxsize=None)
def json_output(*arguments: str) -> tuple[int, dict]:
    """``qtoolkit involutivity ARGS --json`` through ``main`` in this process (the text output and a
    refusal below go through a real process, and so do the golden contract's JSON runs)."""
    from qtoolkit.cli.main import main

    stdout = io.StringIO()
    with redirect_stdout(stdout), redirect_stderr(io.StringIO()):
        code = main(["involutivity", *arguments, "--json"])
    return code, json.loads(stdout.getvalue()) if stdout.getvalue() else {}


CASES = [
    ("--system", "acrobot", "--method", "both", "--samples", "8"),
    ("--system", "pendubot", "--method", "numeric"),
    ("--system", "cartpole", "--method", "symbolic", "--samples", "5", "--seed", "3"),
]


@pytest.mark.parametrize("arguments", CASES, ids=["acrobot-both", "pendubot-numeric", "cartpole-symbolic"])
def test_json_contract(arguments):
    code, output = json_output(*arguments)
    assert code == 0
    system = arguments[1]
    methods = ["symbolic", "numeric"] if "both" in arguments else [arguments[3]]
    assert output["system"] == system
    assert output["methods"] == methods
    names = [(entry["name"], entry["method"]) for entry in output["distributions"]]
    assert names == [(f"Delta{k}", method) for method in methods for k in range(4)]
    for entry in output["distributions"]:
        assert DISTRIBUTION_KEYS <= set(entry)
        assert len(entry["singular_values"]) == output["samples"]
        # The printed singular values support the printed rank at every sample.
        for row in entry["singular_values"]:
            assert sum(value > output["rank_tolerance"] * row[0] for value in row) == entry["rank"]
    assert isinstance(output["feedback_linearizable"], bool)
    assert output["self_consistent"] is True
    assert {claim["verdict"] for claim in output["claims"]} <= {"holds", "fails"}


def test_both_methods_agree_in_the_json():
    _, output = json_output(*CASES[0])
    assert output["agreement"]["agree"] is True
    assert output["agreement"]["max_relative_difference"] <= output["agreement"]["tolerance"]
    by_method = {}
    for entry in output["distributions"]:
        by_method.setdefault(entry["name"], {})[entry["method"]] = (entry["rank"], entry["involutive"])
    assert all(pair["symbolic"] == pair["numeric"] for pair in by_method.values())
    assert output["feedback_linearizable_by_method"]["symbolic"] == output["feedback_linearizable_by_method"]["numeric"]


def test_seed_and_samples_change_the_states():
    _, first = json_output("--system", "pendubot", "--method", "numeric")
    _, second = json_output("--system", "pendubot", "--method", "numeric", "--seed", "1", "--samples", "7")
    assert first["samples"] == 20 and second["samples"] == 7
    assert first["distributions"][1]["singular_values"][0] != second["distributions"][1]["singular_values"][0]


def test_urdf_is_numeric_by_default():
    code, output = json_output("--urdf", str(bundled_urdf_path("cartpole")))
    assert code == 0
    assert output["system"] == "urdf" and output["methods"] == ["numeric"]
    assert output["numeric_model"]["actuated_joint"] == "cart"
    assert output["claims"] == []


def test_default_table_lists_every_distribution_with_singular_values():
    completed = run_cli("--system", "cartpole", "--method", "numeric", "--samples", "4")
    assert completed.returncode == 0, completed.stderr
    for name in ("Delta0", "Delta1", "Delta2", "Delta3"):
        assert name in completed.stdout
    assert "Feedback linearizable" in completed.stdout and "σ ≤ 1e-09 σ₁" in completed.stdout


def not_input_affine_urdf(tmp_path) -> str:
    text = two_link_urdf_text(AcrobotParams.table1(), actuated_joint="elbow", robot_name="t", header="t")
    text = text.replace("</robot>", '<transmission name="x"><joint name="shoulder"/></transmission></robot>')
    path = tmp_path / "two_inputs.urdf"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (("--system", "unicycle"), "invalid choice"),
        (("--urdf", "/nonexistent/robot.urdf"), "not found"),
        (("--urdf", "TWO_INPUTS"), "not input-affine with one input"),
        (("--urdf", "TWO_INPUTS", "--method", "symbolic"), "needs a named system"),
        (("--system", "acrobot", "--urdf", "x.urdf"), "not allowed with"),
        (("--samples", "0"), "positive integer"),
        (("--seed", "-1"), "non-negative"),
    ],
    ids=["unknown-system", "missing-urdf", "two-inputs", "urdf-symbolic", "both-sources", "samples-0", "seed"],
)
def test_bad_input_is_one_line_and_exit_code_2(arguments, message, tmp_path, cli_in_process):
    arguments = tuple(not_input_affine_urdf(tmp_path) if a == "TWO_INPUTS" else a for a in arguments)
    _assert_refused(cli_in_process("involutivity", *arguments), message)


def test_bad_input_through_the_real_process_is_one_line_and_exit_code_2():
    """One of the cases above in a fresh interpreter, as a user runs it."""
    _assert_refused(run_cli("--urdf", "/nonexistent/robot.urdf"), "not found")


def _assert_refused(completed, message) -> None:
    assert completed.returncode == 2
    assert completed.stdout == ""
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert "Traceback" not in completed.stderr

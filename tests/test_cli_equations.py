"""``qtoolkit equations``: the JSON contract, the table, exit codes and bad input (real subprocesses)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from qtoolkit.checks.equations import CHECK_IDS

COMMAND = [sys.executable, "-m", "qtoolkit", "equations"]


def run(*arguments: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*COMMAND, *arguments], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def json_run() -> subprocess.CompletedProcess:
    return run("--json", "--samples", "12", "--seed", "3")


@pytest.fixture(scope="module")
def table_run() -> subprocess.CompletedProcess:
    """The default output (a table), of the same samples and seed as the JSON run."""
    return run("--samples", "12", "--seed", "3")


def test_json_run_exits_zero_with_the_documented_keys(json_run):
    assert json_run.returncode == 0, json_run.stderr
    content = json.loads(json_run.stdout)
    assert {"equations", "self_consistency"} <= set(content)
    assert content["samples"] == 12 and content["seed"] == 3
    assert [entry["id"] for entry in content["equations"]] == list(CHECK_IDS)
    for entry in content["equations"]:
        assert {"id", "verdict", "max_residual", "premise", "corrected"} <= set(entry)
        assert entry["verdict"] in ("holds", "fails")
        assert entry["max_residual"] is None or isinstance(entry["max_residual"], float)
        assert isinstance(entry["premise"], str) and entry["premise"]
        assert entry["corrected"] is None or isinstance(entry["corrected"], str)
        for reading in entry["readings"]:
            assert {"premise", "verdict", "max_residual"} <= set(reading)
    assert content["self_consistency"]["passed"] is True
    assert all(check["passed"] for check in content["self_consistency"]["checks"])


def test_the_table_shows_the_one_verdict_per_claim_as_the_json_does(json_run, table_run):
    """One verdict per claim everywhere: the table's verdict column is the JSON's claim_verdict
    (holds with qualification where the main premise holds and another reading fails)."""
    verdicts = {entry["id"]: entry["claim_verdict"] for entry in json.loads(json_run.stdout)["equations"]}
    assert "holds with qualification" in verdicts.values(), "eq. (7), ζ, eq. (9) and y3d hold only with qualification"
    table = table_run
    assert table.returncode == 0, table.stderr
    lines = table.stdout.splitlines()
    for identifier, verdict in verdicts.items():
        line = next(line for line in lines if line.startswith(f"{identifier} "))
        shown = re.match(rf"{re.escape(identifier)}\s+(holds with qualification|holds|fails)\s", line)
        assert shown is not None and shown.group(1) == verdict, line
    counts = {verdict: list(verdicts.values()).count(verdict) for verdict in ("holds", "holds with qualification", "fails")}
    assert (f"{counts['holds']} hold, {counts['holds with qualification']} hold with qualification, "
            f"{counts['fails']} fail") in table.stdout


def test_the_default_output_is_a_table_naming_every_check(table_run):
    completed = table_run
    assert completed.returncode == 0, completed.stderr
    for identifier in CHECK_IDS:
        assert f"\n{identifier} " in completed.stdout
    assert "self-consistency of the recomputed sweep" in completed.stdout
    assert completed.stderr == ""


@pytest.mark.parametrize(
    "arguments",
    [
        ["--samples", "0"],
        ["--samples", "-4"],
        ["--samples", "many"],
        ["--seed", "-1"],
        ["--seed", "1.5"],
        ["--no-such-flag"],
    ],
)
def test_bad_input_is_one_line_on_stderr_and_exit_code_2(arguments, cli_in_process):
    _assert_refused(cli_in_process("equations", *arguments))


def test_bad_input_through_the_real_process_is_one_line_on_stderr_and_exit_code_2():
    """One of the cases above in a fresh interpreter, as a user runs it."""
    _assert_refused(run("--samples", "many", timeout=60))


def _assert_refused(completed) -> None:
    assert completed.returncode == 2
    assert completed.stdout == ""
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in completed.stderr
    assert "error" in lines[0]


def test_a_failing_self_consistency_exits_one(monkeypatch, capsys):
    """The exit-1 path, in-process: a report whose self-consistency check failed."""
    from qtoolkit.checks import equations
    from qtoolkit.checks.equation_results import EquationReport, SelfCheck
    from qtoolkit.cli import main as cli
    from qtoolkit.core.params import AcrobotParams

    def broken(*, samples, seed):
        failing = SelfCheck("phi_annihilates_g", "stand-in failure", float("inf"), 1e-9, False)
        return EquationReport(
            checks=(), self_consistency=(failing,), params=AcrobotParams.table1(), samples=samples, seed=seed
        )

    monkeypatch.setattr(equations, "run_equation_checks", broken)
    code = cli.main(["equations", "--samples", "4", "--json"])
    captured = capsys.readouterr()
    assert code == 1
    assert json.loads(captured.out)["self_consistency"]["passed"] is False
    assert captured.err.strip().count("\n") == 0 and "self-consistency" in captured.err

"""``qtoolkit compare``: the JSON contract on a short run, the text table, and bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

#: Drake's run_swing_up test state θ = (0.1, −0.1, 0, 0.02) in the paper's x (x1 = θ1 − π).
DRAKE_TEST_X0 = "-3.041592653589793,-0.1,0,0.02"
SHORT = ["--duration", "0.5", "--plants", "drake,table1", "--controllers", "spong,drake_spong", f"--x0={DRAKE_TEST_X0}"]
ROW_KEYS = {
    "plant", "initial_state", "x0", "controller", "kind", "angles", "design", "torque_limit", "status",
    "message", "converged", "time_to_upright", "peak_abs_u", "integral_u_squared", "peak_abs_x3",
    "peak_abs_x4", "wrap_crossings", "final_state", "final_state_wrapped", "cross_validation", "start",
    "departure_time", "integrator", "wall_time_s", "outcome",
    "spong_parameters",
}


def _compare(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qtoolkit", "compare", *arguments],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def json_run() -> subprocess.CompletedProcess:
    return _compare(*SHORT, "--json")


def test_json_is_a_list_of_rows(json_run):
    assert json_run.returncode == 0, json_run.stderr
    rows = json.loads(json_run.stdout)
    assert isinstance(rows, list) and len(rows) == 4
    assert all(set(row) == ROW_KEYS for row in rows)
    assert [(row["plant"], row["kind"]) for row in rows] == [
        ("drake", "spong"), ("drake", "drake_spong"), ("table1", "spong"), ("table1", "drake_spong")]
    assert all(row["start"]["can_start"] and row["cross_validation"]["same_outcome"] for row in rows)


def test_progress_goes_to_stderr(json_run):
    lines = json_run.stderr.strip().splitlines()
    assert len(lines) == 4 and lines[0].startswith("[1/4] drake")


def test_text_table_and_figures(tmp_path):
    result = _compare("--duration", "0.3", "--plants", "drake", "--controllers", "drake_spong",
                      f"--x0={DRAKE_TEST_X0}", "--figures", str(tmp_path / "figures"))
    assert result.returncode == 0, result.stderr
    header = result.stdout.splitlines()[0].split()
    assert header[:2] == ["plant", "initial"] and "controller" in header and "outcome" in header
    assert "Drake spong" in result.stdout and "runge_kutta5" in result.stdout
    assert (tmp_path / "figures" / "effort.svg").is_file()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--duration", "-1"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--plants", "moon"], "unknown plant"),
        (["--controllers", "lqr"], "unknown controller"),
        (["--x0", "1,2,3"], "--x0"),
        (["--x0", "nan,0,0,0"], "--x0"),
        (["--torque-limits", "-5"], "--torque-limits"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_input_is_one_line_exit_2(arguments, message, cli_in_process):
    _assert_refused(cli_in_process("compare", *arguments), message)


def test_bad_input_through_the_real_process_is_one_line_exit_2():
    """One of the cases above in a fresh interpreter, as a user runs it."""
    _assert_refused(_compare("--x0", "nan,0,0,0"), "--x0")


def _assert_refused(result, message) -> None:
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and message in result.stderr
    assert "Traceback" not in result.stderr and result.stdout == ""


def test_unwritable_figures_directory_fails_before_running(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = _compare("--figures", str(blocker / "sub"))
    assert result.returncode == 2 and "cannot write to" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_workers_default_to_every_available_core():
    from qtoolkit.cli.main import build_parser
    from qtoolkit.core.processes import available_cores

    assert build_parser().parse_args(["compare"]).workers == available_cores()


@pytest.mark.parametrize(("signal_number", "workers", "exit_code"),
                         [(signal.SIGINT, "1", 130), pytest.param(signal.SIGTERM, "2", 143, marks=pytest.mark.slow)])
def test_an_interrupt_keeps_the_runs_already_finished(signal_number, workers, exit_code):
    # Eight 30-s runs (quotient in both angle treatments, both Spongs, from two states) of about a
    # second each: the signal is sent when the first has finished, while the others run. (At 10 s
    # a run takes 0.2-0.5 s, and on a loaded machine all eight once finished before the signal.)
    arguments = ["--duration", "30", "--plants", "drake", "--controllers", "spong,drake_spong,quotient",
                 f"--x0={DRAKE_TEST_X0}", "--x0=0.3,0.2,0,0", "--workers", workers, "--json"]
    # Ctrl-C's default disposition in the child, as in a terminal: a test runner started in the
    # background by a shell without job control inherits SIGINT ignored, and so would the child.
    process = subprocess.Popen([sys.executable, "-m", "qtoolkit", "compare", *arguments], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        for line in process.stderr:
            if line.startswith("[1/8]"):
                break
        process.send_signal(signal_number)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == exit_code, stderr
    rows = json.loads(stdout)
    assert 1 <= len(rows) < 8 and all(set(row) == ROW_KEYS for row in rows)
    assert "interrupted: printing the" in stderr and "Traceback" not in stderr


def test_the_tuned_spong_controller_is_chosen_by_its_own_name():
    """``--controllers spong_tuned`` names the Spong choice made for one plant (it carries its tuned
    parameters and torque bound); ``spong`` the one with Drake's gains, whatever it carries."""
    from dataclasses import replace

    from qtoolkit.cli.commands.compare import TUNED_SPONG, _kind
    from qtoolkit.control.registry import ControllerChoice
    from qtoolkit.control.spong import SpongControllerParameters

    parameters = replace(SpongControllerParameters.drake_default(), torque_bound=40.0)
    assert _kind(ControllerChoice.spong(parameters=parameters, tuned_for="table1")) == TUNED_SPONG
    assert _kind(ControllerChoice.spong()) == "spong"
    assert _kind(ControllerChoice.quotient("unwrapped")) == "quotient"
    assert _kind(ControllerChoice.drake_spong()) == "drake_spong"

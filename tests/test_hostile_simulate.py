"""Hostile input to ``simulate``, ``compare`` and ``eig`` (issue 15, items 3 and 4).

Each reproduction of the issue runs through the real command line, in-process
(:func:`qtoolkit.cli.main.main`, output captured at the file-descriptor level so that LAPACK's own
prints would be seen), under a pytest timeout, and asserts the exit code, exactly one stderr line,
no traceback, a bounded wall time and a bounded growth of the process's peak memory. The limits
themselves (:data:`qtoolkit.sim.simulation.MAX_DURATION`, ``MAX_STEPS_PER_SECOND``,
:data:`qtoolkit.control.registry.MAX_GAIN`, …) are tested at their edges as library calls.
"""

from __future__ import annotations

import os
import resource
import tempfile
import time

import numpy as np
import pytest

from qtoolkit.cli.main import main
from qtoolkit.control.registry import MAX_GAIN, check_gain_limit, choice_from_name, make_controller
from qtoolkit.core.errors import InputError
from qtoolkit.robots.registry import named_plant
from qtoolkit.sim.reference import integrate_reference, reference_for
from qtoolkit.sim.simulation import (
    DEFAULT_LOG_PERIOD,
    DEFAULT_MAX_STEP,
    DIVERGENCE_BOUND,
    MAX_DURATION,
    MAX_STEPS_PER_SECOND,
    ClosedLoopRun,
    check_initial_state,
    check_run_size,
    simulate_closed_loop,
)

#: Wall time [s] within which a refusal must come: it is made before any law is compiled or
#: any step is taken (the slowest part is argument parsing and the first Drake import).
REFUSAL_SECONDS = 10.0
#: Growth of the test process's peak resident memory [KiB] that a refusal may cause: none is
#: expected; the 1e5 rad/s start used to grow by 5.8 GB.
REFUSAL_MEMORY_KIB = 200 * 1024
#: Gains that make the swing-up from hanging too stiff for any explicit integrator (measured:
#: 4e7 Drake steps per simulated second, |u| ~1e7 N·m within 0.05 s).
STIFF_GAINS = "100,10,10,10"
HANGING = "3.14159,0,0,0"
GENTLE = "0.05,-0.03,0.02,0"


@pytest.fixture(scope="module", autouse=True)
def _derivations_on_disk():
    """The symbolic linearisation ``eig --place`` reads, derived before any command is timed: on a
    cold cache (a fresh clone, or any change to the sources) deriving it once takes seconds of
    sympy, which is not the command's work; the commands then read it from the disk cache."""
    from qtoolkit.checks.linearization import symbolic_linearization

    symbolic_linearization()


def _run_cli(capfd, arguments):
    """Exit code, stdout, stderr lines, wall time and peak-memory growth of one in-process command."""
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    started = time.perf_counter()
    code = main(arguments)
    elapsed = time.perf_counter() - started
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    out, err = capfd.readouterr()
    return code, out, err.strip().splitlines(), elapsed, grown


def _assert_one_line(code, err, expected_code, fragment):
    assert code == expected_code, err
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "DLASCL" not in err[0]
    assert fragment in err[0], err


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "arguments, fragment",
    [
        # Issue 15 item 3: 5.8 GB then a MemoryError; a hang; two hangs in the controller.
        (["simulate", "--x0", "0,0,1e5,0", "--duration", "2"], "divergence bound"),
        (["simulate", "--x0", "0,0,2e4,0", "--duration", "2"], "divergence bound"),
        (["simulate", "--x0", "1e308,0,0,0", "--duration", "2"], "divergence bound"),
        (["simulate", "--x0", "0,0,0,0", "--gains", "1e308,1,1,1", "--duration", "2"], "exceeds the limit"),
        # Runs for ages: a horizon past the limit, and a step that alone needs 2e9 steps.
        (["simulate", "--x0", "0,0,0,0", "--duration", "1e9"], f"limit of {MAX_DURATION:g} s"),
        (["simulate", "--x0", "0,0,0,0", "--duration", "2", "--max-step", "1e-9"], "integrator steps"),
        (["compare", "--duration", "1e9"], f"limit of {MAX_DURATION:g} s"),
        (["compare", "--duration", "200"], "of simulated time"),
        (["compare", "--x0", "1e308,0,0,0"], "divergence bound"),
        # Issue 15 item 4: Drake's RuntimeError and LAPACK's DLASCL lines.
        (["eig", "--gains", "1e308,1,1,1"], "exceeds the limit"),
        (["eig", "--place=-1e300,-1,-1,-1"], "--place"),
    ],
    ids=lambda value: " ".join(value) if isinstance(value, list) else None,
)
def test_reproduction_is_refused_at_once(capfd, arguments, fragment):
    code, out, err, elapsed, grown = _run_cli(capfd, arguments)
    _assert_one_line(code, err, 2, fragment)
    assert out == ""
    assert elapsed < REFUSAL_SECONDS
    assert grown < REFUSAL_MEMORY_KIB


@pytest.fixture()
def folder(tmp_path):
    (tmp_path / "taken.csv").mkdir()
    (tmp_path / "taken.html").mkdir()
    (tmp_path / "plain.txt").write_text("not a folder", encoding="utf-8")
    return tmp_path


@pytest.mark.timeout(120)
@pytest.mark.parametrize(
    "outputs, fragment",
    [
        (["--out", "taken.csv"], "is a directory"),
        (["--html", "taken.html"], "is a directory"),
        (["--out", "plain.txt/run.csv"], "is not a directory"),
        (["--html", "plain.txt/run.html"], "is not a directory"),
        (["--out", "missing/run.npz"], "does not exist"),
        (["--out", "run.csv", "--html", "run.csv"], "the same file"),
    ],
    ids=lambda value: " ".join(value) if isinstance(value, list) else None,
)
def test_unwritable_output_is_refused_before_computing(capfd, folder, monkeypatch, outputs, fragment):
    monkeypatch.chdir(folder)
    before = sorted(path.name for path in folder.iterdir())
    code, out, err, elapsed, _ = _run_cli(capfd, ["simulate", "--x0", GENTLE, "--duration", "2", *outputs])
    _assert_one_line(code, err, 2, fragment)
    assert out == "" and elapsed < REFUSAL_SECONDS
    assert sorted(path.name for path in folder.iterdir()) == before


def _unwritable_folder():
    """A folder where not even root can create a file (sysfs), or None where there is none."""
    for candidate in ("/sys", "/proc/self"):
        if not os.path.isdir(candidate):
            continue
        try:
            with tempfile.NamedTemporaryFile(dir=candidate):
                pass
        except OSError:
            return candidate
    return None


@pytest.mark.timeout(120)
@pytest.mark.parametrize("option, name", [("--out", "run.csv"), ("--html", "run.html")])
def test_read_only_folder_is_refused_before_computing(capfd, option, name):
    # Tests run as root here, for whom permission bits do not stop a write: sysfs does.
    folder = _unwritable_folder()
    if folder is None:
        pytest.skip("no folder that refuses writes to this user")
    code, out, err, elapsed, _ = _run_cli(capfd, ["simulate", "--x0", GENTLE, option, os.path.join(folder, name)])
    _assert_one_line(code, err, 2, "cannot write")
    assert out == "" and elapsed < REFUSAL_SECONDS


@pytest.mark.timeout(120)
def test_too_stiff_run_stops_with_its_partial_output(capfd, tmp_path):
    # A small allowance makes the stop quick; the default (1e5 per simulated second) stops the
    # same run after 1e5 steps, about 10 s.
    out = tmp_path / "partial.csv"
    code, stdout, err, elapsed, _ = _run_cli(capfd, [
        "simulate", "--x0", HANGING, "--gains", STIFF_GAINS, "--duration", "2", "--max-steps-per-second", "2000",
        "--out", str(out),
    ])
    # Besides the failure, stderr names the partial file written, as for a diverged run.
    assert err[:-1] == [f"wrote {out}"]
    _assert_one_line(code, err[-1:], 1, "too stiff")
    assert "--max-steps-per-second" in err[-1]
    assert elapsed < 60.0
    text = out.read_text(encoding="utf-8")
    assert '# status: "integrator_failed"' in text
    rows = [line for line in text.splitlines() if not line.startswith("#")][1:]
    assert len(rows) >= 2 and 0.0 < float(rows[-1].split(",")[0]) < 2.0
    assert "cross-validation with solve_ivp" in stdout


@pytest.fixture(scope="module")
def table1():
    return named_plant("table1")


def _quotient(plant, gains=None):
    return make_controller(choice_from_name("quotient", gains=gains, angles="unwrapped"), plant.params)


@pytest.mark.timeout(120)
def test_drake_step_allowance_stops_a_stiff_closed_loop(table1):
    allowance = 2000.0
    run = simulate_closed_loop(plant=table1, controller=_quotient(table1, [100, 10, 10, 10]),
                               x0_paper=(np.pi, 0, 0, 0), duration=2.0, max_steps_per_second=allowance)
    assert run.status == "integrator_failed" and "too stiff" in run.message
    assert run.extras["too_stiff"] is True
    # The monitor stops at the first step past the allowance, the first second counted whole.
    assert run.extras["integrator_steps"] == int(allowance) + 1
    assert 0.0 < run.t[-1] < 1.0 and len(run.t) >= 2 and np.all(np.isfinite(run.x))


@pytest.mark.timeout(120)
def test_reference_evaluation_allowance_stops_a_stiff_closed_loop(table1):
    allowance = 5000.0
    run = integrate_reference(params=table1.params, controller=_quotient(table1, [100, 10, 10, 10]),
                              x0_paper=(np.pi, 0, 0, 0), duration=2.0, max_evaluations_per_second=allowance)
    assert run.status == "integrator_failed" and "too stiff" in run.message
    # It stops at the end of the step that went past the allowance: DOP853 makes 12 evaluations
    # a step (3 more for the interpolant of a step that holds a sample), and a rejected step (11
    # more) can come before it.
    assert allowance < run.extras["derivative_evaluations"] <= allowance + 48
    assert 0.0 < run.t[-1] < 1.0 and np.all(np.isfinite(run.x))


@pytest.mark.timeout(120)
def test_reference_of_a_run_stopped_at_once_samples_on_the_log_period(table1):
    # The MemoryError's cause: a Drake run that stopped 8.5e-9 s after its start gave a median
    # sample gap of 8.5e-9 s, and the reference was asked for 2 / 8.5e-9 = 2.35e8 sample times.
    controller = _quotient(table1)
    x0 = np.array([0.05, -0.03, 0.02, 0.0])
    stopped = ClosedLoopRun(
        t=np.array([0.0, 8.5e-9]), x=np.vstack([x0, x0]), u=np.zeros(2), controller="quotient", plant="table1",
        integrator="test", torque_limit=None, status="diverged", message="diverged at once",
        extras={"requested_duration": 2.0, "log_period": DEFAULT_LOG_PERIOD},
    )
    reference = reference_for(stopped, plant=table1, controller=controller)
    assert reference.status == "ok"
    # The two Drake samples, every log period from the stop to the end, and the end itself.
    assert len(reference.t) <= 2 + int(2.0 / DEFAULT_LOG_PERIOD) + 1


@pytest.mark.parametrize("component", range(4))
def test_initial_state_bound_is_the_divergence_bound(component):
    at_bound = np.zeros(4)
    at_bound[component] = -DIVERGENCE_BOUND
    np.testing.assert_array_equal(check_initial_state(at_bound), at_bound)
    beyond = at_bound.copy()
    beyond[component] = np.nextafter(-DIVERGENCE_BOUND, -np.inf)
    with pytest.raises(InputError, match=f"x{component + 1} = "):
        check_initial_state(beyond)


def test_gain_limit_edges():
    assert check_gain_limit([MAX_GAIN, 1.0, 1.0, MAX_GAIN]) == (MAX_GAIN, 1.0, 1.0, MAX_GAIN)
    with pytest.raises(InputError, match="k3"):
        check_gain_limit([1.0, 1.0, np.nextafter(MAX_GAIN, np.inf), 1.0])
    with pytest.raises(InputError, match="positive and finite"):
        check_gain_limit([1.0, 1.0, 1.0, 0.0])


def test_run_size_edges():
    # At the limit horizon with the default steps: 1e5 steps at least (±1 for the rounding of
    # 1000 / 0.01), within the allowance.
    assert abs(check_run_size(duration=MAX_DURATION, max_step=DEFAULT_MAX_STEP) - MAX_DURATION / DEFAULT_MAX_STEP) <= 1
    with pytest.raises(InputError, match="longer than the limit"):
        check_run_size(duration=np.nextafter(MAX_DURATION, np.inf), max_step=DEFAULT_MAX_STEP)
    # The smallest step accepted is 1 / MAX_STEPS_PER_SECOND: twice it passes, half of it not.
    smallest = 1.0 / MAX_STEPS_PER_SECOND
    assert check_run_size(duration=2.0, max_step=2 * smallest) == pytest.approx(1.0 / smallest, abs=1)
    with pytest.raises(InputError, match="integrator steps"):
        check_run_size(duration=2.0, max_step=smallest / 2)
    with pytest.raises(InputError, match="samples"):
        check_run_size(duration=100.0, max_step=DEFAULT_MAX_STEP, log_period=1e-5, max_steps_per_second=1e9)

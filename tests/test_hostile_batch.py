"""Hostile input to the batch commands and the sample-count options (issue 15, items 3, 4, 6, 7).

Every request past a documented limit is refused before any work, with one line giving the
estimate and the limit, within seconds and under a 2 GiB address-space limit (the requests asked
for 7.45 GiB to 9.5 TiB before); every bad ``--out`` is refused before computing; an output set
replaces the previous one whole or not at all and keeps the files' permissions; a malformed
scheduler address, a scheduler killed mid-run and a cluster without workers are each one line.
"""

from __future__ import annotations

import os
import re
import resource
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from qtoolkit.cli.main import main
from qtoolkit.core.errors import ComputationFailed, InputError

#: Address-space limit of the refused requests [bytes]: a refused request must not allocate; the
#: command's imports need about 1 GiB of address space (a full ``doa --grid 2`` runs within 1.5 GiB).
REFUSAL_ADDRESS_SPACE = 2 * 2**30
#: Wall time allowed for a refusal [s] (they take about 1 s on this project's machine, imports included).
REFUSAL_SECONDS = 15.0
#: Time allowed from a scheduler's SIGKILL to the command's exit [s] (measured: about 1.5 s).
LOST_SCHEDULER_SECONDS = 10.0

TABLE1_MAP = ("--grid", "2", "--step", "0.5", "--duration", "2", "--no-equilibria", "--no-progress")


def _limit_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (REFUSAL_ADDRESS_SPACE, REFUSAL_ADDRESS_SPACE))


def _start(*arguments: str, limit_memory: bool = False) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "qtoolkit", *arguments], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=_limit_address_space if limit_memory else None)


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


# -- limits: refused up front, with the estimate and the limit -------------------------------------

BLOW_UPS = {
    "doa --grid 10000": (("doa", "--grid", "10000"), r"1\.5e\+12 state-steps .*exceed the limit of 3e\+09.*95\.4 GiB"),
    "doa --grid 100000": (("doa", "--grid", "100000"), r"1\.5e\+14 state-steps .*limit of 3e\+09"),
    # 100 × 100 runs and the step check on 625 of them at h/2 (3 × their steps): 11 875 full-length runs.
    "doa --duration 1e9": (("doa", "--duration", "1e9"), r"5\.94e\+15 state-steps .*limit of 3e\+09"),
    "doa --step 1e-9": (("doa", "--step", "1e-9"), r"3\.56e\+14 state-steps .*limit of 3e\+09"),
    "doa duration/step overflows": (("doa", "--grid", "2", "--step", "1e-300", "--duration", "1e300"),
                                    r"overflows a float.*limit of 3e\+09"),
    "doa --grid 1,100000000 (memory)": (("doa", "--grid", "1,100000000", "--step", "2", "--duration", "2"),
                                        r"95\.4 GiB of memory exceeds the limit of 4 GiB"),
    "tune --samples 100000000": (("tune", "--samples", "100000000"), r"state-steps .*limit of 3e\+09.*GiB"),
    "robustness --repeats 10000000": (("robustness", "--repeats", "10000000"),
                                      r"3×145×10000000 runs.*limit of 3e\+09.*1\.38e\+03 GiB"),
    "robustness --scale-levels 1e9": (("robustness", "--scale-range", "0.5,1.5", "--scale-levels", "1000000000",
                                       "--repeats", "1"), r"limit of 3e\+09"),
    "crosscheck --samples 1e9": (("crosscheck", "--samples", "1000000000"),
                                 r"--samples 1000000000 \(about 4\.2 days\) exceeds the limit of 100000 states"),
    "crosscheck --samples 1e7": (("crosscheck", "--samples", "10000000"), r"exceeds the limit of 100000 states"),
    "equations --samples 1e7": (("equations", "--samples", "10000000"), r"exceeds the limit of 100000 states"),
    "involutivity --samples 1e5": (("involutivity", "--samples", "100000"), r"exceeds the limit of 2000 states"),
}


def _selected_cases(request, test, parameter: str) -> list:
    """The values of ``parameter`` of the cases of ``test`` that this run will run (``-m``, ``-k``
    and the slow mark applied): what a module fixture shared by them needs to compute, and no more."""
    return [item.callspec.params[parameter] for item in request.session.items
            if getattr(item, "originalname", None) == test.__name__ and hasattr(item, "callspec")]


def _run_two_at_a_time(commands: dict, *, limit_memory: bool = False) -> dict:
    """Run each command through the real CLI, two at a time (this machine's two cores), each timed on
    its own: name → (exit code, stderr, seconds)."""
    from concurrent.futures import ThreadPoolExecutor

    def run(arguments):
        started = time.perf_counter()
        completed = subprocess.run([sys.executable, "-m", "qtoolkit", *arguments], capture_output=True, text=True,
                                   timeout=60, preexec_fn=_limit_address_space if limit_memory else None)
        return completed.returncode, completed.stderr, time.perf_counter() - started

    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(run, arguments) for name, arguments in commands.items()}
        return {name: future.result() for name, future in futures.items()}


@pytest.fixture(scope="module")
def refusals(request):
    """Every selected blow-up request under the address-space limit."""
    names = _selected_cases(request, test_a_request_past_a_limit_is_refused_at_once_in_one_line, "name")
    return _run_two_at_a_time({name: BLOW_UPS[name][0] for name in names}, limit_memory=True)


#: Blow-ups whose limit another case of the same command already shows (a larger grid, another
#: sample count, another axis of the robustness study): in the slow suite, a child each.
SLOW_BLOW_UPS = frozenset({"doa --grid 100000", "crosscheck --samples 1e7", "robustness --scale-levels 1e9"})
assert SLOW_BLOW_UPS < set(BLOW_UPS)


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW_BLOW_UPS else name
                                  for name in BLOW_UPS])
def test_a_request_past_a_limit_is_refused_at_once_in_one_line(refusals, name):
    code, stderr, seconds = refusals[name]
    assert code == 2, stderr
    line = _one_line(stderr)
    assert re.search(BLOW_UPS[name][1], line), line
    assert "MemoryError" not in stderr
    assert seconds < REFUSAL_SECONDS


@pytest.mark.parametrize("work, code", [(63, 2), (64, 0)])
def test_the_work_limit_is_exact_and_can_be_raised_deliberately(work, code, capsys):
    # 2 × 2 runs of 2 s / 0.5 s = 4 steps each: 16 state-steps; the step check runs the 4 again at h/2
    # (8 steps each) and, if their verdicts disagree, once more at h: 48 more, 64 in all.
    assert main(["doa", *TABLE1_MAP, "--max-work", str(work), "--json"]) == code
    if code == 2:
        assert "64 state-steps" in _one_line(capsys.readouterr().err)


def test_the_estimates_are_the_documented_products():
    from qtoolkit.studies.batch.doa import doa_map_estimate
    from qtoolkit.studies.batch.robustness import robustness_estimate
    from qtoolkit.studies.batch.study import BYTES_PER_RUN

    estimate = doa_map_estimate((100, 100), step=2e-3, duration=30.0)
    # The map, and its step check: every 4th cell along each axis (625 cells) at h/2 and, at most, again at h.
    assert estimate.state_steps == pytest.approx(100 * 100 * 15000 + 3 * 625 * 15000, rel=1e-12)
    assert estimate.memory_bytes == 100 * 100 * BYTES_PER_RUN
    robustness = robustness_estimate(repeats=8, levels=145, step=2e-3, duration=30.0)
    # Per controller: the runs, and at most an eighth of them (145) again over four times the horizon.
    assert robustness.state_steps == pytest.approx(3 * (145 * 8 * 15000 + 4 * 145 * 15000), rel=1e-12)
    assert robustness.peak_runs == 145 * 8


def test_qtoolkit_check_keeps_its_own_lower_sample_limit():
    bundled = Path(__file__).resolve().parents[1] / "qtoolkit" / "derivations" / "bundled" / "pendubot_textbook.toml"
    process = _start("check", str(bundled), "--samples", "500000")
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 2
    assert "exceeds the limit of 20000 for `qtoolkit check`" in _one_line(stderr)


def test_a_range_whose_width_overflows_says_so(capsys):
    assert main(["doa", "--range-a=-1e308,1e308", *TABLE1_MAP]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "range of x1" in line and "too wide" in line and "overflows" in line
    assert "initial states" not in line


def test_pareto_front_equals_the_pairwise_definition():
    from qtoolkit.studies.batch.tune import pareto_front

    rng = np.random.default_rng(15)
    objectives = np.round(rng.random((400, 3)), 1)  # rounded: many ties and duplicates
    objectives[:5] = objectives[5]
    brute = np.array([not np.any(np.all(objectives <= row, axis=1) & np.any(objectives < row, axis=1))
                      for row in objectives])
    np.testing.assert_array_equal(pareto_front(objectives), brute)


# -- output paths: checked before computing ------------------------------------------------------

@pytest.mark.parametrize("command", [("doa", *TABLE1_MAP), ("tune", "--samples", "2", "--no-progress"),
                                     ("robustness", "--quick", "--repeats", "1", "--no-progress")],
                         ids=["doa", "tune", "robustness"])
def test_an_out_folder_that_cannot_be_created_is_refused_before_computing(command, tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    started = time.perf_counter()
    assert main([*command, "--out", str(blocker / "out")]) == 2
    assert time.perf_counter() - started < 5.0  # before: a PermissionError after 38 s of work
    assert "is not a directory" in _one_line(capsys.readouterr().err)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["a-file"]


def test_a_blocked_figure_path_is_refused_before_anything_is_written(tmp_path, capsys):
    (tmp_path / "doa_quotient_unwrapped_map.pdf").mkdir()
    (tmp_path / "doa_quotient_unwrapped.npz").write_bytes(b"previous")
    assert main(["doa", *TABLE1_MAP, "--out", str(tmp_path)]) == 2
    assert "it is a directory" in _one_line(capsys.readouterr().err)
    assert (tmp_path / "doa_quotient_unwrapped.npz").read_bytes() == b"previous"


def test_a_fifo_as_a_target_is_refused_without_blocking(tmp_path, capsys):
    os.mkfifo(tmp_path / "doa_quotient_unwrapped.npz")
    assert main(["doa", *TABLE1_MAP, "--out", str(tmp_path)]) == 2
    assert "not a regular file" in _one_line(capsys.readouterr().err)


# -- output sets: whole or not at all, permissions kept ------------------------------------------

def test_a_rewritten_set_keeps_the_permissions_of_the_files_it_replaces(tmp_path, capsys):
    assert main(["doa", *TABLE1_MAP, "--out", str(tmp_path)]) == 0
    data, figure = tmp_path / "doa_quotient_unwrapped.npz", tmp_path / "doa_quotient_unwrapped_map.pdf"
    data.chmod(0o600)
    figure.chmod(0o640)
    data.write_bytes(b"stale")
    assert main(["doa", *TABLE1_MAP, "--out", str(tmp_path)]) == 0
    assert stat.S_IMODE(data.stat().st_mode) == 0o600
    assert stat.S_IMODE(figure.stat().st_mode) == 0o640
    with np.load(data) as arrays:
        assert arrays["success"].shape == (2, 2)
    assert sorted(path.name for path in tmp_path.iterdir()) == [data.name, figure.name]


def test_atomic_replacement_keeps_a_private_files_mode(tmp_path):
    from qtoolkit.core.files import write_atomically

    target = tmp_path / "secret.txt"
    target.write_text("old")
    target.chmod(0o600)
    write_atomically(target, "new")
    assert target.read_text() == "new"
    assert stat.S_IMODE(target.stat().st_mode) == 0o600


class _FailingFigure:
    def savefig(self, path, **options):
        Path(path).write_bytes(b"half a figure")
        raise OSError(28, "No space left on device")


class _Figure:
    def savefig(self, path, **options):
        Path(path).write_bytes(b"%PDF new")


def _previous_set(directory: Path) -> dict[str, bytes]:
    contents = {"s.npz": b"old data", "s_a.pdf": b"old a", "s_b.pdf": b"old b"}
    for name, content in contents.items():
        (directory / name).write_bytes(content)
    return contents


def test_a_failure_while_writing_the_set_leaves_the_previous_set(tmp_path):
    from qtoolkit.studies.batch.study import write_outputs

    previous = _previous_set(tmp_path)
    with pytest.raises(InputError, match="No space left on device.*previous ones are unchanged"):
        write_outputs(tmp_path, arrays={"x": np.arange(3)}, figures={"a": _Figure(), "b": _FailingFigure()}, stem="s")
    assert {path.name: path.read_bytes() for path in tmp_path.iterdir()} == previous


def test_a_failure_between_the_renames_puts_the_replaced_files_back(tmp_path, monkeypatch):
    from qtoolkit.core import files
    from qtoolkit.studies.batch.study import write_outputs

    previous = _previous_set(tmp_path)
    real_replace, calls = os.replace, []

    def replace_then_fail(source, target):
        calls.append(target)
        if len(calls) == 3 and Path(target).name == "s_b.pdf":  # the last of the three new files
            raise OSError(13, "Permission denied")
        return real_replace(source, target)

    monkeypatch.setattr(files.os, "replace", replace_then_fail)
    with pytest.raises(InputError, match="Permission denied"):
        write_outputs(tmp_path, arrays={"x": np.arange(3)}, figures={"a": _Figure(), "b": _Figure()}, stem="s")
    assert {path.name: path.read_bytes() for path in tmp_path.iterdir()} == previous


def test_a_new_folder_is_not_left_behind_by_a_failed_set(tmp_path):
    from qtoolkit.studies.batch.study import write_outputs

    with pytest.raises(InputError):
        write_outputs(tmp_path / "new" / "out", arrays={"x": np.arange(3)}, figures={"b": _FailingFigure()}, stem="s")
    assert list(tmp_path.iterdir()) == []


# -- Dask: malformed address, lost scheduler, no workers -----------------------------------------

MALFORMED = ["tcp://127.0.0.1:notaport", "garbage", "tcp://", "ftp://host:1", "tcp://127.0.0.1:99999", "tcp://:8786"]
#: In `make test`: a port that is not a number and an address without a protocol; the other forms
#: in the slow suite (a child each, about 1 s).
MALFORMED_IN_MAKE_TEST = ("tcp://127.0.0.1:notaport", "garbage")


@pytest.fixture(scope="module")
def malformed_runs(request):
    """Each selected malformed address through the real command."""
    addresses = _selected_cases(request, test_a_malformed_scheduler_address_is_one_line_at_once, "address")
    return _run_two_at_a_time({address: ("doa", *TABLE1_MAP, "--scheduler", address) for address in addresses})


@pytest.mark.parametrize("address", [address if address in MALFORMED_IN_MAKE_TEST else
                                     pytest.param(address, marks=pytest.mark.slow) for address in MALFORMED])
def test_a_malformed_scheduler_address_is_one_line_at_once(malformed_runs, address):
    code, stderr, seconds = malformed_runs[address]
    assert code == 2, stderr
    assert "scheduler address" in _one_line(stderr)  # no Client.__del__ traceback after it
    assert seconds < REFUSAL_SECONDS  # before: 7 s (6 s in Client.__del__)


def _unused_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class _Log:
    """Lines of a child's stderr, collected by a thread."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            self.lines.append(line)

    def wait_for(self, fragment: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not any(fragment in line for line in self.lines):
            assert time.monotonic() < deadline, f"no {fragment!r} in: {''.join(self.lines)[-2000:]}"
            time.sleep(0.05)


@pytest.mark.slow
def test_a_scheduler_killed_mid_run_is_one_line_and_exit_code_1(tmp_path):
    address = f"tcp://127.0.0.1:{_unused_port()}"
    children = []
    try:
        scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
             address.rsplit(":", 1)[1], "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        children.append(scheduler)
        log = _Log(scheduler.stderr)
        log.wait_for("Scheduler at", timeout=60)
        children.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        log.wait_for("Register worker", timeout=60)
        command = _start("doa", "--grid", "40", "--no-equilibria", "--no-progress", "--scheduler", address,
                         "--out", str(tmp_path / "out"))
        children.append(command)
        log.wait_for("Receive client connection", timeout=60)
        time.sleep(1.0)  # the chunks are submitted and running (40² runs of 15 000 steps: ~10 s on one thread)
        assert command.poll() is None, "the run ended before the scheduler could be killed"
        scheduler.send_signal(signal.SIGKILL)
        killed = time.perf_counter()
        _, stderr = command.communicate(timeout=60)
        assert time.perf_counter() - killed < LOST_SCHEDULER_SECONDS
        assert command.returncode == 1, stderr
        line = _one_line(stderr)
        assert "Dask cluster was lost mid-run" in line
        assert not (tmp_path / "out").exists()
    finally:
        for child in children:
            if child.poll() is None:
                child.kill()
            child.wait(timeout=30)


def test_a_cluster_without_workers_fails_in_one_line_instead_of_waiting_for_ever(monkeypatch):
    from dask.distributed import LocalCluster

    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.studies.batch import distributed
    from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem
    from qtoolkit.studies.batch.study import STUDIED_CONTROLLERS

    monkeypatch.setattr(distributed, "WORKERLESS_TIMEOUT_S", 1.0)
    monkeypatch.setattr(distributed, "WORKER_POLL_S", 0.2)
    problem = choice_problem(STUDIED_CONTROLLERS[0], design=AcrobotParams.table1(), initial_states=np.zeros((3, 4)),
                             settings=IntegrationSettings(step=0.5, duration=2.0))
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        with distributed.Runner(scheduler=cluster.scheduler_address) as runner:
            started = time.perf_counter()
            with pytest.raises(ComputationFailed, match="no workers for 1 s"):
                runner.run(problem)
            assert time.perf_counter() - started < 10.0

"""Hostile signals and odd paths (issue 15, items 5 and 7), through the real command line.

SIGTERM during ``qtoolkit report --quick`` ends it like Ctrl-C (exit code 143, one line, no PDF,
no traceback from the report or its figure worker, sent to the report alone or to its process
group), and a clean-up that hangs is cut short; SIGKILL of the report, or of a process compiling
batch kernels, leaves no child running (the figure worker, multiprocessing's resource tracker and
the compiling child die with it). A symlink
loop, a FIFO, a directory or a device passed as ``--urdf`` is named for what it is (a FIFO never
blocks), and ``--x0 -inf,0,0,0`` is refused for its value, not as a missing argument.

Processes are found through ``/proc`` (Linux): the report is started in a session of its own,
so every process it starts, however deep, carries its process-group id.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qtoolkit.cli.main import EXIT_TERMINATED, attach_negative_values, main

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc (Linux)")

REPOSITORY = Path(__file__).resolve().parents[1]
BUNDLED_URDF = REPOSITORY / "urdf" / "acrobot_table1.urdf"

#: Longest wait for the report's figure worker to appear [s] (about 2 s on a warm cache: it
#: starts with the first section that has figures).
WORKER_START_TIMEOUT_S = 120.0
#: Longest time from the signal to the report's exit [s] (measured 0.6-1.5 s: the section in
#: progress is abandoned at once, the worker finishes starting and is shut down).
TERMINATION_TIMEOUT_S = 15.0
#: Longest time for children to disappear after their parent's death [s] (the kernel kills them
#: at once; the resource tracker exits when its pipe closes).
ORPHAN_TIMEOUT_S = 5.0
#: Longest time for a command refusing a bad --urdf [s]: imports, then one stat (never blocks).
REFUSAL_TIMEOUT_S = 60.0


# -- processes, from /proc ---------------------------------------------------------------------------------


def _process_table() -> dict[int, tuple[str, int, int]]:
    """pid → (state, parent pid, process-group id) of every process now alive."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            text = Path(f"/proc/{entry}/stat").read_text()
        except OSError:  # ended meanwhile
            continue
        # The command name (field 2) is parenthesised and may hold spaces or ")".
        state, parent, group = text[text.rindex(")") + 2:].split()[:3]
        table[int(entry)] = (state, int(parent), int(group))
    return table


def _command_line(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _live_group_members(group: int) -> list[int]:
    """Processes of the process group that are still running (zombies awaiting reaping are dead)."""
    return sorted(pid for pid, (state, _parent, pgid) in _process_table().items() if pgid == group and state != "Z")


def _descendants(pid: int) -> list[int]:
    table = _process_table()
    found, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        children = [child for child, (_state, ppid, _group) in table.items() if ppid == parent]
        found += children
        frontier += children
    return found


def _wait_for_descendant(process: subprocess.Popen, marker: str, timeout: float) -> int:
    """The pid of the first descendant whose command line contains ``marker``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, f"the process ended early (exit code {process.returncode})"
        for pid in _descendants(process.pid):
            if marker in _command_line(pid):
                return pid
        time.sleep(0.1)
    raise AssertionError(f"no descendant running {marker!r} after {timeout} s")


def _wait_until_gone(group: int, timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while (alive := _live_group_members(group)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return alive


def _kill_group(group: int) -> None:
    """Clean-up of a failed test: end whatever is left of the group it started."""
    for pid in _live_group_members(group):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.fixture
def quick_report(tmp_path: Path):
    """``qtoolkit report --quick`` in its own session, started; yields (process, stderr file, output)."""
    out = tmp_path / "out" / "r.pdf"
    stderr_path = tmp_path / "stderr.txt"
    with open(stderr_path, "w") as stderr:
        process = subprocess.Popen(
            [sys.executable, "-m", "qtoolkit", "report", "--quick", "--out", str(out)],
            stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True,
        )
    try:
        yield process, stderr_path, out
    finally:
        _kill_group(process.pid)
        process.wait(timeout=10)


@pytest.mark.parametrize(
    ("signal_number", "target", "code", "line"),
    [
        (signal.SIGTERM, "process", EXIT_TERMINATED, "qtoolkit report: terminated (SIGTERM)"),
        # As a supervisor or `kill -- -PGID` sends it: the worker, just started, gets it too. In the
        # slow suite: `make test` has the other signal to the group and this one to the process.
        pytest.param(signal.SIGTERM, "group", EXIT_TERMINATED, "qtoolkit report: terminated (SIGTERM)",
                     marks=pytest.mark.slow),
        # As a terminal's Ctrl-C: the whole process group.
        (signal.SIGINT, "group", 130, "qtoolkit report: interrupted"),
    ],
    ids=["sigterm-process", "sigterm-group", "ctrl-c-group"],
)
def test_a_signal_ends_the_report_cleanly_and_leaves_nothing_running(
    quick_report, signal_number: int, target: str, code: int, line: str
) -> None:
    """Sent as soon as the figure worker exists: the moment most likely to catch it starting up."""
    process, stderr_path, out = quick_report
    worker = _wait_for_descendant(process, "spawn_main", WORKER_START_TIMEOUT_S)
    sent = time.monotonic()
    if target == "group":
        os.killpg(process.pid, signal_number)
    else:
        process.send_signal(signal_number)
    exit_code = process.wait(timeout=TERMINATION_TIMEOUT_S)
    elapsed = time.monotonic() - sent

    stderr = stderr_path.read_text()
    assert exit_code == code, stderr
    assert EXIT_TERMINATED == 128 + signal.SIGTERM == 143
    assert elapsed < TERMINATION_TIMEOUT_S
    assert "Traceback" not in stderr  # neither the report's nor its worker's
    # Progress lines go to stderr too; the one line of the outcome is the last, and only one.
    outcome = [text for text in stderr.splitlines() if text.startswith("qtoolkit report:")]
    assert outcome == [line], stderr
    assert stderr.rstrip().splitlines()[-1] == outcome[0]
    assert _wait_until_gone(process.pid, ORPHAN_TIMEOUT_S) == [], f"left running (worker was {worker})"
    assert not out.exists()
    assert not out.parent.exists() or list(out.parent.iterdir()) == []  # not even a temporary file


def test_sigkill_of_the_report_takes_its_children_with_it(quick_report) -> None:
    process, _stderr_path, out = quick_report
    _wait_for_descendant(process, "spawn_main", WORKER_START_TIMEOUT_S)
    assert len(_live_group_members(process.pid)) >= 3  # the report, its figure worker, the resource tracker
    process.kill()
    process.wait(timeout=10)
    assert _wait_until_gone(process.pid, ORPHAN_TIMEOUT_S) == []
    assert not out.exists()


_STUBBORN_COMMAND = """
import sys, time
import qtoolkit.cli.commands.eig as eig
import qtoolkit.cli.main as cli

def stubborn(args):
    try:
        print("ready", flush=True)
        time.sleep(60)
    finally:  # a clean-up that never ends (a pool waiting for its running tasks)
        time.sleep(60)

eig.run = stubborn
cli.TERMINATION_GRACE_SECONDS = float(sys.argv[1])
sys.exit(cli.main(["eig"]))
"""
#: The grace period the stubborn command gets in the test [s] (the real one is 5 s).
TEST_GRACE_S = 1.0


def test_a_clean_up_that_hangs_after_sigterm_is_cut_short() -> None:
    process = subprocess.Popen([sys.executable, "-c", _STUBBORN_COMMAND, str(TEST_GRACE_S)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert process.stdout.readline() == "ready\n"
        sent = time.monotonic()
        process.send_signal(signal.SIGTERM)
        _out, err = process.communicate(timeout=TERMINATION_TIMEOUT_S)
        elapsed = time.monotonic() - sent
    finally:
        _kill_group(process.pid)
    assert process.returncode == EXIT_TERMINATED
    assert TEST_GRACE_S <= elapsed < TEST_GRACE_S + 3.0  # 3 s: the interpreter's exit, on a loaded machine
    assert err.splitlines() == [f"qtoolkit eig: terminated (SIGTERM; its clean-up took longer than {TEST_GRACE_S:g} s)"]


_INTERRUPTED_WHILE_A_MODULE_LOADS = """
import ctypes, sys
import qtoolkit.cli.commands.eig as eig
import qtoolkit.cli.main as cli

def loading(args):
    # What a compiled module's loading does (pydrake's): Python run through PyRun_String, where
    # the Ctrl-C lands.
    run = ctypes.pythonapi.PyRun_String
    run.restype = ctypes.py_object
    run.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
    run(b"raise KeyboardInterrupt", 257, {}, {})  # 257: Py_file_input

eig.run = loading
if sys.argv[1] == "unanswered":
    cli.forget_handled_interrupt = lambda: None
sys.exit(cli.main(["eig"]))
"""


@pytest.mark.parametrize(("variant", "status"), [("answered", 130), ("unanswered", -signal.SIGINT)])
def test_a_ctrl_c_caught_while_a_compiled_module_loads_ends_with_exit_code_130(
    tmp_path: Path, variant: str, status: int
) -> None:
    """CPython 3.11 takes such an interrupt for an unhandled one and kills itself with SIGINT at
    exit (status -2, the flaky ctrl-c-group case above); the command line forgets it once answered.
    The "unanswered" case shows that this test sees the difference. Run with ``-m``, as ``python -m
    qtoolkit`` is (``-c`` exits through another path, which never looks at that record)."""
    (tmp_path / "interrupted_while_loading.py").write_text(_INTERRUPTED_WHILE_A_MODULE_LOADS)
    result = subprocess.run([sys.executable, "-m", "interrupted_while_loading", variant], cwd=tmp_path,
                            capture_output=True, text=True, timeout=REFUSAL_TIMEOUT_S)
    assert result.returncode == status, result.stderr
    assert result.stderr.splitlines() == ["qtoolkit eig: interrupted"]


_A_LIBRARY_TURNS_THE_SIGNAL_INTO_ITS_OWN_ERROR = """
import signal, sys
# Started as from a terminal: Ctrl-C raises KeyboardInterrupt and neither signal is blocked. A child
# inherits an ignored or blocked signal from the test process, where a library may have left one
# (once, on a loaded fresh clone, this child's raise_signal did nothing: the stubbed loading then
# returned None, a TypeError traceback).
signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGTERM, signal.SIG_DFL)
import qtoolkit.cli.commands.eig as eig
import qtoolkit.cli.main as cli

def loading(args):
    try:  # what pybind11 does when a module's initialisation is interrupted
        signal.raise_signal(getattr(signal, sys.argv[1]))
    except KeyboardInterrupt:
        raise ImportError("initialization failed") from None

eig.run = loading
sys.exit(cli.main(["eig"]))
"""


@pytest.mark.parametrize(("name", "status", "line"), [("SIGINT", 130, "qtoolkit eig: interrupted"),
                                                      ("SIGTERM", EXIT_TERMINATED, "qtoolkit eig: terminated (SIGTERM)")])
def test_a_signal_that_a_library_turns_into_an_import_error_still_ends_the_command_as_that_signal(
    name: str, status: int, line: str
) -> None:
    """A Ctrl-C during ``import pydrake.all`` or ``import mujoco`` raises ``ImportError: initialization
    failed`` (measured: 2 of 28 moments during mujoco's import); that is one line, not a traceback."""
    result = subprocess.run([sys.executable, "-c", _A_LIBRARY_TURNS_THE_SIGNAL_INTO_ITS_OWN_ERROR, name],
                            capture_output=True, text=True, timeout=REFUSAL_TIMEOUT_S)
    assert (result.returncode, result.stderr.splitlines()) == (status, [line])


_COMPILE_IN_A_FOLDER = """
import sys
from pathlib import Path
from qtoolkit.studies.batch import codegen
codegen.cache_directory = lambda: Path(sys.argv[1])
codegen.kernel_module("spong")
"""


def test_sigkill_while_compiling_batch_kernels_takes_the_compiling_child_with_it(tmp_path: Path) -> None:
    """A cold kernel cache (a folder of its own) makes the process compile in a child."""
    process = subprocess.Popen([sys.executable, "-c", _COMPILE_IN_A_FOLDER, str(tmp_path / "batch")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        compiler = _wait_for_descendant(process, "compile_module_file", WORKER_START_TIMEOUT_S)
        process.kill()
        process.wait(timeout=10)
        assert _wait_until_gone(process.pid, ORPHAN_TIMEOUT_S) == [], f"the compiling child {compiler} survived"
    finally:
        _kill_group(process.pid)
        process.wait(timeout=10)
        process.stderr.close()


# -- --urdf paths that are not regular files ------------------------------------------------------------------


def _odd_path(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"robot-{kind}.urdf"
    if kind == "symlink loop":
        path.symlink_to(path)
    elif kind == "broken symlink":
        path.symlink_to(tmp_path / "gone.urdf")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "device":
        return Path("/dev/null")
    elif kind == "symlink to the bundled URDF":
        path.symlink_to(BUNDLED_URDF)
    return path


URDF_PATH_MESSAGES = {
    "symlink loop": "URDF path is a symbolic link loop",
    "broken symlink": "URDF path is a broken symbolic link (its target",
    "fifo": "URDF path is a named pipe (FIFO), not a regular file",
    "directory": "URDF path is a directory, not a file",
    "device": "URDF path is a device, not a regular file",
    "missing": "URDF file not found",
}


#: Every kind of path through `crosscheck` in `make test`; through `involutivity` only the FIFO
#: (the one that could block) there, the other kinds in the slow suite (a child each, about 1 s).
ODD_PATH_CASES = [pytest.param(kind, command, id=f"{kind}-{command}",
                               marks=pytest.mark.slow if command == "involutivity" and kind != "fifo" else ())
                  for kind in sorted(URDF_PATH_MESSAGES) for command in ("crosscheck", "involutivity")]


@pytest.mark.parametrize(("kind", "command"), ODD_PATH_CASES)
def test_an_odd_urdf_path_is_named_for_what_it_is(tmp_path: Path, kind: str, command: str) -> None:
    """Through the real command in a child, so that a FIFO that blocked would fail the timeout."""
    path = _odd_path(tmp_path, kind)
    started = time.monotonic()
    completed = subprocess.run([sys.executable, "-m", "qtoolkit", command, "--urdf", str(path)],
                               capture_output=True, text=True, timeout=REFUSAL_TIMEOUT_S, check=False)
    assert completed.returncode == 2, completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert "Traceback" not in completed.stderr
    assert lines[0].startswith(f"qtoolkit {command}: error: {URDF_PATH_MESSAGES[kind]}")
    assert str(path) in lines[0]
    assert time.monotonic() - started < REFUSAL_TIMEOUT_S


def test_a_symlink_to_a_good_urdf_is_followed(tmp_path: Path, capsys) -> None:
    link = _odd_path(tmp_path, "symlink to the bundled URDF")
    assert main(["crosscheck", "--samples", "3", "--urdf", str(link)]) == 0
    assert "error" not in capsys.readouterr().err


# -- non-finite values after an option ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", "--x0", "-inf,0,0,0"], ["simulate", "--x0=-inf,0,0,0"]),
        (["simulate", "--x0", "-Infinity,0,0,0"], ["simulate", "--x0=-Infinity,0,0,0"]),
        (["eig", "--gains", "-nan,1,1,1"], ["eig", "--gains=-nan,1,1,1"]),
        (["simulate", "--x0", "0,0,0,0", "--duration", "2"], ["simulate", "--x0", "0,0,0,0", "--duration", "2"]),
        (["doa", "--json", "-h"], ["doa", "--json", "-h"]),
    ],
)
def test_negative_non_finite_values_are_attached_to_their_option(argv: list[str], expected: list[str]) -> None:
    assert attach_negative_values(argv) == expected


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "--x0", "-inf,0,0,0", "--duration", "1"], "every value must be finite, got -inf (entry 1 of"),
        (["simulate", "--x0", "0,0,nan,0", "--duration", "1"], "every value must be finite, got nan (entry 3 of"),
        (["simulate", "--x0", "-1e309,0,0,0", "--duration", "1"],
         "got -1e309 (entry 1 of '-1e309,0,0,0', beyond the largest float"),
        (["eig", "--gains", "-nan,1,1,1"], "every value must be finite, got -nan (entry 1 of"),
    ],
)
def test_a_non_finite_value_is_refused_by_name_in_one_line(argv: list[str], message: str, capsys) -> None:
    with pytest.raises(SystemExit) as exited:
        main(argv)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "expected one argument" not in err
    assert message in err
    assert "Traceback" not in err

"""The command line as a whole: help, version, one-line usage errors, negative list values."""

from __future__ import annotations

import subprocess
import sys

import pytest

from qtoolkit.cli.main import attach_negative_values, build_parser

COMMANDS = ("report", "crosscheck", "equations", "involutivity", "simulate", "eig", "compare", "doa", "tune",
            "robustness")


def _run(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "qtoolkit", *arguments], capture_output=True, text=True, timeout=120)


def test_every_command_is_registered() -> None:
    parser = build_parser()
    registered = set(parser._subparsers._group_actions[0].choices)  # noqa: SLF001 - argparse has no public API
    assert set(COMMANDS) <= registered


@pytest.mark.parametrize("command", COMMANDS)
def test_help_of_each_command(command: str, cli_in_process) -> None:
    completed = cli_in_process(command, "--help")
    assert completed.returncode == 0
    assert "usage: qtoolkit" in completed.stdout


def test_help_through_the_real_process() -> None:
    """One command's help in a fresh interpreter, as a user asks for it."""
    completed = _run("report", "--help")
    assert completed.returncode == 0
    assert "usage: qtoolkit" in completed.stdout


def test_version() -> None:
    completed = _run("--version")
    assert completed.returncode == 0
    assert completed.stdout.startswith("qtoolkit ")


@pytest.mark.parametrize(
    "arguments",
    [("no-such-command",), ("crosscheck", "--no-such-flag"), ("crosscheck", "--samples", "many"), ()],
)
def test_usage_errors_are_one_line_with_exit_code_2(arguments: tuple[str, ...], cli_in_process) -> None:
    _assert_usage_error(cli_in_process(*arguments))


def test_a_usage_error_through_the_real_process_is_one_line_with_exit_code_2() -> None:
    """One of the cases above in a fresh interpreter, as a user types it."""
    _assert_usage_error(_run("no-such-command"))


def _assert_usage_error(completed) -> None:
    assert completed.returncode == 2
    assert len(completed.stderr.strip().splitlines()) == 1, completed.stderr
    assert "Traceback" not in completed.stderr


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", "--x0", "-0.5,0,0,0"], ["simulate", "--x0=-0.5,0,0,0"]),
        (["eig", "--place", "-1,-1,-1,-1", "--json"], ["eig", "--place=-1,-1,-1,-1", "--json"]),
        (["eig", "--place", "-.5,-1,-1,-1"], ["eig", "--place=-.5,-1,-1,-1"]),
        (["simulate", "--x0=-1,0,0,0"], ["simulate", "--x0=-1,0,0,0"]),
        (["crosscheck", "--json", "--samples", "5"], ["crosscheck", "--json", "--samples", "5"]),
        (["doa", "--json", "-h"], ["doa", "--json", "-h"]),
    ],
)
def test_negative_values_are_attached_to_their_option(argv: list[str], expected: list[str]) -> None:
    assert attach_negative_values(argv) == expected


def test_no_option_is_abbreviated() -> None:
    """``--sample`` is refused, not taken for ``--samples`` (every command's parser, in process)."""
    parser = build_parser()
    for arguments in (["crosscheck", "--sample", "3"], ["simulate", "--x0", "0,0,0,0", "--dur", "1"]):
        with pytest.raises(SystemExit) as raised:
            parser.parse_args(arguments)
        assert raised.value.code == 2
    subparsers = parser._subparsers._group_actions[0].choices  # noqa: SLF001 - argparse has no public API
    assert all(not subparser.allow_abbrev for subparser in subparsers.values())


def test_the_console_exit_delivers_every_buffered_line_and_the_exit_code() -> None:
    """``qtoolkit`` ends without the interpreter's teardown (:func:`qtoolkit.cli.main.console`): what
    Python and a compiled library (C's printf) still hold in their buffers must reach a pipe, and the
    command's exit code must be the process's."""
    import subprocess
    import sys

    program = (
        "import ctypes, sys\n"
        "import qtoolkit.cli.main as cli\n"
        "def fake_main():\n"
        "    print('x' * 100000)\n"
        "    ctypes.CDLL(None).printf(b'from C\\n')\n"
        "    sys.stdout.write('last line')\n"
        "    return 3\n"
        "cli.main = fake_main\n"
        "cli.console()\n"
    )
    import os

    # Buffered, as a user's shell runs it (PYTHONUNBUFFERED would make C's stdout unbuffered too).
    environment = {name: value for name, value in os.environ.items() if name != "PYTHONUNBUFFERED"}
    finished = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120,
                              env=environment)
    assert finished.returncode == 3, finished.stderr
    assert finished.stdout.count("x") == 100000 and "from C" in finished.stdout
    assert "last line" in finished.stdout

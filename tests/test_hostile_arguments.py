"""The last cases ``analysis/hostile_inputs.py`` found: one line, exit code 2, no traceback, no hang.

Integers with hundreds of digits (argparse took them, then float() overflowed in the work
estimates), a horizon of 1e308 s (its step count overflowed before the limit was checked), and a
FIFO or folder given as the derivation file (opening a FIFO blocked for ever).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from qtoolkit.cli.main import main

HUGE = "9" * 400


@pytest.mark.parametrize("arguments, fragment", [
    (["crosscheck", "--samples", HUGE], "at most 1e+15, got a 400-character value"),
    (["equations", "--samples", "99999999999999999999"], "at most 1e+15, got 99999999999999999999"),
    (["involutivity", "--samples", HUGE], "at most 1e+15"),
    (["doa", "--grid", HUGE], "grid: expected a positive integer of at most 1e+15"),
    (["doa", "--grid", f"3,{HUGE}"], "grid: expected a positive integer of at most 1e+15"),
    (["tune", "--samples", HUGE], "at most 1e+15"),
    (["robustness", "--repeats", HUGE], "at most 1e+15"),
    (["simulate", "--x0", "0.1,0,0,0", "--duration", "1e308"], "longer than the limit of 1000 s"),
])
def test_huge_numbers_are_refused_in_one_line(arguments, fragment, capsys):
    assert _exit_code(arguments) == 2
    captured = capsys.readouterr()
    assert fragment in captured.err and captured.err.count("\n") == 1 and "Traceback" not in captured.err


def _exit_code(arguments: list[str]) -> int:
    """``main``'s exit code, whether argparse refused the arguments (SystemExit) or the command did."""
    try:
        return main(arguments)
    except SystemExit as stop:
        return int(stop.code)


@pytest.mark.parametrize("kind, fragment", [("fifo", "derivation path is a named pipe (FIFO)"),
                                            ("folder", "derivation path is a directory, not a file")])
def test_a_derivation_path_that_is_not_a_file_is_named_and_never_opened(kind, fragment, tmp_path: Path, capsys):
    path = tmp_path / kind
    os.mkfifo(path) if kind == "fifo" else path.mkdir()
    code = _exit_code(["check", str(path)])
    captured = capsys.readouterr()
    assert code == 2 and fragment in captured.err and captured.err.count("\n") == 1

"""Fixtures shared by the test files."""

from __future__ import annotations

import subprocess

import pytest


@pytest.fixture
def cli_in_process(capsys):
    """``qtoolkit ARGS`` run by :func:`qtoolkit.cli.main.main` in this process, returned as the
    subprocess helpers return it (a CompletedProcess: exit code, stdout, stderr).

    For the many bad-input cases: a fresh interpreter costs 1.5-2 s of imports each (measured), and
    the refusal is the same code either way; each family keeps one case through the real process.
    A traceback here is an exception out of ``main``, which fails the test."""
    from qtoolkit.cli.main import main

    def run(*arguments: str) -> subprocess.CompletedProcess:
        try:
            code = main(list(arguments))
        except SystemExit as exit_:  # argparse's usage errors
            code = exit_.code
        captured = capsys.readouterr()
        return subprocess.CompletedProcess(["qtoolkit", *arguments], code, captured.out, captured.err)

    return run

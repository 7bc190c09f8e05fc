"""Progress of the long commands: one line per stage on stderr, only for runs expected to be long."""

from __future__ import annotations

import re

from qtoolkit.checks.crosscheck import run_crosscheck
from qtoolkit.cli.commands._progress import PROGRESS_AFTER, stage_printer
from qtoolkit.lie.involutivity import run_study


def test_a_quick_run_prints_no_progress_and_a_long_one_does(capsys) -> None:
    assert stage_printer(PROGRESS_AFTER / 2) is None
    say = stage_printer(PROGRESS_AFTER * 2)
    say("stage one")
    captured = capsys.readouterr()
    assert captured.out == ""
    assert re.fullmatch(r"\[\s*\d+\.\d s\] stage one\n", captured.err)


def test_crosscheck_and_involutivity_name_each_engine_as_it_starts() -> None:
    lines: list[str] = []
    run_crosscheck(samples=20, seed=0, progress=lines.append)
    assert [line.split(" at ")[0] for line in lines[:4]] == [
        "crosscheck: Pinocchio", "crosscheck: the toolkit's Lagrangian model", "crosscheck: Drake's AcrobotPlant",
        "crosscheck: Drake's MultibodyPlant"]
    lines.clear()
    run_study("acrobot", samples=3, seed=0, general_parameters=False, progress=lines.append)
    assert len(lines) == 2 and "symbolic" in lines[0] and "numeric" in lines[1]

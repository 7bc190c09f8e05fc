"""Every command that reads a URDF validates it the same way, in one place (``urdf_io.validate_urdf``).

A probe found ``qtoolkit involutivity --urdf`` analysing a URDF with negative joint damping (and,
before, with non-finite inertials) and exiting 0 while ``crosscheck`` refused the same file. Here
each bad file is given to every command that takes a URDF, and each must refuse it with the
same one line and exit code 2.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from qtoolkit.cli.main import main

BUNDLED = Path(__file__).resolve().parents[1] / "urdf" / "acrobot_table1.urdf"

#: (what is wrong, text edit of the bundled URDF, the message's fragment)
BAD = {
    "negative damping": (('damping="0', 'damping="-5'), "has a negative damping (-5)"),
    "negative friction": (('damping="0', 'friction="-1" damping="0'), "has a negative friction (-1)"),
    "non-finite damping": (('damping="0.0"', 'damping="nan"'), "damping='nan' is not finite"),
    "NaN mass": (('<mass value="', '<mass value="nan" x="'), "<mass>: value='nan' is not finite"),
    "infinite inertia": (('ixx="', 'ixx="inf" x="'), "<inertia>: ixx='inf' is not finite"),
}


def _bad_urdf(tmp_path: Path, name: str) -> Path:
    (old, new), _ = BAD[name]
    text = BUNDLED.read_text(encoding="utf-8")
    assert old in text, f"the bundled URDF no longer has {old!r}"
    path = tmp_path / "bad.urdf"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _derivation_naming(tmp_path: Path, urdf: Path) -> Path:
    """The bundled paper file with its robot replaced by ``urdf``."""
    from qtoolkit.derivations.document import bundled_derivation_path

    text = bundled_derivation_path("quotient_paper_section2").read_text(encoding="utf-8")
    head, rest = text.split("[robot]", 1)
    _, tail = rest.split("\n[", 1)
    path = tmp_path / "mine.toml"
    path.write_text(f'{head}[robot]\nurdf = "{urdf}"\n\n[{tail}', encoding="utf-8")
    return path


COMMANDS = {
    "crosscheck": lambda urdf, tmp: ["crosscheck", "--urdf", str(urdf), "--samples", "5"],
    "involutivity": lambda urdf, tmp: ["involutivity", "--urdf", str(urdf), "--samples", "5"],
    "simulate": lambda urdf, tmp: ["simulate", "--urdf", str(urdf), "--x0", "0.1,0,0,0", "--duration", "0.1"],
    "check": lambda urdf, tmp: ["check", str(_derivation_naming(tmp, urdf)), "--samples", "5", "--no-claims"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("problem", sorted(BAD))
def test_every_command_refuses_a_bad_urdf_with_the_same_line(command: str, problem: str, tmp_path: Path, capsys) -> None:
    urdf = _bad_urdf(tmp_path, problem)
    code = main(COMMANDS[command](urdf, tmp_path))
    captured = capsys.readouterr()
    assert code == 2, captured
    assert BAD[problem][1] in captured.err and captured.err.count("\n") == 1, captured.err
    assert captured.out == ""


@pytest.mark.parametrize("kind, fragment", [
    ("folder", "URDF path is a directory, not a file"),
    ("fifo", "URDF path is a named pipe (FIFO)"),
    ("loop", "URDF path is a symbolic link loop"),
])
@pytest.mark.parametrize("command", ["simulate", "check"])
def test_a_path_that_is_not_a_file_is_named_as_what_it_is(kind: str, fragment: str, command: str, tmp_path: Path,
                                                          capsys) -> None:
    import os

    path = tmp_path / kind
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        os.symlink(path, path)
    code = main(COMMANDS[command](path, tmp_path))
    captured = capsys.readouterr()
    assert code == 2 and fragment in captured.err and captured.err.count("\n") == 1, captured.err

"""Output files appear whole or not at all."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path, check_writable_directory, write_atomically


def test_text_and_bytes_are_written_whole(tmp_path: Path) -> None:
    write_atomically(tmp_path / "a.txt", "θ = π\n")
    write_atomically(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "θ = π\n"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_a_failure_midway_keeps_the_previous_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "data.npz"
    target.write_bytes(b"previous")
    with pytest.raises(KeyboardInterrupt):
        with atomic_output_path(target) as temporary:
            temporary.write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"previous"
    assert [path.name for path in tmp_path.iterdir()] == ["data.npz"]


def test_the_temporary_keeps_the_suffix_and_the_file_gets_normal_permissions(tmp_path: Path) -> None:
    target = tmp_path / "figure.pdf"
    with atomic_output_path(target) as temporary:
        assert temporary.suffix == ".pdf"
        assert temporary.parent == tmp_path
        temporary.write_bytes(b"%PDF")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask


def test_an_unwritable_directory_is_one_line_input_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="cannot write to"):
        check_writable_directory(blocker / "figures")

"""Writing output files whole or not at all.

Every file qtoolkit writes (reports, trajectories, figures, URDFs, study data) goes through
:func:`atomic_output_path`: the content is written to a temporary file in the destination's
folder and renamed over the destination only when complete, so an error or Ctrl-C midway
leaves the previous file (if any) untouched and no partial file behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from qtoolkit.core.errors import InputError

__all__ = ["atomic_output_path", "check_writable_directory", "write_atomically", "write_figure"]


@contextmanager
def atomic_output_path(path: str | Path, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it replaces ``path`` atomically.

    The temporary file gets the permissions a plain ``open`` would give (``mkstemp`` makes it
    0600) and ``path``'s suffix (or ``suffix``), so that writers that choose a format from the
    name (numpy, matplotlib) see the right one. On failure it is removed.
    """
    path = Path(path)
    descriptor, temporary = tempfile.mkstemp(
        prefix=f".{path.stem}-", suffix=path.suffix if suffix is None else suffix, dir=path.parent
    )
    os.close(descriptor)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)
    try:
        yield Path(temporary)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def write_atomically(path: str | Path, data: bytes | str) -> Path:
    """Write bytes, or text as UTF-8, to ``path`` atomically; the folder must exist."""
    path = Path(path)
    with atomic_output_path(path) as temporary:
        if isinstance(data, str):
            temporary.write_text(data, encoding="utf-8")
        else:
            temporary.write_bytes(data)
    return path


def write_figure(path: str | Path, figure, **savefig_options) -> Path:
    """Save a matplotlib figure atomically, the format taken from the suffix (``.pdf``, ``.svg``, ...)."""
    path = Path(path)
    with atomic_output_path(path) as temporary:
        figure.savefig(temporary, format=path.suffix.lstrip(".") or None, **savefig_options)
    return path


def check_writable_directory(path: str | Path) -> Path:
    """Create ``path`` if needed and check that files can be written there (one-line InputError if not).

    Called before long computations, so that a bad output folder fails at once.
    """
    directory = Path(path)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".qtoolkit-write-test."):
            pass
    except OSError as error:
        raise InputError(f"cannot write to {directory}: {error.strerror or error}") from None
    return directory

"""The report's on-disk caches' folders (one per library version, older versions removed) and the
digests of the font files their entries depend on.

The formula layouts (:mod:`qtoolkit.report.formula_cache`) and the figures' font subsets
(:mod:`qtoolkit.report.font_subsets`) each keep their entries in a folder of the toolkit's cache
(:func:`qtoolkit.model.cache.cache_directory`) named for the library versions the entries depend
on, so that an upgrade starts a new folder and the old one is deleted rather than read.
``QTOOLKIT_NO_CACHE=1`` turns both off, as it does the derivation cache.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
from pathlib import Path

from qtoolkit.core.cache_integrity import discard, safe_directory
from qtoolkit.model.cache import cache_directory

__all__ = ["file_digest", "keep_most_recent", "mark_used", "remove_other_versions", "versioned_folder"]


def versioned_folder(prefix: str, version: str) -> Path | None:
    """``<cache>/<prefix>-<version>``, created if needed; None when the cache is off or a folder may
    not be used (:func:`qtoolkit.core.cache_integrity.safe_directory`, one warning)."""
    if os.environ.get("QTOOLKIT_NO_CACHE"):
        return None
    root = cache_directory()
    folder = root / f"{prefix}-{version}"
    return folder if safe_directory(root) and safe_directory(folder) else None


def remove_other_versions(folder: Path, prefix: str) -> None:
    """Delete the sibling folders of ``folder`` that start with ``prefix-`` (never read again)."""
    for older in folder.parent.glob(f"{prefix}-*"):
        if older != folder and older.is_dir() and not older.is_symlink():
            shutil.rmtree(older, ignore_errors=True)


@functools.lru_cache(maxsize=None)
def file_digest(path: str) -> str | None:
    """The SHA-256 (hex) of a file's bytes, once per process; None when it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def keep_most_recent(folder: Path, pattern: str, count: int) -> None:
    """Delete the files of ``folder`` matching ``pattern`` beyond the ``count`` most recently
    modified (an entry read from disk is touched, so this keeps the most recently used)."""
    entries = []
    for path in folder.glob(pattern):
        try:
            entries.append((path.stat().st_mtime_ns, path.name, path))
        except OSError:  # removed meanwhile by another build
            continue
    for *_order, path in sorted(entries, reverse=True)[count:]:
        discard(path)


def mark_used(path: Path) -> None:
    """Touch an entry just read, so that :func:`keep_most_recent` keeps the most recently used."""
    try:
        os.utime(path)
    except OSError:  # a read-only or vanished entry is only pruned sooner
        pass

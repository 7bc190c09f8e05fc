"""A disk cache for the toolkit's symbolic derivations.

The forward and backward sweeps and the closed-loop linearisation are seconds of sympy each,
and every command needs some of them, so their results are pickled on disk. The cache key is a hash of every source file of the
``qtoolkit`` package together with the sympy and Python versions: any change to the code makes
a new key, so a stale result can never be returned. A few exact studies whose results depend on
the code and their arguments alone (Section III's equation checks, the exact Lie brackets at the
sample states) are cached the same way, one entry per *variant* of their arguments
(:func:`variant_of`, at most :data:`MAX_VARIANTS` kept). Set ``QTOOLKIT_NO_CACHE=1`` to bypass the
cache, ``QTOOLKIT_CACHE_DIR`` to move it (default: ``<venv>/var/cache/qtoolkit``, never under
the repository).

Unpickling runs code, so nothing is unpickled that this installation did not write: each entry
is ``MAGIC``, an HMAC-SHA256 tag under the installation's key, then the pickle, and the tag is
checked before :func:`pickle.loads` sees a byte; the folder must be private to the user
(:mod:`qtoolkit.core.cache_integrity`). An entry that fails — planted, truncated, garbage — is
discarded with one warning line, recomputed and rewritten.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import platform
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from qtoolkit.core.cache_integrity import (discard, installation_key, read_signed_entry, safe_directory, signed_entry,
                                           warn_once)
from qtoolkit.core.files import exclusive_lock

__all__ = ["MAGIC", "MAX_VARIANTS", "cache_directory", "persistent", "source_fingerprint", "variant_of"]

#: The first bytes of every entry (the format's name and version).
MAGIC = b"qtoolkit-cache 2\n"

Result = TypeVar("Result")

_PACKAGE = Path(__file__).resolve().parents[1]  # the whole qtoolkit package


def cache_directory() -> Path:
    """Where derivations are cached."""
    configured = os.environ.get("QTOOLKIT_CACHE_DIR")
    return Path(configured) if configured else Path(sys.prefix) / "var" / "cache" / "qtoolkit"


@functools.lru_cache(maxsize=None)
def source_fingerprint() -> str:
    """sha256 over the package's Python sources, sympy's version and Python's version."""
    import sympy

    digest = hashlib.sha256()
    digest.update(f"sympy {sympy.__version__} python {platform.python_version()}".encode())
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:24]


#: Entries of one name kept for the current sources when the cached function has arguments (one
#: per :func:`persistent` ``variant``): the most recently used; older ones are discarded, so that
#: running many seeds cannot fill the disk.
MAX_VARIANTS = 8

_VARIANT = re.compile(r"[0-9a-f]{1,64}")


def persistent(name: str, *, variant: str | None = None) -> Callable[[Callable[[], Result]], Callable[[], Result]]:
    """Cache the result of a function without arguments on disk (see the module docstring).

    ``variant`` (lower-case hex, e.g. a digest of the arguments a closure was made with) keeps one
    entry per variant under the same ``name``: at most :data:`MAX_VARIANTS` of them, the most
    recently used.
    """
    if variant is not None and not _VARIANT.fullmatch(variant):
        raise ValueError(f"a cache variant is 1-64 lower-case hex digits, got {variant!r}")
    stem = name if variant is None else f"{name}~{variant}"

    def decorate(function: Callable[[], Result]) -> Callable[[], Result]:
        @functools.wraps(function)
        def cached() -> Result:
            if os.environ.get("QTOOLKIT_NO_CACHE"):
                return function()
            directory = cache_directory()
            key = installation_key()
            if key is None or not safe_directory(directory):
                return function()
            fingerprint = source_fingerprint()
            path = directory / f"{stem}-{fingerprint}.pickle"
            found = _load(path, key)
            if found is not _MISSING:
                if variant is not None:
                    _touch(path)
                return found
            # On a miss, one process computes and the others wait for its entry instead of computing
            # the same seconds of sympy again (a cold cache under a parallel test run, a report's two
            # lanes, a kernel's compiling child). The derivations call each other in one order only
            # (the sweeps, then what uses them), so waiting cannot go round in a circle.
            with _entry_lock(directory / f".{stem}.lock"):
                found = _load(path, key)
                if found is not _MISSING:
                    return found
                result = function()
                if variant is None:
                    for older in directory.glob(f"{name}-*.pickle"):  # entries of earlier sources: never read again
                        if older != path:
                            discard(older)
                else:
                    _prune_variants(directory, name, fingerprint, keep=path)
                _store(path, result, key)
            return result

        return cached

    return decorate


def _entry_lock(path: Path):
    """:func:`qtoolkit.core.files.exclusive_lock` on ``path``, or no lock when the lock file cannot be
    created (a read-only cache folder): a cache that cannot be written is not an error, only slower."""
    try:
        os.close(os.open(path, os.O_RDWR | os.O_CREAT, 0o600))
    except OSError:
        return contextlib.nullcontext()
    return exclusive_lock(path)


def variant_of(*parts: object) -> str:
    """A :func:`persistent` variant: 16 hex digits of sha256 over the parts (bytes as they are,
    anything else by its ``repr``)."""
    digest = hashlib.sha256()
    for part in parts:
        data = part if isinstance(part, bytes) else repr(part).encode()
        digest.update(len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()[:16]


def _touch(path: Path) -> None:
    try:
        os.utime(path)
    except OSError:
        pass


def _prune_variants(directory: Path, name: str, fingerprint: str, *, keep: Path) -> None:
    """Discard the variants of ``name`` written by earlier sources, and all but the
    ``MAX_VARIANTS - 1`` most recently used of the current ones (``keep`` is about to be written)."""
    current = []
    for entry in directory.glob(f"{name}~*.pickle"):
        if entry == keep:
            continue
        if not entry.name.endswith(f"-{fingerprint}.pickle"):
            discard(entry)
            continue
        try:
            current.append((entry.stat().st_mtime_ns, entry.name, entry))
        except OSError:
            continue
    current.sort(reverse=True)
    for _mtime, _name, entry in current[MAX_VARIANTS - 1:]:
        discard(entry)


_MISSING = object()


def _load(path: Path, key: bytes) -> object:
    """The entry's value, or ``_MISSING`` when there is none or it fails its tag (then discarded)."""
    body = read_signed_entry(path, key, MAGIC)
    if body is None:
        return _MISSING
    try:
        return pickle.loads(body)  # authenticated: this installation wrote these bytes
    except Exception:  # noqa: BLE001 - an entry of ours that no longer loads (a library changed)
        warn_once(f"discarded cache entry {path.name}: it no longer loads; recomputing")
        discard(path)
        return _MISSING


def _store(path: Path, result: object, key: bytes) -> None:
    """Write atomically; a cache that cannot be written is not an error (only slower)."""
    try:
        body = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except (OSError, pickle.PicklingError):
        return
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(signed_entry(key, MAGIC, path.name, body))
        os.replace(temporary, path)
    except OSError:
        pass
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)

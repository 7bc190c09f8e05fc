"""A disk cache for the toolkit's symbolic derivations.

The forward and backward sweeps and the closed-loop linearisation are seconds of sympy each,
and every command needs some of them, so their results are pickled on disk. The cache key is a hash of every source file of the
``qtoolkit`` package together with the sympy and Python versions: any change to the code makes
a new key, so a stale result can never be returned. Set ``QTOOLKIT_NO_CACHE=1`` to bypass the
cache, ``QTOOLKIT_CACHE_DIR`` to move it (default: ``<venv>/var/cache/qtoolkit``, never under
the repository).

Unpickling runs code, so nothing is unpickled that this installation did not write: each entry
is ``MAGIC``, an HMAC-SHA256 tag under the installation's key, then the pickle, and the tag is
checked before :func:`pickle.loads` sees a byte; the folder must be private to the user
(:mod:`qtoolkit.core.cache_integrity`). An entry that fails — planted, truncated, garbage — is
discarded with one warning line, recomputed and rewritten.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import platform
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from qtoolkit.core.cache_integrity import TAG_BYTES, installation_key, safe_directory, sign, verify, warn_once

__all__ = ["MAGIC", "cache_directory", "persistent", "source_fingerprint"]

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


def persistent(name: str) -> Callable[[Callable[[], Result]], Callable[[], Result]]:
    """Cache the result of a function without arguments on disk (see the module docstring)."""

    def decorate(function: Callable[[], Result]) -> Callable[[], Result]:
        @functools.wraps(function)
        def cached() -> Result:
            if os.environ.get("QTOOLKIT_NO_CACHE"):
                return function()
            directory = cache_directory()
            key = installation_key()
            if key is None or not safe_directory(directory):
                return function()
            path = directory / f"{name}-{source_fingerprint()}.pickle"
            found = _load(path, key)
            if found is not _MISSING:
                return found
            result = function()
            for older in directory.glob(f"{name}-*.pickle"):  # entries of earlier sources: never read again
                if older != path:
                    _discard(older)
            _store(path, result, key)
            return result

        return cached

    return decorate


_MISSING = object()


def _load(path: Path, key: bytes) -> object:
    """The entry's value, or ``_MISSING`` when there is none or it fails its tag (then discarded)."""
    try:
        with open(path, "rb") as handle:
            data = handle.read()
    except FileNotFoundError:
        return _MISSING
    except OSError as error:
        warn_once(f"cache entry {path.name} not read ({error.strerror}); recomputing")
        return _MISSING
    header = len(MAGIC) + TAG_BYTES
    body = data[header:]
    if not (data.startswith(MAGIC) and len(data) > header and verify(key, path.name, body, data[len(MAGIC):header])):
        warn_once(f"discarded cache entry {path.name}: not written by this installation or damaged "
                  "(its authentication tag does not match); recomputing")
        _discard(path)
        return _MISSING
    try:
        return pickle.loads(body)  # authenticated: this installation wrote these bytes
    except Exception:  # noqa: BLE001 - an entry of ours that no longer loads (a library changed)
        warn_once(f"discarded cache entry {path.name}: it no longer loads; recomputing")
        _discard(path)
        return _MISSING


def _discard(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass


def _store(path: Path, result: object, key: bytes) -> None:
    """Write atomically; a cache that cannot be written is not an error (only slower)."""
    try:
        body = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except (OSError, pickle.PicklingError):
        return
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(MAGIC + sign(key, path.name, body) + body)
        os.replace(temporary, path)
    except OSError:
        pass
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)

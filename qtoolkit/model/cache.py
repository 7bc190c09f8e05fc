"""A disk cache for the toolkit's symbolic derivations.

The forward and backward sweeps and the closed-loop linearisation are seconds of sympy each,
and every command needs some of them, so their results are pickled on disk. The cache key is a hash of every source file of the
``qtoolkit`` package together with the sympy and Python versions: any change to the code makes
a new key, so a stale result can never be returned. Set ``QTOOLKIT_NO_CACHE=1`` to bypass the
cache, ``QTOOLKIT_CACHE_DIR`` to move it (default: ``<venv>/var/cache/qtoolkit``, never under
the repository).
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

__all__ = ["cache_directory", "persistent", "source_fingerprint"]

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
            path = cache_directory() / f"{name}-{source_fingerprint()}.pickle"
            try:
                with open(path, "rb") as handle:
                    return pickle.load(handle)
            except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
                pass
            result = function()
            _store(path, result)
            return result

        return cached

    return decorate


def _store(path: Path, result: object) -> None:
    """Write atomically; a cache that cannot be written is not an error (only slower)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    except OSError:
        return
    try:
        with os.fdopen(descriptor, "wb") as handle:
            pickle.dump(result, handle, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(temporary, path)
    except OSError:
        pass
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)

"""Caches that cannot run anyone else's code: authenticated entries in folders only their owner writes.

The toolkit caches symbolic derivations as pickles (:mod:`qtoolkit.model.cache`) and compiled
batch kernels as generated modules with numba's own pickled indexes
(:mod:`qtoolkit.studies.batch.codegen`). Unpickling or importing a file runs code, and a cache
file's name is predictable, so a file planted in a cache folder would run. Two rules close that:

* **Folders.** A cache folder is used only when it is owned by the user running qtoolkit and not
  writable by group or others (:func:`safe_directory`): created so (mode 0700), and refused with
  one warning line otherwise — the work is then done without the cache, never with it.
* **Entries.** Every entry is authenticated with an HMAC-SHA256 under a per-installation key
  (:func:`installation_key`): 32 random bytes in ``<sys.prefix>/var/qtoolkit-cache.key`` (mode
  0600, beside the virtual environment, outside every cache folder, so write access to a cache
  folder does not give the key). An entry whose tag does not verify — planted, truncated,
  written by another installation — is discarded with one warning line and recomputed; nothing
  is unpickled or imported before its tag is checked.
"""

from __future__ import annotations

import functools
import hashlib
import hmac
import os
import secrets
import stat
import sys
from pathlib import Path

__all__ = [
    "KEY_BYTES", "TAG_BYTES", "discard", "installation_key", "key_path", "read_signed_entry", "safe_directory", "sign",
    "signed_entry", "verify", "warn_once",
]

#: Length of the installation key [bytes] (256 bits).
KEY_BYTES = 32
#: Length of an HMAC-SHA256 tag [bytes].
TAG_BYTES = 32

_warned: set[str] = set()


def warn_once(message: str) -> None:
    """One line on stderr, once per process and message."""
    if message not in _warned:
        _warned.add(message)
        print(f"qtoolkit: {message}", file=sys.stderr, flush=True)


def key_path() -> Path:
    """Where the installation key lives: beside the virtual environment (or Python's prefix)."""
    return Path(sys.prefix) / "var" / "qtoolkit-cache.key"


def _owned_private(path: Path, *, directory: bool) -> str | None:
    """Why ``path`` may not be trusted (None when it may): owner and mode."""
    try:
        info = os.lstat(path)
    except OSError as error:
        return f"cannot be read ({error.strerror})"
    if stat.S_ISLNK(info.st_mode):
        return "is a symbolic link"
    if directory != stat.S_ISDIR(info.st_mode):
        return "is not a folder" if directory else "is not a file"
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return "belongs to another user"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return "is writable by other users"
    if not directory and info.st_mode & (stat.S_IRGRP | stat.S_IROTH):
        return "is readable by other users"
    return None


@functools.lru_cache(maxsize=1)
def installation_key() -> bytes | None:
    """The installation's cache key, created on first use; None (with one warning) when it cannot
    be created or is not private to this user — the caches are then not used."""
    path = key_path()
    if not path.exists():
        # Written whole to a private temporary file, then linked into place: a process starting at
        # the same moment sees either no key or the complete one (a link never replaces a file).
        import tempfile

        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=".qtoolkit-cache-key.")
        except OSError as error:
            warn_once(f"caches off: cannot create the cache key {path} ({error.strerror})")
            return None
        try:
            with os.fdopen(descriptor, "w") as handle:  # mkstemp's mode is 0600
                handle.write(secrets.token_hex(KEY_BYTES) + "\n")
            os.link(temporary, path)
        except FileExistsError:
            pass
        except OSError as error:
            warn_once(f"caches off: cannot create the cache key {path} ({error.strerror})")
            return None
        finally:
            if os.path.exists(temporary):
                os.unlink(temporary)
    problem = _owned_private(path, directory=False)
    if problem is not None:
        warn_once(f"caches off: the cache key {path} {problem}")
        return None
    try:
        key = bytes.fromhex(path.read_text(encoding="ascii").strip())
    except (OSError, ValueError, UnicodeDecodeError):
        key = b""
    if len(key) != KEY_BYTES:
        warn_once(f"caches off: the cache key {path} is malformed (delete it to make a new one)")
        return None
    return key


def safe_directory(path: Path) -> bool:
    """Create ``path`` (mode 0700) if needed; whether it may hold cache entries (one warning if not)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as error:
        warn_once(f"cache {path} not used: it cannot be created ({error.strerror})")
        return False
    problem = _owned_private(path, directory=True)
    if problem is not None:
        warn_once(f"cache {path} not used: it {problem} (anyone who can write there could run code as you)")
        return False
    return True


def sign(key: bytes, context: str, data: bytes) -> bytes:
    """The HMAC-SHA256 tag of ``data`` bound to ``context`` (the entry's name, so that a valid entry
    cannot be renamed into another's place)."""
    return hmac.new(key, context.encode() + b"\0" + data, hashlib.sha256).digest()


def verify(key: bytes, context: str, data: bytes, tag: bytes) -> bool:
    """Whether ``tag`` is :func:`sign` of ``data`` (in constant time)."""
    return hmac.compare_digest(sign(key, context, data), tag)


def signed_entry(key: bytes, magic: bytes, name: str, body: bytes) -> bytes:
    """A cache entry's bytes: ``magic`` (the format's name), the :func:`sign` tag of ``body`` bound to
    the entry's file ``name``, then ``body`` (:func:`read_signed_entry` reads it back)."""
    return magic + sign(key, name, body) + body


def read_signed_entry(path: Path, key: bytes, magic: bytes, *, what: str = "cache entry") -> bytes | None:
    """The body of the :func:`signed_entry` at ``path``, or None when there is none to use.

    An entry that cannot be read counts as none (one warning); one that is not authentic —
    planted, garbage, truncated, another installation's, another entry's moved into place — is
    discarded with one warning (``what`` names it) and counts as none, so that its caller
    recomputes and rewrites it."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as error:
        warn_once(f"{what} {path.name} not read ({error.strerror}); recomputing")
        return None
    header = len(magic) + TAG_BYTES
    body = data[header:]
    if data.startswith(magic) and len(data) > header and verify(key, path.name, body, data[len(magic):header]):
        return body
    warn_once(f"discarded {what} {path.name}: not written by this installation or damaged "
              "(its authentication tag does not match); recomputing")
    discard(path)
    return None


def discard(path: Path) -> None:
    """Remove a cache file if it is there (a cache that cannot be cleaned is only slower)."""
    try:
        path.unlink()
    except OSError:
        pass

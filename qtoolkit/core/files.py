"""Writing output files whole or not at all.

Every file qtoolkit writes (reports, trajectories, figures, URDFs, study data) goes through
:func:`atomic_output_path`: the content is written to a temporary file in the destination's
folder and renamed over the destination only when complete, so an error or Ctrl-C midway
leaves the previous file (if any) untouched and no partial file behind. A file that replaces an
existing one keeps that file's permissions (an output made private with ``chmod 600`` stays so).

A *set* of files that belong together (a batch study's npz data and its figures) goes through
:func:`atomic_output_set`: every file is written to a staging folder first, and only when all
are complete do they replace their targets, one atomic rename each; if a rename fails, the ones
already made are undone, so a failure leaves the previous set as it was. :func:`check_output_targets`
checks the folder and every target before a long computation, without creating anything.

A cache entry that several processes may build at once (a batch kernel, on a cold cache, under a
parallel test run or two shells) is built under :func:`exclusive_lock`: one builds it, the others
wait and then find it built.
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from qtoolkit.core.errors import InputError

__all__ = [
    "atomic_output_path", "atomic_output_set", "check_output_directory", "check_output_file", "check_output_targets",
    "check_regular_file", "check_writable_directory", "exclusive_lock", "read_regular_file", "write_atomically",
    "write_figure",
]


def _new_file_mode(path: Path) -> int:
    """The permissions ``path`` should get: those of the file it replaces, else what ``open`` would give."""
    try:
        existing = os.stat(path)
    except OSError:
        existing = None
    if existing is not None and stat.S_ISREG(existing.st_mode):
        return stat.S_IMODE(existing.st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def atomic_output_path(path: str | Path, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success it replaces ``path`` atomically.

    The temporary file gets the permissions of the file it replaces, or, for a new file, those a
    plain ``open`` would give (``mkstemp`` makes it 0600), and ``path``'s suffix (or ``suffix``),
    so that writers that choose a format from the name (numpy, matplotlib) see the right one. On
    failure it is removed.
    """
    path = Path(path)
    descriptor, temporary = tempfile.mkstemp(
        prefix=f".{path.stem}-", suffix=path.suffix if suffix is None else suffix, dir=path.parent
    )
    os.close(descriptor)
    try:
        os.chmod(temporary, _new_file_mode(path))
        yield Path(temporary)
        # The writer may have replaced the file (numpy and matplotlib reopen by name): set it again.
        os.chmod(temporary, _new_file_mode(path))
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


@contextmanager
def exclusive_lock(path: str | Path) -> Iterator[None]:
    """Hold an advisory lock on ``path`` (created if missing, left in place) for the block; wait
    while another process holds it. The kernel releases it when its holder ends, however it ends
    (SIGKILL included), so a killed builder never blocks the next one. Where ``fcntl`` does not
    exist (Windows) the block runs unlocked."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        yield
    finally:
        os.close(descriptor)  # closing the only descriptor releases the lock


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


def _nearest_existing(directory: Path) -> Path:
    """``directory`` or its closest ancestor that exists (a dangling symbolic link counts as existing)."""
    candidate = directory
    while not os.path.lexists(candidate) and candidate != candidate.parent:
        candidate = candidate.parent
    return candidate


def check_output_directory(path: str | Path, *, option: str = "--out") -> Path:
    """Check that ``path`` is a folder files can be written to, or one that can be created; create nothing.

    The folder itself, or, when it does not exist yet, its closest existing ancestor, must be a
    directory in which a file can be made (tried with a temporary file, removed at once: this
    catches read-only mounts and access control lists that mode bits do not show). Raises a
    one-line :class:`InputError` naming the folder and the reason.
    """
    directory = Path(path)
    existing = _nearest_existing(directory.absolute())
    if not existing.exists():
        raise InputError(f"{option} {directory}: {existing} is a dangling symbolic link")
    if not existing.is_dir():
        where = "exists and is not a directory" if existing == directory.absolute() else (
            f"cannot be created: {existing} is not a directory")
        raise InputError(f"{option} {directory} {where}")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".qtoolkit-write-test."):
            pass
    except OSError as error:
        reason = error.strerror or type(error).__name__
        target = "" if existing == directory.absolute() else f" (its closest existing folder {existing})"
        raise InputError(f"{option} {directory}: cannot write there{target}: {reason}") from None
    return directory


def check_output_targets(directory: str | Path, names: Sequence[str], *, option: str = "--out") -> list[Path]:
    """:func:`check_output_directory`, and every ``directory/name`` absent or a file that can be replaced.

    A target that is a folder, or anything but a regular file or a symbolic link (a FIFO, a
    socket, a device), is refused with one line; nothing is created. Returns the target paths.
    """
    directory = check_output_directory(directory, option=option)
    targets = []
    for name in names:
        if not name or Path(name).name != name:
            raise InputError(f"{option} {directory}: {name!r} is not a plain file name")
        target = directory / name
        if target.is_dir():
            raise InputError(f"{option} {directory}: cannot write {target}: it is a directory")
        if os.path.lexists(target) and not target.is_symlink() and not target.is_file():
            raise InputError(f"{option} {directory}: cannot write {target}: it exists and is not a regular file")
        targets.append(target)
    if len(set(names)) != len(names):
        raise InputError(f"{option} {directory}: the output names repeat: {', '.join(names)}")
    return targets


def _create_folders(directory: Path) -> list[Path]:
    """Create ``directory`` and its missing parents; the folders created, outermost first."""
    missing = []
    candidate = directory
    while not os.path.lexists(candidate) and candidate != candidate.parent:
        missing.append(candidate)
        candidate = candidate.parent
    directory.mkdir(parents=True, exist_ok=True)
    return missing[::-1]


def _keep_previous(target: Path, staging: Path, name: str) -> Path | None:
    """A second name for the file ``target`` is now (a hard link, else a copy), or None if there is none."""
    if not os.path.lexists(target):
        return None
    previous = staging / f"previous-{name}"
    try:
        os.link(target, previous, follow_symlinks=False)
    except OSError:
        if target.is_symlink():
            os.symlink(os.readlink(target), previous)
        else:
            shutil.copy2(target, previous)
    return previous


@contextmanager
def atomic_output_set(directory: str | Path, names: Sequence[str], *,
                      option: str = "--out") -> Iterator[dict[str, Path]]:
    """Yield ``{name: temporary path}`` for files that replace ``directory/name`` all together or not at all.

    The targets are checked first (:func:`check_output_targets`). The temporary files live in a
    hidden staging folder inside ``directory`` (same file system, so the final renames are
    atomic) and keep each name's suffix. After the block, each target gets the permissions of the
    file it replaces (or the umask's) and is replaced by one ``os.replace``; if any step fails,
    the targets already replaced get their previous content back, a target that did not exist
    is removed, and folders this call created are removed again. The staging folder is always
    removed. An interrupt during the block leaves every previous file as it was; an OSError
    (a full disk, a path blocked meanwhile) becomes a one-line :class:`InputError`.
    """
    directory = Path(directory)
    check_output_targets(directory, names, option=option)
    try:
        created = _create_folders(directory)
    except OSError as error:
        raise InputError(f"{option} {directory}: cannot create it: {error.strerror or error}") from None
    staging: Path | None = None
    replaced: list[tuple[Path, Path | None]] = []
    try:
        staging = Path(tempfile.mkdtemp(prefix=".qtoolkit-staging-", dir=directory))
        temporaries = {name: staging / name for name in names}
        yield temporaries
        missing = [name for name, temporary in temporaries.items() if not temporary.is_file()]
        if missing:
            raise RuntimeError(f"output set incomplete: {', '.join(missing)} not written")
        for name, temporary in temporaries.items():
            target = directory / name
            os.chmod(temporary, _new_file_mode(target))
            previous = _keep_previous(target, staging, name)
            os.replace(temporary, target)
            replaced.append((target, previous))
    except BaseException as error:
        for target, previous in reversed(replaced):
            try:
                if previous is None:
                    os.unlink(target)
                else:
                    os.replace(previous, target)
            except OSError:
                pass
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
            staging = None
        for folder in reversed(created):
            try:
                folder.rmdir()
            except OSError:
                break
        if isinstance(error, OSError):
            reason = error.strerror or str(error) or type(error).__name__
            raise InputError(f"{option} {directory}: cannot write the output files ({reason}); the previous ones "
                             f"are unchanged") from None
        raise
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)


def check_output_file(path: str | Path, what: str) -> Path:
    """Refuse, before any computation, an output path that cannot be written as a file (one line).

    A directory (or anything but a regular file) at ``path``, a folder that is missing or is not
    a directory, and a folder where no file can be created (permissions, a read-only mount) are
    each named; the last is tried by creating and removing a temporary file there, the way the
    atomic writer will.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {path} is a directory, not a file")
    if path.exists() and not path.is_file():
        raise InputError(f"{what} {path} exists and is not a regular file")
    folder = path.parent
    if not folder.exists():
        raise InputError(f"folder for the {what} does not exist: {folder}")
    if not folder.is_dir():
        raise InputError(f"folder for the {what} is not a directory: {folder}")
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".qtoolkit-write-test."):
            pass
    except OSError as error:
        raise InputError(f"cannot write the {what} in {folder}: {error.strerror or error}") from None
    return path


def check_regular_file(path: str | Path, *, what: str) -> Path:
    """``path`` if it names a regular file (through any symbolic links), else a one-line InputError
    that says what it is instead: missing, a broken or looping symbolic link, a directory, a FIFO,
    a socket, a device, or unreachable. Nothing is opened. ``what`` names the file in messages
    (``"URDF"``: "URDF path is a directory, not a file: …")."""
    path = Path(path)
    try:
        status = path.stat()
    except OSError as error:
        raise InputError(_unusable_path_message(path, error, what)) from None
    if not stat.S_ISREG(status.st_mode):
        raise InputError(_not_regular_message(path, status.st_mode, what))
    return path


def read_regular_file(path: str | Path, *, what: str, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``, or a one-line InputError.

    The path is checked before opening (:func:`check_regular_file`), opened without blocking and
    checked again on the open descriptor, and at most ``max_bytes + 1`` bytes are read: a FIFO, a
    device or a file swapped for one in between is refused, never waited on.
    """
    path = check_regular_file(path, what=what)
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        raise InputError(_unusable_path_message(path, error, what)) from None
    with os.fdopen(descriptor, "rb") as stream:
        try:
            status = os.fstat(descriptor)
            if not stat.S_ISREG(status.st_mode):
                raise InputError(_not_regular_message(path, status.st_mode, what))
            if status.st_size > max_bytes:
                raise InputError(f"{what} file too large ({status.st_size} bytes > {max_bytes}): {path}")
            data = stream.read(max_bytes + 1)
        except OSError as error:
            raise InputError(f"{what} file could not be read: {path}: {error.strerror}") from None
    if len(data) > max_bytes:
        raise InputError(f"{what} file too large (more than {max_bytes} bytes): {path}")
    return data


def _not_regular_message(path: Path, mode: int, what: str) -> str:
    if stat.S_ISDIR(mode):
        return f"{what} path is a directory, not a file: {path}"
    if stat.S_ISFIFO(mode):
        return f"{what} path is a named pipe (FIFO), not a regular file (refused unread: reading it could block): {path}"
    kind = "a socket" if stat.S_ISSOCK(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a special file"
    return f"{what} path is {kind}, not a regular file: {path}"


def _unusable_path_message(path: Path, error: OSError, what: str) -> str:
    """What is wrong with ``path``, given the error that stat or open raised on it."""
    if error.errno == errno.ENOENT:
        try:
            target = os.readlink(path)
        except OSError:  # not a symbolic link (or no longer one)
            return f"{what} file not found: {path}"
        return f"{what} path is a broken symbolic link (its target {target!r} does not exist): {path}"
    if error.errno == errno.ELOOP:
        return f"{what} path is a symbolic link loop (too many levels of symbolic links): {path}"
    if error.errno == errno.ENOTDIR:
        return f"{what} path goes through something that is not a directory: {path}"
    if error.errno in (errno.EACCES, errno.EPERM):
        return f"{what} file is not readable (permission denied): {path}"
    if error.errno == errno.ENAMETOOLONG:
        return f"{what} path is too long: {str(path)[:80]}…"
    return f"{what} file could not be read: {path}: {error.strerror or type(error).__name__}"

"""The figures' font subsets computed once: fontTools' subsetting of each embedded font, kept on disk.

A report figure is saved as PDF with its text in embedded TrueType fonts (``pdf.fonttype`` 42),
and matplotlib's PDF backend subsets each font to the glyphs the figure uses with fontTools. That
subsetting is about half of saving a figure (measured: the quick report's 21 figures took 10.0 s
to save one after another, 4.9 s with every subset already computed, the same bytes), and it
is the same work on every build: a subset depends only on the font file and the glyphs.

:func:`cached_subsets` routes the backend's ``get_glyphs_subset`` (a private function of
matplotlib's ``_backend_pdf_ps``, looked up by the PDF backend at each save) through this cache
while a figure is saved (:func:`qtoolkit.report.figure_pdf.figure_pdf`). A subset is the
font file that fontTools wrote and the map from the font's glyph indices to the subset's: on a
hit, the backend receives exactly those bytes and that map, so the PDF is byte for byte the one a
fresh subsetting gives (tested). Entries live in this process's memory and, as one file each, in
``font-subsets-matplotlib-<version>-fonttools-<version>`` of the toolkit's cache, named by a hash
of the font file's path, face, SHA-256 and the glyphs. They are authenticated like the formula
cache's (:mod:`qtoolkit.core.cache_integrity`: ``MAGIC``, an HMAC-SHA256 tag under the
installation's key bound to the entry's name), so that no planted file puts a font into a report;
one that fails is discarded with one warning and recomputed. ``QTOOLKIT_NO_CACHE=1`` bypasses
the folder.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import matplotlib

from qtoolkit.core.cache_integrity import discard, installation_key, read_signed_entry, signed_entry, warn_once
from qtoolkit.core.files import write_atomically
from qtoolkit.report.cache_folders import file_digest, keep_most_recent, mark_used, remove_other_versions, versioned_folder

__all__ = ["FOLDER_PREFIX", "MAGIC", "MAX_ENTRIES", "cached_subsets"]

#: The first bytes of every entry (the format's name and version).
MAGIC = b"qtoolkit-font-subset 1\n"
#: The cache folder's name before the library versions (:mod:`qtoolkit.report.cache_folders`).
FOLDER_PREFIX = "font-subsets"
#: Entries kept (about 20 kB each; a report of either mode writes 30–60): beyond this many, the
#: least recently used (written, or read from disk) are deleted when a new one is written.
MAX_ENTRIES = 1000

_memory: dict[str, tuple[bytes, dict[int, int]]] = {}
_swap_lock = threading.RLock()


class _WrittenFont:
    """Stands for the subset ``TTFont``: the backend only writes it out (``font_as_file``)."""

    def __init__(self, data: bytes) -> None:
        self._data = data

    def save(self, file, reorderTables: bool = False) -> None:  # noqa: N803 - fontTools' keyword
        file.write(self._data)


class _Subset:
    """What the backend reads from a subsetting: ``font`` and ``glyph_index_map``."""

    def __init__(self, data: bytes, glyph_index_map: dict[int, int]) -> None:
        self.font = _WrittenFont(data)
        self.glyph_index_map = glyph_index_map


@contextmanager
def cached_subsets() -> Iterator[None]:
    """While in this context, matplotlib's PDF backend takes its font subsets from the cache."""
    from matplotlib.backends import _backend_pdf_ps

    with _swap_lock:
        original = _backend_pdf_ps.get_glyphs_subset

        def get_glyphs_subset(fontfile, glyphs):
            return _subset(original, fontfile, glyphs)

        _backend_pdf_ps.get_glyphs_subset = get_glyphs_subset
        try:
            yield
        finally:
            _backend_pdf_ps.get_glyphs_subset = original


@contextmanager
def _subset(original, fontfile, glyphs) -> Iterator[_Subset]:
    glyphs = sorted({int(glyph) for glyph in glyphs})
    digest = file_digest(str(fontfile))
    if digest is None:  # an unreadable font: let matplotlib report it
        with original(fontfile, glyphs) as subset:
            yield subset
        return
    identity = {"font": str(fontfile), "face": int(getattr(fontfile, "face_index", 0)), "sha256": digest,
                "glyphs": glyphs}
    name = f"subset-{hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:32]}.bin"
    if name not in _memory:
        _memory[name] = _stored(name, identity) or _computed(original, fontfile, glyphs, name, identity)
    data, index_map = _memory[name]
    yield _Subset(data, dict(index_map))


def _computed(original, fontfile, glyphs: list[int], name: str, identity: dict) -> tuple[bytes, dict[int, int]]:
    from matplotlib.backends._backend_pdf_ps import font_as_file

    with original(fontfile, glyphs) as subset:
        result = font_as_file(subset.font).getvalue(), {int(key): int(value) for key, value in subset.glyph_index_map.items()}
    _store(name, identity, *result)
    return result


def _folder() -> Path | None:
    import fontTools

    return versioned_folder(FOLDER_PREFIX, f"matplotlib-{matplotlib.__version__}-fonttools-{fontTools.version}")


def _stored(name: str, identity: dict) -> tuple[bytes, dict[int, int]] | None:
    """The entry's subset; None when there is none or it fails its tag or its form (then
    discarded, with one warning)."""
    folder = _folder()
    key = installation_key() if folder is not None else None
    if key is None:
        return None
    path = folder / name
    body = read_signed_entry(path, key, MAGIC, what="font subset cache entry")
    if body is None:
        return None
    try:
        header, data = body.split(b"\n", 1)
        entry = json.loads(header)
        index_map = {int(original): int(subset) for original, subset in entry["glyph_index_map"]}
        problem = ("it holds another subset" if entry["identity"] != identity
                   else "its font data is damaged" if hashlib.sha256(data).hexdigest() != entry["data_sha256"] else None)
    except (ValueError, KeyError, TypeError):
        problem = "it no longer loads"
    if problem is not None:
        warn_once(f"discarded font subset cache entry {name}: {problem}; recomputing")
        discard(path)
        return None
    mark_used(path)
    return data, index_map


def _store(name: str, identity: dict, data: bytes, index_map: dict[int, int]) -> None:
    """Write the entry atomically; a cache that cannot be written is not an error (only slower)."""
    folder = _folder()
    key = installation_key() if folder is not None else None
    if key is None:
        return
    header = json.dumps({"identity": identity, "data_sha256": hashlib.sha256(data).hexdigest(),
                         "glyph_index_map": sorted(index_map.items())}, sort_keys=True).encode()
    remove_other_versions(folder, FOLDER_PREFIX)
    try:
        write_atomically(folder / name, signed_entry(key, MAGIC, name, header + b"\n" + data))
    except OSError:
        return
    keep_most_recent(folder, "subset-*.bin", MAX_ENTRIES)

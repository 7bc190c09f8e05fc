"""The typesetting's final pass input, kept from one build to the next of the same document.

Typesetting repeats passes until the page references are stable (:meth:`PdfRenderer.render`):
a layout pass that only learns the pages (1.4 s of the quick report's 2.9 s typesetting,
measured), then drawing passes. The last pass's input — the pages of the markers, the page
count and the deferred figures — depends only on the document, so a rebuild of the same
document can start from it and typeset in one drawing pass, as LaTeX starts from its ``.aux``
file. The renderer checks it: the pass from it is the document only if its layout is that
input again; otherwise the passes start over. So the PDF is the same bytes with or without a
remembered input (:meth:`PdfRenderer.render` gives the argument).

The document is identified by :func:`document_key`, a SHA-256 over everything the passes depend
on: the package's sources, the versions of reportlab, pypdf and matplotlib, and text that
determines every block (the sections' blocks, each figure by its caption, width and page
size, and the front matter's inputs). Entries are signed JSON (:mod:`qtoolkit.core.cache_integrity`)
in ``layouts-reportlab-<version>`` of the toolkit's cache, at most :data:`MAX_ENTRIES`, the least
recently used deleted first; a bad one is discarded with one warning. ``QTOOLKIT_NO_CACHE=1``
bypasses them.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path

from qtoolkit.core.cache_integrity import discard, installation_key, read_signed_entry, signed_entry, warn_once
from qtoolkit.core.files import write_atomically
from qtoolkit.report.cache_folders import keep_most_recent, mark_used, remove_other_versions, versioned_folder
from qtoolkit.report.render import PassInput

__all__ = ["FOLDER_PREFIX", "MAGIC", "MAX_ENTRIES", "document_key", "recall", "remember"]

#: The first bytes of every entry (the format's name and version).
MAGIC = b"qtoolkit-layout 1\n"
#: The cache folder's name before reportlab's version (:mod:`qtoolkit.report.cache_folders`).
FOLDER_PREFIX = "layouts"
#: Documents remembered (a report per mode, seed and day; each entry is a few kB).
MAX_ENTRIES = 16


def document_key(parts: Iterable[str]) -> str:
    """SHA-256 (hex) of the package's sources, the typesetting libraries' versions and ``parts``
    (texts that together determine the document's blocks)."""
    import matplotlib
    import pypdf
    import reportlab

    from qtoolkit.model.cache import source_fingerprint

    digest = hashlib.sha256()
    for part in (source_fingerprint(), reportlab.Version, pypdf.__version__, matplotlib.__version__, *parts):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def _folder() -> Path | None:
    import reportlab

    return versioned_folder(FOLDER_PREFIX, f"reportlab-{reportlab.Version}")


def _path(key: str) -> tuple[Path, bytes] | None:
    folder = _folder()
    secret = installation_key() if folder is not None else None
    return None if secret is None else (folder / f"layout-{key[:32]}.json", secret)


def recall(key: str) -> PassInput | None:
    """The remembered final pass input of the document ``key``, or None."""
    found = _path(key)
    if found is None:
        return None
    path, secret = found
    body = read_signed_entry(path, secret, MAGIC, what="layout cache entry")
    if body is None:
        return None
    try:
        entry = json.loads(body)
        if entry["key"] != key:
            raise ValueError("another document's")
        start = PassInput(pages={str(name): int(page) for name, page in entry["pages"].items()},
                          page_count=int(entry["page_count"]), deferred=frozenset(int(n) for n in entry["deferred"]))
    except (ValueError, KeyError, TypeError, AttributeError):
        warn_once(f"discarded layout cache entry {path.name}: it does not load; recomputing")
        discard(path)
        return None
    mark_used(path)
    return start


def remember(key: str, start: PassInput) -> None:
    """Keep ``start`` for the document ``key`` (atomically; a cache that cannot be written is only slower)."""
    found = _path(key)
    if found is None:
        return
    path, secret = found
    body = json.dumps({"key": key, "pages": start.pages, "page_count": start.page_count,
                       "deferred": sorted(start.deferred)}, sort_keys=True).encode()
    remove_other_versions(path.parent, FOLDER_PREFIX)
    try:
        write_atomically(path, signed_entry(secret, MAGIC, path.name, body))
    except OSError:
        return
    keep_most_recent(path.parent, "layout-*.json", MAX_ENTRIES)

"""Formula layouts computed once: matplotlib's mathtext layout of each formula, kept on disk.

Laying out a formula with mathtext is a pyparsing parse, a fifth of the quick report's
typesetting for its ~50 distinct formulas, and the same on every run. :func:`formula_layout`
keeps each layout — the glyphs (font file, size, code point, position) and the rules (fraction
bars, radicals), all that drawing the formula needs — as one JSON file in the toolkit's cache
folder (``formulas-matplotlib-<version>`` in :func:`qtoolkit.model.cache.cache_directory`), named
by a hash of what the layout depends on: the LaTeX, the font size, matplotlib's version and its
``mathtext.*`` and ``font.*`` settings. The entry also names the font files its glyphs come from,
with their SHA-256, and is used only while those files are unchanged. A folder of another
matplotlib version is never read again and is removed.

JSON needs no unpickling, so an entry cannot run code; it is still authenticated like the
derivation cache's entries (``MAGIC``, an HMAC-SHA256 tag under the installation's key bound to
the entry's name, then the JSON; :mod:`qtoolkit.core.cache_integrity`), so that nothing planted
in the folder can put another formula into a report. An entry that fails — planted, damaged, of
another installation, another formula's moved into place — is discarded with one warning line,
recomputed and rewritten (atomically, :func:`qtoolkit.core.files.write_atomically`).
``QTOOLKIT_NO_CACHE=1`` bypasses the folder, as it does for the derivations.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib

from qtoolkit.core.cache_integrity import discard, installation_key, read_signed_entry, signed_entry, warn_once
from qtoolkit.core.files import write_atomically
from qtoolkit.report.cache_folders import file_digest, remove_other_versions, versioned_folder

__all__ = ["MAGIC", "FormulaLayout", "formula_layout"]

#: The first bytes of every entry (the format's name and version).
MAGIC = b"qtoolkit-formula 2\n"


@dataclass(frozen=True)
class FormulaLayout:
    """A formula as mathtext lays it out at 72 dpi, all lengths in pt: its box (``height`` above
    the bottom, ``depth`` of it below the baseline), the glyphs as (font file, size, code point,
    x, y from the baseline) and the rules as (x, y, width, height)."""

    width: float
    height: float
    depth: float
    glyphs: tuple[tuple[str, float, int, float, float], ...]
    rects: tuple[tuple[float, float, float, float], ...]


_layouts: dict[tuple[str, float, str], FormulaLayout] = {}


def formula_layout(latex: str, font_size: float) -> FormulaLayout:
    """The mathtext layout of ``$latex$`` at ``font_size`` [pt] under the current matplotlib
    settings: from this process's memory, else from the disk cache, else computed (and stored)."""
    settings = _settings()
    memo = (latex, font_size, settings)
    if memo not in _layouts:
        _layouts[memo] = _cached(latex, font_size, settings)
    return _layouts[memo]


def _settings() -> str:
    """The matplotlib settings a formula's layout depends on, as canonical JSON."""
    params = matplotlib.rcParams
    return json.dumps({name: str(params[name]) for name in sorted(params) if name.startswith(("mathtext.", "font."))})


def _computed(latex: str, font_size: float) -> FormulaLayout:
    from matplotlib.font_manager import FontProperties

    parsed = _parser().parse(f"${latex}$", dpi=72, prop=FontProperties(size=font_size))
    return FormulaLayout(
        width=float(parsed.width), height=float(parsed.height), depth=float(parsed.depth),
        glyphs=tuple((str(font.fname), float(size), int(code), float(x), float(y))
                     for font, size, code, _index, x, y in parsed.glyphs),
        rects=tuple(tuple(float(value) for value in rect) for rect in parsed.rects),
    )


@functools.lru_cache(maxsize=1)
def _parser():
    from matplotlib.mathtext import MathTextParser

    return MathTextParser("path")


def _cached(latex: str, font_size: float, settings: str) -> FormulaLayout:
    folder = _folder()
    key = installation_key() if folder is not None else None
    if key is None:
        return _computed(latex, font_size)
    identity = {"latex": latex, "font_size": font_size, "matplotlib": matplotlib.__version__, "settings": settings}
    path = folder / f"formula-{hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:32]}.json"
    found = _load(path, key, identity)
    if found is not None:
        return found
    layout = _computed(latex, font_size)
    _store(path, key, identity, layout)
    return layout


#: The cache folder's name before matplotlib's version (:mod:`qtoolkit.report.cache_folders`).
FOLDER_PREFIX = "formulas-matplotlib"


def _folder() -> Path | None:
    """This matplotlib version's folder of entries, or None when the cache is off or its folder
    may not be used."""
    return versioned_folder(FOLDER_PREFIX, matplotlib.__version__)


def _load(path: Path, key: bytes, identity: dict) -> FormulaLayout | None:
    """The entry's layout; None when there is none, its fonts changed, or it fails its tag or its
    form (then discarded, with one warning)."""
    body = read_signed_entry(path, key, MAGIC, what="formula cache entry")
    if body is None:
        return None
    try:
        entry = json.loads(body)
        layout = FormulaLayout(
            width=float(entry["width"]), height=float(entry["height"]), depth=float(entry["depth"]),
            glyphs=tuple((str(font), float(size), int(code), float(x), float(y))
                         for font, size, code, x, y in entry["glyphs"]),
            rects=tuple((float(x), float(y), float(width), float(height)) for x, y, width, height in entry["rects"]),
        )
        fonts = dict(entry["fonts"])
        same_key = entry["identity"] == identity
    except (ValueError, KeyError, TypeError):
        return _discarded(path, "it no longer loads")
    if not same_key:
        return _discarded(path, "it holds another formula")
    if any(file_digest(font) != digest for font, digest in fonts.items()):
        return None  # a font file changed: recomputed and rewritten, nothing wrong
    return layout


def _discarded(path: Path, reason: str) -> None:
    warn_once(f"discarded formula cache entry {path.name}: {reason}; recomputing")
    discard(path)
    return None


def _store(path: Path, key: bytes, identity: dict, layout: FormulaLayout) -> None:
    """Write the entry atomically; a cache that cannot be written is not an error (only slower)."""
    fonts = {font: file_digest(font) for font in sorted({glyph[0] for glyph in layout.glyphs})}
    if None in fonts.values():
        return
    body = json.dumps({
        "identity": identity, "fonts": fonts, "width": layout.width, "height": layout.height, "depth": layout.depth,
        "glyphs": layout.glyphs, "rects": layout.rects,
    }, sort_keys=True).encode()
    remove_other_versions(path.parent, FOLDER_PREFIX)
    try:
        write_atomically(path, signed_entry(key, MAGIC, path.name, body))
    except OSError:
        pass

"""The report's fonts are matplotlib's own, whatever the machine's fonts and font cache say.

matplotlib's font cache (~/.cache/matplotlib) is shared by every environment of one matplotlib
version; one written by another environment can lack this installation's bundled fonts, and a
system copy of DejaVu (/usr/share/fonts) then takes their place with other glyph metrics — the
same report came out with other spacing around its radical signs.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
from matplotlib import font_manager

from qtoolkit.report.figure_pdf import use_bundled_fonts

BUNDLED = (Path(matplotlib.get_data_path()) / "fonts" / "ttf").resolve()


def test_a_cache_without_the_bundled_fonts_is_repaired(monkeypatch):
    manager = font_manager.fontManager
    stripped = [entry for entry in manager.ttflist if Path(entry.fname).resolve().parent != BUNDLED]
    fake_system = font_manager.FontEntry(fname="/nonexistent/system/DejaVuSans.ttf", name="DejaVu Sans")
    monkeypatch.setattr(manager, "ttflist", [*stripped, fake_system])
    font_manager.FontManager._findfont_cached.cache_clear()
    try:
        use_bundled_fonts()
        for family in ("DejaVu Sans", "DejaVu Sans Display", "DejaVu Sans Mono"):
            found = Path(font_manager.findfont(family, fallback_to_default=False)).resolve()
            assert found.parent == BUNDLED, (family, found)
        assert fake_system not in manager.ttflist
    finally:
        font_manager.FontManager._findfont_cached.cache_clear()

"""Formula layouts are computed once and read back from disk; a bad entry is discarded, with one
warning, and rewritten (the style of tests/test_cache_integrity.py, in process: the entries are
JSON, so nothing planted can run, and the question is only whether it is believed)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from matplotlib import rc_context

from qtoolkit.core import cache_integrity
from qtoolkit.report import formula_cache
from qtoolkit.report.figure_pdf import figure_style
from qtoolkit.report.formula_cache import MAGIC, formula_layout

FORMULA, OTHER = r"\dot{y}_1 = \dfrac{y_2}{c_1 + c_2 \cos y_3}", r"\zeta = \sqrt{c_4}"
#: A key this test's "installation" signs with (the real one is never read).
KEY = bytes(range(32))


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch) -> Path:
    """An empty cache folder of a fresh process: nothing remembered, nothing warned yet."""
    monkeypatch.setenv("QTOOLKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("QTOOLKIT_NO_CACHE", raising=False)
    monkeypatch.setattr(formula_cache, "installation_key", lambda: KEY)
    monkeypatch.setattr(formula_cache, "_layouts", {})
    monkeypatch.setattr(cache_integrity, "_warned", set())
    return tmp_path / "cache"


def _entries(cache: Path) -> list[Path]:
    return sorted(cache.glob("formulas-matplotlib-*/formula-*.json"))


def _fresh(monkeypatch) -> None:
    """Forget this process's layouts, as a new run would."""
    monkeypatch.setattr(formula_cache, "_layouts", {})


def test_a_layout_is_computed_once_then_read_from_disk_unchanged(cache: Path, monkeypatch) -> None:
    with figure_style():
        computed = formula_layout(FORMULA, 11.0)
        (entry,) = _entries(cache)
        assert entry.read_bytes().startswith(MAGIC)
        _fresh(monkeypatch)
        monkeypatch.setattr(formula_cache, "_computed", lambda *_arguments: pytest.fail("parsed again"))
        assert formula_layout(FORMULA, 11.0) == computed  # every glyph and rule, to the bit
    assert computed.glyphs and computed.rects and all(Path(glyph[0]).is_file() for glyph in computed.glyphs)


def test_the_layout_follows_the_size_and_the_settings(cache: Path) -> None:
    with figure_style():
        base = formula_layout(FORMULA, 11.0)
        assert formula_layout(FORMULA, 9.0).width < base.width
        with rc_context({"mathtext.fontset": "cm"}):
            other_fonts = formula_layout(FORMULA, 11.0)
    assert {glyph[0] for glyph in other_fonts.glyphs} != {glyph[0] for glyph in base.glyphs}
    assert len(_entries(cache)) == 3


def _planted(entry: Path) -> bytes:
    """A well-formed entry with another formula's glyphs, signed without the installation's key."""
    body = json.loads(entry.read_bytes()[len(MAGIC) + cache_integrity.TAG_BYTES:])
    body["glyphs"] = [[body["glyphs"][0][0], 11.0, ord("X"), 0.0, 0.0]]
    data = json.dumps(body, sort_keys=True).encode()
    return cache_integrity.signed_entry(b"\0" * 32, MAGIC, entry.name, data)


@pytest.mark.parametrize("damage", ["planted", "garbage", "truncated", "empty", "another formula's", "short tag"])
def test_a_bad_entry_is_discarded_with_one_warning_recomputed_and_rewritten(
        cache: Path, monkeypatch, capsys, damage: str) -> None:
    with figure_style():
        good = formula_layout(FORMULA, 11.0)
        (entry,) = _entries(cache)
        formula_layout(OTHER, 11.0)
        (other,) = set(_entries(cache)) - {entry}
        data = entry.read_bytes()
        entry.write_bytes({
            "planted": _planted(entry), "garbage": b"not a cache entry at all", "truncated": data[: len(data) // 2],
            "empty": b"", "another formula's": other.read_bytes(), "short tag": MAGIC + b"z" * 5,
        }[damage])
        capsys.readouterr()
        _fresh(monkeypatch)
        assert formula_layout(FORMULA, 11.0) == good
        warning = capsys.readouterr().err
        assert warning.count("\n") == 1 and "discarded formula cache entry" in warning, warning
        assert entry.read_bytes() == data, "rewritten by this installation"
        _fresh(monkeypatch)
        assert formula_layout(FORMULA, 11.0) == good
    assert capsys.readouterr().err == "", "repaired"


def test_a_changed_font_file_makes_the_entry_recomputed_quietly(cache: Path, monkeypatch, capsys) -> None:
    with figure_style():
        good = formula_layout(FORMULA, 11.0)
        _fresh(monkeypatch)
        monkeypatch.setattr(formula_cache, "file_digest", lambda _path: "another version of the font")
        monkeypatch.setattr(formula_cache, "_store", lambda *_arguments: None)
        calls = []
        computed = formula_cache._computed
        monkeypatch.setattr(formula_cache, "_computed",
                            lambda *arguments: calls.append(arguments) or computed(*arguments))
        assert formula_layout(FORMULA, 11.0) == good
    assert len(calls) == 1 and capsys.readouterr().err == ""


def test_no_cache_writes_nothing(cache: Path, monkeypatch) -> None:
    monkeypatch.setenv("QTOOLKIT_NO_CACHE", "1")
    with figure_style():
        formula_layout(FORMULA, 11.0)
    assert not cache.exists()


def test_a_folder_of_another_matplotlib_version_is_removed(cache: Path) -> None:
    stale = cache / "formulas-matplotlib-0.0.1"
    stale.mkdir(parents=True)
    (stale / "formula-old.json").write_bytes(b"never read again")
    with figure_style():
        formula_layout(FORMULA, 11.0)
    assert not stale.exists() and len(_entries(cache)) == 1

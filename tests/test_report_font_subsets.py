"""The figures' font subsets are computed once and read back from disk, giving the same PDF bytes;
a bad entry is discarded, with one warning, and recomputed (the style of
tests/test_report_formula_cache.py: in process, nothing in an entry is ever executed)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from matplotlib.backends import _backend_pdf_ps
from matplotlib.figure import Figure as MplFigure

from qtoolkit.core import cache_integrity
from qtoolkit.report import font_subsets
from qtoolkit.report.figure_pdf import figure_pdf, figure_style
from qtoolkit.report.font_subsets import MAGIC

#: A key this test's "installation" signs with (the real one is never read).
KEY = bytes(range(32))


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch) -> Path:
    """An empty cache folder of a fresh process: nothing remembered, nothing warned yet."""
    monkeypatch.setenv("QTOOLKIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("QTOOLKIT_NO_CACHE", raising=False)
    monkeypatch.setattr(font_subsets, "installation_key", lambda: KEY)
    monkeypatch.setattr(font_subsets, "_memory", {})
    monkeypatch.setattr(cache_integrity, "_warned", set())
    return tmp_path / "cache"


def _figure(label: str = "x₁ [rad], ẋ₃ [rad/s]") -> MplFigure:
    figure = MplFigure(figsize=(4, 2), layout="constrained")
    axes = figure.add_subplot()
    axes.plot([0, 1, 2], [0, 1, 4])
    axes.set_xlabel(label)
    axes.set_title(r"$\zeta = \sqrt{c_4}$")
    return figure


def _uncached_pdf(figure: MplFigure) -> bytes:
    """What matplotlib writes without the cache (the backend's own subsetting)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="pdf", metadata={"CreationDate": None})
    return buffer.getvalue()


def _entries(cache: Path) -> list[Path]:
    return sorted(cache.glob("font-subsets-*/subset-*.bin"))


def test_a_cached_subset_gives_the_pdf_bytes_of_a_fresh_subsetting(cache: Path, monkeypatch) -> None:
    original = _backend_pdf_ps.get_glyphs_subset
    with figure_style():
        fresh = _uncached_pdf(_figure())
        computed = figure_pdf(_figure())
        entries = _entries(cache)
        assert entries and all(entry.read_bytes().startswith(MAGIC) for entry in entries)
        monkeypatch.setattr(font_subsets, "_memory", {})  # a new process: from disk
        monkeypatch.setattr(font_subsets, "_computed", lambda *_arguments: pytest.fail("subset again"))
        from_disk = figure_pdf(_figure())
        from_memory = figure_pdf(_figure())
    assert fresh == computed == from_disk == from_memory
    assert _backend_pdf_ps.get_glyphs_subset is original  # the backend's own function is back


def test_other_glyphs_are_another_entry(cache: Path) -> None:
    with figure_style():
        figure_pdf(_figure())
        count = len(_entries(cache))
        other = figure_pdf(_figure("θ̈ [rad/s²] and ζ"))
    assert len(_entries(cache)) > count
    with figure_style():
        assert other == _uncached_pdf(_figure("θ̈ [rad/s²] and ζ"))


@pytest.mark.parametrize("damage", ["planted", "garbage", "another subset's",
                                    pytest.param("truncated", marks=pytest.mark.slow)])  # garbage's refusal, other bytes
def test_a_bad_entry_is_discarded_with_one_warning_and_recomputed(cache: Path, monkeypatch, capsys,
                                                                   damage: str) -> None:
    with figure_style():
        good = figure_pdf(_figure())
    entries = _entries(cache)
    victim, other = entries[0], entries[-1]
    data = victim.read_bytes()
    body = data[len(MAGIC) + cache_integrity.TAG_BYTES:]
    victim.write_bytes({
        "planted": cache_integrity.signed_entry(b"\0" * 32, MAGIC, victim.name, body),
        "garbage": b"not an entry at all",
        "truncated": data[: len(data) // 2],
        "another subset's": cache_integrity.signed_entry(KEY, MAGIC, victim.name,
                                                          other.read_bytes()[len(MAGIC) + cache_integrity.TAG_BYTES:]),
    }[damage])
    monkeypatch.setattr(font_subsets, "_memory", {})
    with figure_style():
        again = figure_pdf(_figure())
    assert again == good
    warnings = [line for line in capsys.readouterr().err.splitlines() if "font subset cache entry" in line]
    assert len(warnings) == 1 and victim.name in warnings[0]
    assert victim.read_bytes().startswith(MAGIC) and victim.read_bytes() != b"not an entry at all"


def test_no_cache_writes_nothing_and_an_older_version_folder_is_removed(cache: Path, monkeypatch) -> None:
    monkeypatch.setenv("QTOOLKIT_NO_CACHE", "1")
    with figure_style():
        uncached = figure_pdf(_figure())
    assert not cache.exists() or not _entries(cache)
    monkeypatch.delenv("QTOOLKIT_NO_CACHE")
    monkeypatch.setattr(font_subsets, "_memory", {})  # a new process
    older = cache / "font-subsets-matplotlib-0.0-fonttools-0.0"
    older.mkdir(parents=True)
    (older / "subset-old.bin").write_bytes(b"old")
    with figure_style():
        assert figure_pdf(_figure()) == uncached
    assert not older.exists() and _entries(cache)


def test_the_folder_keeps_the_most_recently_used_entries(cache: Path, monkeypatch) -> None:
    """Past the limit, a new entry deletes the least recently written or read (synthetic entries,
    their times set one second apart, so that the file system's clock resolution cannot tie them)."""
    import os

    monkeypatch.setattr(font_subsets, "MAX_ENTRIES", 3)
    identities = [{"font": "f.ttf", "face": 0, "sha256": "0" * 64, "glyphs": [index]} for index in range(5)]
    names = [f"subset-{index}.bin" for index in range(5)]
    for index in range(4):
        font_subsets._store(names[index], identities[index], bytes([index]) * 8, {index: 1})
        if index < 3:
            os.utime(_entries(cache)[0].parent / names[index], ns=(10**18 + index * 10**9,) * 2)
    folder = _entries(cache)[0].parent
    assert sorted(path.name for path in _entries(cache)) == names[1:4]  # the oldest, 0, went first
    os.utime(folder / names[3], ns=(10**18 + 3 * 10**9,) * 2)
    assert font_subsets._stored(names[1], identities[1]) == (bytes([1]) * 8, {1: 1})  # used now
    font_subsets._store(names[4], identities[4], bytes([4]) * 8, {4: 1})
    assert sorted(path.name for path in _entries(cache)) == [names[1], names[3], names[4]]  # 2 was the least used

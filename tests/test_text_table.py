"""Command-line tables (qtoolkit.core.text_table): aligned, fitted to the terminal, --wide."""

from __future__ import annotations

import pytest

from qtoolkit.core import text_table
from qtoolkit.core.text_table import MIN_COLUMN_WIDTH, format_table

HEADER = ("id", "verdict", "reason")
ROWS = [("eq6", "fails", "the printed f4 lacks the term " + "c4 g cos(x1 + x2) " * 6), ("eq7", "holds", "exact")]


def test_a_narrow_table_is_aligned_and_unwrapped_numbers_to_the_right() -> None:
    lines = format_table(("a", "bb"), [("x", "2"), ("333", "4.5e-3")], width=80).splitlines()
    assert lines == ["a    bb", "---  ------", "x         2", "333  4.5e-3"]


@pytest.mark.parametrize("width", [60, 80, 100])
def test_a_wide_table_is_wrapped_to_fit_and_keeps_every_word(width: int) -> None:
    text = format_table(HEADER, ROWS, width=width)
    assert max(len(line) for line in text.splitlines()) <= width
    assert len(text.splitlines()) > 4  # the reason wrapped onto more lines
    # Every word is still there, in order.
    assert [word for word in text.split() if not set(word) <= {"-"}] == \
        [word for word in format_table(HEADER, ROWS, width=None).split() if not set(word) <= {"-"}]


def test_wide_turns_wrapping_off() -> None:
    text_table.set_wrapping(False)
    try:
        assert text_table.table_width() is None
        assert len(format_table(HEADER, ROWS).splitlines()) == 4
    finally:
        text_table.set_wrapping(True)


def test_columns_are_never_narrower_than_the_minimum() -> None:
    text = format_table(("first column", "second column"), [("x" * 40, "y" * 40)], width=10)
    assert all(len(line) >= MIN_COLUMN_WIDTH for line in text.splitlines()[2:])


def test_a_row_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ValueError, match="2 cells, header has 3"):
        format_table(HEADER, [("a", "b")])

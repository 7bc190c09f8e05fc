"""Plain-text tables for the command line, fitted to the terminal.

One implementation for every command: columns aligned, and, when the table is wider than the
terminal, the widest columns' cells wrapped (at spaces where there are any) until it fits, each
row's continuation lines aligned under their columns. ``qtoolkit --wide …`` turns wrapping off
(:func:`set_wrapping`), for output meant for another program or a wide viewer.
"""

from __future__ import annotations

import shutil
import textwrap
from collections.abc import Sequence

__all__ = ["COLUMN_GAP", "MIN_COLUMN_WIDTH", "format_table", "set_wrapping", "table_width"]

#: Spaces between columns.
COLUMN_GAP = 2
#: Narrowest a wrapped column gets [characters]: a number such as "-1.234e-05" still fits whole.
MIN_COLUMN_WIDTH = 12
#: Width used when the output is not a terminal and COLUMNS is unset [characters]: a common
#: terminal width, so that a log file reads like the screen.
FALLBACK_WIDTH = 120

_wrapping = True


def set_wrapping(enabled: bool) -> None:
    """Wrap wide tables (the default) or print every cell on one line (``--wide``)."""
    global _wrapping
    _wrapping = bool(enabled)


def table_width() -> int | None:
    """The width tables are fitted to [characters], or None when wrapping is off."""
    if not _wrapping:
        return None
    return shutil.get_terminal_size((FALLBACK_WIDTH, 24)).columns


def format_table(header: Sequence[str], rows: Sequence[Sequence[object]], *, width: int | None = -1) -> str:
    """Aligned columns with a rule under the header; a column whose every cell is a number is
    right-aligned.

    ``width``: the most characters a line may take (default: :func:`table_width`; None: no limit).
    Columns are narrowed, widest first, down to :data:`MIN_COLUMN_WIDTH`, and their cells wrapped;
    a table that cannot fit even so is printed at the narrowest widths.
    """
    width = table_width() if width == -1 else width
    table = [[str(cell) for cell in header], *[[str(cell) for cell in row] for row in rows]]
    columns = len(table[0])
    for row in table:
        if len(row) != columns:
            raise ValueError(f"table row has {len(row)} cells, header has {columns}: {row}")
    widths = [max(max((len(line) for line in row[column].splitlines()), default=0) for row in table)
              for column in range(columns)]
    if width is not None:
        widths = _fit(widths, width - COLUMN_GAP * (columns - 1))
    numeric = [len(table) > 1 and all(_is_number(row[column]) for row in table[1:]) for column in range(columns)]
    lines: list[str] = []
    for index, row in enumerate(table):
        cells = [_wrap(text, column_width) for text, column_width in zip(row, widths)]
        for part in range(max(len(cell) for cell in cells)):
            lines.append((" " * COLUMN_GAP).join(
                (cell[part] if part < len(cell) else "").rjust(column_width) if right and index else
                (cell[part] if part < len(cell) else "").ljust(column_width)
                for cell, column_width, right in zip(cells, widths, numeric)).rstrip())
        if index == 0:
            lines.append((" " * COLUMN_GAP).join("-" * column_width for column_width in widths))
    return "\n".join(lines)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _fit(widths: list[int], available: int) -> list[int]:
    """Narrow the widest columns one character at a time until the sum fits ``available``."""
    widths = list(widths)
    while sum(widths) > available:
        widest = max(range(len(widths)), key=lambda column: widths[column])
        if widths[widest] <= MIN_COLUMN_WIDTH:
            break
        widths[widest] -= 1
    return widths


def _wrap(text: str, width: int) -> list[str]:
    lines: list[str] = []
    for paragraph in text.splitlines() or [""]:
        lines += textwrap.wrap(paragraph, width=width, break_on_hyphens=False) or [""]
    return lines

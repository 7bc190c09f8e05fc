"""Progress lines of the commands that take more than a few seconds: one line per stage on stderr.

Written whether or not stderr is a terminal (a log file shows where a long run is), and only for
runs expected to take longer than :data:`PROGRESS_AFTER`, so that quick runs print their result
alone. Each line carries the seconds since the command's first stage.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["PROGRESS_AFTER", "stage_printer"]

#: Expected wall time [s] above which a command prints its stages: below it, the result comes
#: before a reader would wonder.
PROGRESS_AFTER = 5.0


def stage_printer(expected_seconds: float) -> Callable[[str], None] | None:
    """A progress sink for a run expected to take ``expected_seconds``, or None for a quick one."""
    if not expected_seconds > PROGRESS_AFTER:
        return None
    started = time.perf_counter()

    def say(line: str) -> None:
        print(f"[{time.perf_counter() - started:6.1f} s] {line}", file=sys.stderr, flush=True)

    return say

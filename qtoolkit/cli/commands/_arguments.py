"""Argument types shared by the subcommands: each raises argparse errors with one clear line."""

from __future__ import annotations

import argparse
import math
import sys

__all__ = ["MAX_INTEGER_ARGUMENT", "float_list", "non_negative_int", "positive_float", "positive_int"]


#: Largest integer any count or seed argument accepts: far above every limit a command enforces
#: (the largest, --max-work, is ~1e10), and below 2^53, so that a work estimate in floating
#: point is exact and never overflows.
MAX_INTEGER_ARGUMENT = 10**15


def _integer_at_least(text: str, minimum: int, kind: str) -> int:
    stripped = text.strip().lstrip("+-")
    if len(stripped) > 30:  # parsed only when short: int() of a huge digit string is itself work
        raise argparse.ArgumentTypeError(f"expected a {kind} integer of at most {MAX_INTEGER_ARGUMENT:.0e}, got a "
                                         f"{len(stripped)}-character value")
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a {kind} integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected a {kind} integer, got {value}")
    if value > MAX_INTEGER_ARGUMENT:
        raise argparse.ArgumentTypeError(f"expected a {kind} integer of at most {MAX_INTEGER_ARGUMENT:.0e}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer ≥ 1."""
    return _integer_at_least(text, 1, "positive")


def non_negative_int(text: str) -> int:
    """An integer ≥ 0 (seeds)."""
    return _integer_at_least(text, 0, "non-negative")


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def float_list(count: int | None = None, *, name: str = "values"):
    """A comma-separated list of finite floats, of exactly ``count`` entries when given."""

    def parse(text: str) -> list[float]:
        parts = [part.strip() for part in text.split(",")]
        try:
            values = [float(part) for part in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}: expected comma-separated numbers, got {text!r}") from None
        if count is not None and len(values) != count:
            raise argparse.ArgumentTypeError(f"{name}: expected {count} comma-separated numbers, got {len(values)}")
        for position, (part, value) in enumerate(zip(parts, values), start=1):
            if not math.isfinite(value):
                overflow = math.isinf(value) and part.lower().lstrip("+-") not in ("inf", "infinity")
                beyond = f", beyond the largest float {sys.float_info.max:.4g}" if overflow else ""
                raise argparse.ArgumentTypeError(
                    f"{name}: every value must be finite, got {part} (entry {position} of {text!r}{beyond})")
        return values

    return parse

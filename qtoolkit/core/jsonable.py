"""The one JSON encoding of qtoolkit's results: non-finite numbers become ``null``.

JSON has no NaN or infinity (``json.dumps(..., allow_nan=False)`` refuses them, and every
command passes ``allow_nan=False``), so a value that is not finite — an undefined relative
error, a run that diverged — is written as ``null``, everywhere, whatever the command.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["finite_or_none", "json_ready"]


def finite_or_none(value: float | None) -> float | None:
    """``float(value)``, or None when it is None, NaN or ±∞."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def json_ready(value: object, *, other=None) -> object:
    """``value`` with every number made JSON-ready, recursively.

    Dictionaries (keys made strings), lists and tuples (as lists) and numpy arrays are walked;
    numpy scalars become Python ones and non-finite floats ``None``. Anything else is returned
    as it is, or, when ``other`` is given, as ``other(value)`` (for example a display string of a
    sympy expression).
    """
    if isinstance(value, dict):
        return {str(key): json_ready(item, other=other) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(item, other=other) for item in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist(), other=other)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    if value is None or isinstance(value, str) or other is None:
        return value
    return other(value)

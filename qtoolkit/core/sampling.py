"""Seeded sample states in the paper's convention: the one sampler the checks draw from.

A sample is ``count`` states x = (x1, x2, x3, x4) (:mod:`qtoolkit.core.conventions`, paper
convention): the two angles uniform on [−π, π) rad, then the two rates, normal with standard
deviation ``rate_scale`` rad/s or uniform on [−rate_scale, rate_scale) rad/s, drawn from
``numpy.random.default_rng(seed)`` in that order (angles as one (count, 2) block, then rates).
The generator is returned with the states so that a check can draw further quantities (inputs,
gains) from the same stream.

A sample is at most :data:`MAX_SAMPLES` states (a command may set a lower limit of its own and
pass it to :func:`check_sample_request`, as ``qtoolkit check`` does).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.errors import InputError

__all__ = ["MAX_SAMPLES", "RateDistribution", "check_sample_request", "duration_text", "sample_paper_states"]

RateDistribution = Literal["normal", "uniform"]

#: Largest sample [states] drawn by :func:`sample_paper_states`, the limit of ``qtoolkit crosscheck
#: --samples`` and ``qtoolkit equations --samples``: crosscheck takes 38 s and 0.34 GB for it,
#: equations 6 s and 0.19 GB, on this project's 2-core machine (1e7 states ran past two minutes at
#: 1.5–4.9 GB), while every statistic they report has long settled (the default is 200).
MAX_SAMPLES = 100_000


def duration_text(seconds: float) -> str:
    """A duration in the largest unit that keeps it readable: ``45 s``, ``12 min``, ``3.5 h``, ``4.2 days``,
    ``22 years`` (for refusals that say what a request would cost; the batch studies' budget uses it too)."""
    value, unit = seconds, "s"
    for name, size in (("years", 365.25 * 86400.0), ("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            value, unit = seconds / size, name
            break
    return f"{value:.0f} {unit}" if value >= 100 else f"{value:.2g} {unit}"


def check_sample_request(samples: object, seed: object, *, limit: int | None = None,
                         seconds_per_sample: float | None = None) -> None:
    """Refuse a sample count that is not a positive integer or a seed that is not a non-negative one,
    and, with ``limit``, a count above it (one line; with ``seconds_per_sample`` [s], the time it would take)."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"the number of samples must be a positive integer, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"the seed must be a non-negative integer, got {seed!r}")
    if limit is not None and samples > limit:
        cost = f" (about {duration_text(samples * seconds_per_sample)})" if seconds_per_sample is not None else ""
        raise InputError(f"--samples {samples}{cost} exceeds the limit of {limit} states")


def sample_paper_states(
    count: int, *, seed: int, rate_scale: float, rates: RateDistribution
) -> tuple[NDArray[np.float64], np.random.Generator]:
    """``count`` seeded paper states (count, 4) and the generator they were drawn from.

    Parameters
    ----------
    count : int
        Number of states.
    seed : int
        Seed of ``numpy.random.default_rng``.
    rate_scale : float
        Rate spread [rad/s]: the standard deviation (``rates="normal"``) or the half-width
        (``rates="uniform"``).
    rates : {"normal", "uniform"}
        Distribution of x3, x4.

    A count above :data:`MAX_SAMPLES` is an InputError (nothing is allocated).
    """
    if not isinstance(count, bool) and isinstance(count, (int, np.integer)) and count > MAX_SAMPLES:
        raise InputError(f"--samples {count} exceeds the limit of {MAX_SAMPLES} states")
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=(count, 2))
    if rates == "normal":
        velocities = rng.normal(0.0, rate_scale, size=(count, 2))
    elif rates == "uniform":
        velocities = rng.uniform(-rate_scale, rate_scale, size=(count, 2))
    else:
        raise ValueError(f"unknown rate distribution {rates!r}; expected 'normal' or 'uniform'")
    return np.concatenate([angles, velocities], axis=1), rng

"""Seeded sample states in the paper's convention: the one sampler the checks draw from.

A sample is ``count`` states x = (x1, x2, x3, x4) (:mod:`qtoolkit.core.conventions`, paper
convention): the two angles uniform on [−π, π) rad, then the two rates, normal with standard
deviation ``rate_scale`` rad/s or uniform on [−rate_scale, rate_scale) rad/s, drawn from
``numpy.random.default_rng(seed)`` in that order (angles as one (count, 2) block, then rates).
The generator is returned with the states so that a check can draw further quantities (inputs,
gains) from the same stream.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.errors import InputError

__all__ = ["RateDistribution", "check_sample_request", "sample_paper_states"]

RateDistribution = Literal["normal", "uniform"]

def check_sample_request(samples: object, seed: object) -> None:
    """Refuse a sample count that is not a positive integer or a seed that is not a non-negative one."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(f"the number of samples must be a positive integer, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"the seed must be a non-negative integer, got {seed!r}")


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
    """
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=(count, 2))
    if rates == "normal":
        velocities = rng.normal(0.0, rate_scale, size=(count, 2))
    elif rates == "uniform":
        velocities = rng.uniform(-rate_scale, rate_scale, size=(count, 2))
    else:
        raise ValueError(f"unknown rate distribution {rates!r}; expected 'normal' or 'uniform'")
    return np.concatenate([angles, velocities], axis=1), rng

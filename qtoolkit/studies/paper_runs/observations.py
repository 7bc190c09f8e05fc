"""Section IV's three observations as computed verdicts, each with the criterion it uses.

The paper observes, of its simulations, that 1) the runs come together before converging,
2) the rates are very large and 3) so are the torques. "Together", "very large" and "large" are
made precise here against physical scales of the acrobot (:func:`passive_rate_scale`,
:func:`static_torque_scale`), and judged on the runs of one angle treatment
(:class:`qtoolkit.studies.paper_runs.runs.PaperRun`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from itertools import combinations

import numpy as np

from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import OBSERVATIONS_AS_PRINTED
from qtoolkit.sim.metrics import UPRIGHT_BALL
from qtoolkit.sim.simulation import ClosedLoopRun

__all__ = [
    "LARGE_RATE_FACTOR", "LARGE_TORQUE_FACTOR", "TOGETHER_MIN_DISTANCE", "TOGETHER_MIN_SECONDS",
    "TOGETHER_RATIO", "ObservationVerdict", "judge_observations", "passive_rate_scale", "static_torque_scale"
]

#: Observation 1: two runs count as "together" when their distance (at the same time, or from
#: one to the other's path) is at most this fraction [dimensionless] of their distance from the
#: upright ...
TOGETHER_RATIO = 0.1
#: ... while every run is still at least this far from the upright [rad, rad/s; Euclidean, angles
#: wrapped] (10× the convergence ball) ...
TOGETHER_MIN_DISTANCE = 1.0
#: ... for at least this long [s].
TOGETHER_MIN_SECONDS = 1.0
#: Observation 2: rates count as "very large" above this multiple [dimensionless] of the passive scale.
LARGE_RATE_FACTOR = 3.0
#: Observation 3: torques count as "large" above this multiple [dimensionless] of the static scale g·c5.
LARGE_TORQUE_FACTOR = 10.0
#: States of one run compared at once with every state of the other's path: bounds the
#: (chunk × samples × 4) array of differences.
_PATH_CHUNK = 200


@dataclass(frozen=True)
class ObservationVerdict:
    """A Section IV observation as printed, the criterion used, the verdict and its numbers."""

    key: str
    printed: str
    criterion: str
    holds: bool
    detail: str
    values: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def passive_rate_scale(params: AcrobotParams) -> float:
    """√(2ΔV/M11(0)) [rad/s]: the shoulder rate of the straight arm falling from upright to hanging.

    ΔV = 2g(c4 + c5) is the potential drop from upright to hanging, M11(0) = c1 + c2 + 2c3.
    """
    constants = params.lumped_constants()
    drop = 2.0 * params.g * (constants.c4 + constants.c5)
    return math.sqrt(2.0 * drop / (constants.c1 + constants.c2 + 2.0 * constants.c3))


def static_torque_scale(params: AcrobotParams) -> float:
    """g·c5 [N·m]: the elbow torque that holds link 2 horizontal."""
    return params.g * params.lumped_constants().c5


def _pair_closeness(a: ClosedLoopRun, b: ClosedLoopRun, labels: tuple[str, str]) -> dict:
    """How close two runs come while away from the upright, at the same time and along the path.

    Same time: r(t) = ‖x_a(t) − x_b(t)‖ / min(‖x_a(t)‖, ‖x_b(t)‖). Along the path (time shifts
    allowed): p(t) = min_s ‖x_a(t) − x_b(s)‖ / ‖x_a(t)‖. Angles are compared modulo 2π, and only
    times at which the run(s) are at least :data:`TOGETHER_MIN_DISTANCE` from the upright count.
    """
    count = min(len(a.t), len(b.t))
    xa, xb, times = np.asarray(a.x[:count]), np.asarray(b.x[:count]), np.asarray(a.t[:count])
    norm_a = np.linalg.norm(wrap_paper_angles(xa), axis=1)
    norm_b = np.linalg.norm(wrap_paper_angles(xb), axis=1)
    nearer = np.minimum(norm_a, norm_b)
    far = nearer >= TOGETHER_MIN_DISTANCE
    same_time = np.full(count, np.inf)
    same_time[far] = np.linalg.norm(wrap_paper_angles(xa[far] - xb[far]), axis=1) / nearer[far]
    together = same_time <= TOGETHER_RATIO
    period = float(np.median(np.diff(times))) if count > 1 else 0.0
    path = np.full(count, np.inf)
    far_a = np.flatnonzero(norm_a >= TOGETHER_MIN_DISTANCE)
    other = np.asarray(b.x)
    for chunk in np.array_split(far_a, max(1, len(far_a) // _PATH_CHUNK)):
        if len(chunk):
            distances = np.linalg.norm(wrap_paper_angles(xa[chunk][:, None, :] - other[None, :, :]), axis=2)
            path[chunk] = distances.min(axis=1) / norm_a[chunk]
    on_path = path <= TOGETHER_RATIO
    return {
        "runs": list(labels),
        "same_time_together": bool(together.any()),
        "same_time_first": float(times[np.argmax(together)]) if together.any() else None,
        "same_time_seconds": float(together.sum() * period),
        "same_time_smallest_ratio": float(same_time[far].min()) if far.any() else None,
        "path_together_seconds": float(on_path.sum() * period),
        "path_first": float(times[np.argmax(on_path)]) if on_path.any() else None,
        "path_smallest_ratio": float(path[np.isfinite(path)].min()) if np.isfinite(path).any() else None,
    }


def judge_observations(runs: list, params: AcrobotParams) -> tuple[ObservationVerdict, ...]:
    """Observations 1)–3) of Section IV as computed verdicts for one treatment's runs.

    1) "come together before converging": for every pair of runs, the time spent, while away
    from the upright, within :data:`TOGETHER_RATIO` of the other run's *path* (time shifts
    allowed: once the errors vanish the motion no longer depends on the initial state, which is
    the paper's explanation); it holds when every pair spends at least
    :data:`TOGETHER_MIN_SECONDS` so. Closeness at the same instant is reported alongside.
    2) and 3) compare peaks with the physical scales of :func:`passive_rate_scale` and
    :func:`static_torque_scale`.
    """
    if not runs:
        return ()
    pairs = [_pair_closeness(a.run, b.run, (a.label, b.label)) for a, b in combinations(runs, 2)]
    holds = all(pair["path_together_seconds"] >= TOGETHER_MIN_SECONDS for pair in pairs)
    converged_times = [run.summary.time_to_upright for run in runs if run.summary.converged]

    def describe(pair: dict) -> str:
        same = (
            f"together at the same time from t = {pair['same_time_first']:.2f} s for {pair['same_time_seconds']:.1f} s"
            if pair["same_time_together"]
            else f"never together at the same time (smallest ratio {pair['same_time_smallest_ratio']:.3g})"
        )
        return (
            f"{pair['runs'][0]} / {pair['runs'][1]}: on each other's path for {pair['path_together_seconds']:.1f} s "
            f"(closest ratio {pair['path_smallest_ratio']:.2g}); {same}"
        )

    observation_1 = ObservationVerdict(
        key="observation_1", printed=OBSERVATIONS_AS_PRINTED["observation_1"],
        criterion=(
            f"two runs are together when one is within {TOGETHER_RATIO:g} × its distance from the upright of the "
            f"other's path (angles mod 2π, time shifts allowed), while at least {TOGETHER_MIN_DISTANCE:g} from the "
            f"upright; the observation holds if every pair is together for at least {TOGETHER_MIN_SECONDS:g} s"
        ),
        holds=holds,
        detail="; ".join(describe(pair) for pair in pairs)
        + (f"; runs enter the {UPRIGHT_BALL:g} ball for good at t = {', '.join(f'{v:.2f}' for v in converged_times)} s"
           if converged_times else ""),
        values={"pairs": pairs, "times_to_upright": converged_times},
    )
    scale = passive_rate_scale(params)
    peaks = [(run.summary.peak_abs_x3, run.summary.peak_abs_x4) for run in runs]
    observation_2 = ObservationVerdict(
        key="observation_2", printed=OBSERVATIONS_AS_PRINTED["observation_2"],
        criterion=(
            f"'very large' = peak |x3| and |x4| above {LARGE_RATE_FACTOR:g} × the passive scale "
            f"√(2ΔV/M11(0)) = {scale:.3g} rad/s (the rate of the straight arm falling from upright) in every run"
        ),
        holds=all(min(pair) > LARGE_RATE_FACTOR * scale for pair in peaks),
        detail="; ".join(f"{run.label}: |x3| ≤ {a:.3g}, |x4| ≤ {b:.3g} rad/s" for run, (a, b) in zip(runs, peaks)),
        values={"passive_rate_scale": scale, "peaks": [list(pair) for pair in peaks]},
    )
    torque_scale = static_torque_scale(params)
    torque_peaks = [run.summary.peak_abs_u for run in runs]
    observation_3 = ObservationVerdict(
        key="observation_3", printed=OBSERVATIONS_AS_PRINTED["observation_3"],
        criterion=(
            f"'large torques' = peak |u| above {LARGE_TORQUE_FACTOR:g} × g·c5 = {torque_scale:.3g} N·m "
            f"(the elbow torque holding link 2 horizontal) in every run"
        ),
        holds=all(peak > LARGE_TORQUE_FACTOR * torque_scale for peak in torque_peaks),
        detail="; ".join(f"{run.label}: |u| ≤ {peak:.4g} N·m ({peak / torque_scale:.3g} × g·c5)" for run, peak in zip(runs, torque_peaks)),
        values={"static_torque_scale": torque_scale, "peaks": torque_peaks},
    )
    return observation_1, observation_2, observation_3

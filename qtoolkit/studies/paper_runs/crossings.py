"""Wrap crossings of a run: where x1 or x2 passes an odd multiple of π, and the jump of u there.

The ``wrapped`` law sees the angles in (−π, π], so it is discontinuous where an angle crosses
an odd multiple of π; the ``unwrapped`` law is continuous there. :func:`locate_wrap_crossings`
finds every crossing of a logged run, refines its time and state by event detection, and
evaluates the law's one-sided limits.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.quotient import QuotientControllerSpec
from qtoolkit.core.params import AcrobotParams
from qtoolkit.sim.metrics import wrap_sheet_index
from qtoolkit.sim.reference import scalar_xdot
from qtoolkit.sim.simulation import ClosedLoopRun

__all__ = ["CROSSING_TOLERANCE", "LIMIT_OFFSET", "SWITCHING_JUMP", "WrapCrossing", "locate_wrap_crossings"]

#: Offset [rad] from the crossing angle at which the law's one-sided limits are evaluated: the
#: law's slope in an angle is at most ~1e5 N·m/rad on these runs, so the limits are good to ~1e-4 N·m.
LIMIT_OFFSET = 1e-9
#: rtol and atol of the event-detecting re-integration [dimensionless, rad or rad/s]: tighter
#: than the runs' own, since it only has to cover one log interval.
CROSSING_TOLERANCE = 1e-12
#: A largest jump of the *wrapped* law at its crossings above this [N·m] qualifies the "no
#: switching" claim. Those jumps are of order 100 N·m; the continuous unwrapped law, to which
#: the threshold is not applied, shows one-sided differences up to ~1e-4 N·m at LIMIT_OFFSET.
SWITCHING_JUMP = 1e-6


@dataclass(frozen=True)
class WrapCrossing:
    """One passage of x1 or x2 through an odd multiple of π, located by event detection.

    ``u_before``/``u_after`` are the law's one-sided limits at the crossing state in the direction
    of motion (angle at level ∓ :data:`LIMIT_OFFSET`); ``jump = u_after − u_before`` [N·m].
    """

    time: float
    angle: str
    level: float
    direction: int
    state: NDArray[np.float64]
    u_before: float
    u_after: float

    @property
    def jump(self) -> float:
        return self.u_after - self.u_before

    def as_dict(self) -> dict:
        return {**asdict(self), "state": [float(v) for v in self.state], "jump": self.jump}


def locate_wrap_crossings(
    run: ClosedLoopRun, *, params: AcrobotParams, controller: QuotientControllerSpec
) -> tuple[WrapCrossing, ...]:
    """Every crossing of an odd multiple of π by x1 or x2, refined by event detection.

    Between the two logged samples that bracket a crossing, the closed loop is integrated again
    from the earlier sample (scipy DOP853, rtol = atol = :data:`CROSSING_TOLERANCE`) with a
    terminal event at the crossing level, which gives the crossing time and state to
    integration accuracy.
    """
    x = np.asarray(run.x, dtype=float)
    t = np.asarray(run.t, dtype=float)
    if len(t) < 2:
        return ()
    sheets = wrap_sheet_index(x[:, :2])
    law = controller.law
    crossings = []
    for index in np.flatnonzero(np.any(np.diff(sheets, axis=0) != 0, axis=1)):
        for angle_index in (0, 1):
            start, end = sheets[index, angle_index], sheets[index + 1, angle_index]
            if start == end:
                continue
            direction = 1 if end > start else -1
            for sheet in range(start, end, direction):
                level = (2 * sheet + direction) * math.pi
                time_at, state = _refine_crossing(t[index], t[index + 1], x[index], angle_index, level,
                                                  params, controller, run.torque_limit)
                before, after = state.copy(), state.copy()
                before[angle_index] = level - direction * LIMIT_OFFSET
                after[angle_index] = level + direction * LIMIT_OFFSET
                crossings.append(WrapCrossing(
                    time=time_at, angle=f"x{angle_index + 1}", level=level, direction=direction, state=state,
                    u_before=float(law.torque(before)), u_after=float(law.torque(after)),
                ))
    return tuple(sorted(crossings, key=lambda crossing: crossing.time))


def _refine_crossing(t0, t1, x0, angle_index, level, params, controller, torque_limit):
    from scipy.integrate import solve_ivp

    xdot = scalar_xdot(params)
    law = controller.scalar_torque_paper

    def rhs(_time, x):
        u = law(x[0], x[1], x[2], x[3])
        if torque_limit is not None:
            u = min(max(u, -torque_limit), torque_limit)
        return xdot(x[0], x[1], x[2], x[3], u)

    def reached(_time, x):
        return x[angle_index] - level

    reached.terminal = True
    # Extend past t1 by a sample: the bracketing comes from a slightly different integration.
    solution = solve_ivp(rhs, (t0, t1 + (t1 - t0)), x0, method="DOP853", rtol=CROSSING_TOLERANCE,
                         atol=CROSSING_TOLERANCE, events=reached)
    if solution.t_events[0].size == 0:
        # Not found (the Drake and scipy paths differ at the 1e-6 level); keep the interpolation.
        fraction = (level - x0[angle_index]) / (solution.y[angle_index, -1] - x0[angle_index])
        state = x0 + fraction * (solution.y[:, -1] - x0)
        return float(t0 + fraction * (solution.t[-1] - t0)), state
    return float(solution.t_events[0][0]), solution.y_events[0][0].copy()

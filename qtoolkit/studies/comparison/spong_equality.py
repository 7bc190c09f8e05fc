"""The re-implemented Spong controller equals Drake's ``AcrobotSpongController`` on Drake's defaults.

:func:`spong_equality_study` evaluates both laws on seeded Drake states (through Drake's output
port for Drake's) and runs both closed loops from Drake's own test state, in Drake diagrams with
the default plant and the same integrator. This is what licenses using the re-implementation,
designed on other parameters, as "Drake's Spong controller" on the paper's acrobot.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.spong import DrakeSpongControllerSpec, SpongControllerSpec
from qtoolkit.core.conventions import drake_theta_to_paper, paper_to_drake_theta
from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.registry import named_plant
from qtoolkit.sim.simulation import simulate_closed_loop
from qtoolkit.studies.comparison.plan import COMPARISON_ACCURACY, COMPARISON_INTEGRATOR, DRAKE_TEST_STATES_THETA

__all__ = [
    "EQUALITY_HORIZON", "EQUALITY_SEED", "EQUALITY_STATES", "LAW_RELATIVE_TOLERANCE", "TRAJECTORY_TOLERANCE",
    "SpongEquality", "equality_sample_states_theta", "spong_equality_study"
]

#: Default seed of the compared states; fixed so that the study repeats exactly (any seed would
#: do: the equality must hold everywhere).
EQUALITY_SEED = 20240607
#: Default number of compared states: enough that each branch (balancing, swing-up, saturated)
#: is hit hundreds of times.
EQUALITY_STATES = 4000
#: Horizon of the closed-loop comparison [s]: the horizon of Drake's run_swing_up test.
EQUALITY_HORIZON = 10.0
#: Largest |u_mine − u_drake| / (1 + |u_p| + |u_e|) for the laws to count as equal: the two
#: evaluate the same formulas in a different order (sympy's common subexpressions vs Drake's
#: C++), so they differ by the rounding of the swing-up terms, which can be ~1e3 N·m and cancel to
#: |u| ≤ 20 N·m; observed 1.3e-14, while a wrong term (a sign, a missing damping) is O(1).
LAW_RELATIVE_TOLERANCE = 1e-13
#: Largest ‖x_mine(t) − x_drake(t)‖₂ [rad, rad/s] over the closed-loop comparison: the laws' rounding
#: differences steer the error-controlled integrator (accuracy 1e-9) to other steps, so the paths
#: differ at its accuracy, amplified by the swing-up's growth over the horizon; observed 1.1e-8.
TRAJECTORY_TOLERANCE = 1e-7
#: Half-widths of the uniform box of the "global" half of the states, in Drake's θ [rad, rad,
#: rad/s, rad/s]: angles over three turns either way (so that the wrapping is exercised), rates
#: beyond those of a swing-up.
_GLOBAL_HALF_WIDTHS = np.array([3 * np.pi, 3 * np.pi, 10.0, 10.0])
#: Standard deviations of the "near upright" half [rad, rad, rad/s, rad/s]: around the balancing
#: switch, where the LQR branch and the swing-up branch meet.
_NEAR_UPRIGHT_SPREAD = np.array([0.1, 0.1, 0.2, 0.2])


@dataclass(frozen=True)
class SpongEquality:
    """The re-implemented Spong law against Drake's ``AcrobotSpongController`` on Drake's defaults.

    Attributes
    ----------
    states : int
        How many seeded Drake states were compared (see :func:`equality_sample_states_theta`).
    seed : int
    max_abs_du : float
        max |u_mine − u_drake| over the states [N·m].
    max_relative_du : float
        max |Δu| / (1 + |u_p| + |u_e|): the difference relative to the size of the swing-up
        terms, whose cancellation sets the rounding error.
    branch_counts : dict
        How many states fell in each branch (balancing, swing-up, saturated).
    trajectory_theta0 : (4,)
        Drake θ of the closed-loop comparison (Drake's run_swing_up test state).
    horizon : float [s]
    max_trajectory_deviation : float
        max over the log of ‖x_mine(t) − x_drake(t)‖₂, both in Drake diagrams with the default
        plant and the same integrator.
    final_deviation : float
        ‖x_mine(T) − x_drake(T)‖₂.
    integrator : str
    """

    states: int
    seed: int
    max_abs_du: float
    max_relative_du: float
    branch_counts: dict[str, int]
    trajectory_theta0: NDArray[np.float64]
    horizon: float
    max_trajectory_deviation: float
    final_deviation: float
    integrator: str

    @property
    def holds(self) -> bool:
        """Equal laws (:data:`LAW_RELATIVE_TOLERANCE`) and the same path (:data:`TRAJECTORY_TOLERANCE`)."""
        return bool(self.max_relative_du <= LAW_RELATIVE_TOLERANCE
                    and self.max_trajectory_deviation <= TRAJECTORY_TOLERANCE)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {**asdict(self), "trajectory_theta0": [float(value) for value in self.trajectory_theta0]}


def equality_sample_states_theta(count: int, seed: int) -> NDArray[np.float64]:
    """Seeded Drake states θ for the equality check, shape (count, 4).

    The first half uniform on the box ±:data:`_GLOBAL_HALF_WIDTHS`, the rest normal about the
    upright with standard deviations :data:`_NEAR_UPRIGHT_SPREAD`, drawn in that order from
    ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    wide = count // 2
    global_states = rng.uniform(-_GLOBAL_HALF_WIDTHS, _GLOBAL_HALF_WIDTHS, (wide, 4))
    upright = paper_to_drake_theta(np.zeros(4))
    near = upright + rng.normal(0.0, 1.0, (count - wide, 4)) * _NEAR_UPRIGHT_SPREAD
    return np.vstack([global_states, near])


def spong_equality_study(*, states: int = EQUALITY_STATES, seed: int = EQUALITY_SEED,
                         horizon: float = EQUALITY_HORIZON) -> SpongEquality:
    """Compare :class:`qtoolkit.control.spong.SpongControllerSpec` (on Drake's defaults) with Drake's controller.

    The law on ``states`` seeded states, through Drake's output port; then the closed loop from
    Drake's run_swing_up test state for ``horizon`` seconds.
    """
    mine = SpongControllerSpec(AcrobotParams.drake_default())
    drake = DrakeSpongControllerSpec()
    theta = equality_sample_states_theta(states, seed)
    difference = np.abs(mine.torque_theta(theta) - drake.torque_theta(theta))
    partial_feedback_linearisation, energy_pumping = mine.law.swing_up_terms_theta(theta)
    scale = 1.0 + np.abs(partial_feedback_linearisation) + np.abs(energy_pumping)
    balancing = mine.law.balancing_theta(theta)
    saturated = np.abs(mine.torque_theta(theta)) >= mine.controller_parameters.torque_bound
    counts = {"balancing": int(np.sum(balancing)), "swing_up": int(np.sum(~balancing)),
              "saturated": int(np.sum(saturated))}
    theta0 = np.array(DRAKE_TEST_STATES_THETA["Drake run_swing_up test"], dtype=float)
    plant = named_plant("drake")
    runs = [
        simulate_closed_loop(plant=plant, controller=spec, x0_paper=drake_theta_to_paper(theta0), duration=horizon,
                             integrator=COMPARISON_INTEGRATOR, accuracy=COMPARISON_ACCURACY)
        for spec in (mine, drake)
    ]
    count = min(len(runs[0].t), len(runs[1].t))
    deviation = np.linalg.norm(runs[0].x[:count] - runs[1].x[:count], axis=1)
    return SpongEquality(
        states=int(len(theta)), seed=seed, max_abs_du=float(np.max(difference)),
        max_relative_du=float(np.max(difference / scale)), branch_counts=counts, trajectory_theta0=theta0,
        horizon=float(horizon), max_trajectory_deviation=float(np.max(deviation)),
        final_deviation=float(deviation[-1]), integrator=runs[0].integrator,
    )

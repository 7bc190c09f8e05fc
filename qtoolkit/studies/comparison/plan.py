"""What the comparison compares: plants, initial states, controllers, horizon and integrator.

Plants (:func:`qtoolkit.robots.registry.named_plant`): the paper's Table I acrobot, Drake's default
acrobot with its damping (b1 = b2 = 0.1 N·m·s/rad) and without. Initial states, in the paper's
x: the three of Section IV (:data:`qtoolkit.paper.section4.INITIAL_STATES_AS_PRINTED`) and
Drake's own (:data:`DRAKE_TEST_STATES_THETA`, converted from θ by
:func:`qtoolkit.core.conventions.drake_theta_to_paper`). Controllers: the quotient law with the
paper's gains in both angle treatments and behind torque limits, the re-implemented Spong
controller (with Drake's gains, and tuned for Table I by
:mod:`qtoolkit.studies.comparison.tuned_spong`) and Drake's own (:mod:`qtoolkit.control.registry`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.conventions import drake_theta_to_paper
from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED
from qtoolkit.sim.simulation import DEFAULT_ACCURACY, DEFAULT_MAX_STEP

__all__ = [
    "COMPARISON_ACCURACY", "COMPARISON_INTEGRATOR", "COMPARISON_MAX_STEP", "COMPARISON_PLANTS",
    "DEFAULT_DURATION", "DRAKE_TEST_STATES_SOURCE", "DRAKE_TEST_STATES_THETA", "LIMITED_PLANTS",
    "QUOTIENT_TORQUE_LIMITS", "comparison_initial_states", "default_controllers"
]

#: Drake's own initial states for its Spong example, in Drake's θ, with where they are written.
DRAKE_TEST_STATES_THETA: dict[str, tuple[float, float, float, float]] = {
    # examples/acrobot/run_swing_up.cc, a test (add_test_rule) that asserts the upright after 10 s.
    "Drake run_swing_up test": (0.1, -0.1, 0.0, 0.02),
    # examples/acrobot/test/example_scenario.yaml, the scenario of spong_sim.py's tests.
    "Drake spong_sim example": (1.2, 0.0, 0.0, 0.0),
}
#: Where :data:`DRAKE_TEST_STATES_THETA` were read.
DRAKE_TEST_STATES_SOURCE = "Drake v1.51.1, examples/acrobot/run_swing_up.cc and test/example_scenario.yaml"
COMPARISON_PLANTS: tuple[str, ...] = ("table1", "drake", "drake_undamped")
#: Torque limits [N·m] under which the (unwrapped) quotient controller is also run.
QUOTIENT_TORQUE_LIMITS: tuple[float, ...] = (20.0, 100.0, 1000.0)
#: Plants on which the torque-limited quotient runs are made by default: the paper's. A limited
#: run that does not swing up keeps the arm saturated and whirling (up to ~150 rad/s) for the
#: whole horizon, the slowest kind of run to integrate (and to check with solve_ivp), so the
#: other plants are left to ``limited_plants=`` / ``qtoolkit compare --limited-plants``.
LIMITED_PLANTS: tuple[str, ...] = ("table1",)
#: Horizon [s]: the paper's 30 s (Figs. 2 and 3). Drake's Spong test needs 10 s from near hanging;
#: 30 s leaves room for slower swing-ups on the heavier Table I arm.
DEFAULT_DURATION = 30.0
#: The comparison's Drake integrator: at the same requested accuracy, runge_kutta5 takes far
#: fewer steps than runge_kutta3 on these runs; every run is cross-validated against solve_ivp.
COMPARISON_INTEGRATOR = "runge_kutta5"
#: Its requested accuracy [dimensionless, per step] and largest step [s]: the closed-loop
#: simulator's defaults.
COMPARISON_ACCURACY = DEFAULT_ACCURACY
COMPARISON_MAX_STEP = DEFAULT_MAX_STEP


def default_controllers(*, torque_limits: Sequence[float] = QUOTIENT_TORQUE_LIMITS,
                        tuned: ControllerChoice | None = None) -> tuple[ControllerChoice, ...]:
    """The comparison's controllers: quotient (unwrapped, wrapped, limited), spong, the ``tuned``
    Spong choice if given (:func:`qtoolkit.studies.comparison.tuned_spong.tuned_spong_choice`), Drake's spong."""
    choices = [ControllerChoice.quotient("unwrapped"), ControllerChoice.quotient("wrapped")]
    choices += [ControllerChoice.quotient("unwrapped", torque_limit=float(limit)) for limit in torque_limits]
    choices += [ControllerChoice.spong(), *([] if tuned is None else [tuned]), ControllerChoice.drake_spong()]
    return tuple(choices)


def comparison_initial_states() -> dict[str, NDArray[np.float64]]:
    """Name → initial paper state: the paper's three, then Drake's (converted from θ)."""
    paper = {name: np.asarray(x, dtype=float) for name, x in INITIAL_STATES_AS_PRINTED.items()}
    return paper | {name: drake_theta_to_paper(theta) for name, theta in DRAKE_TEST_STATES_THETA.items()}

"""A run's peaks and effort are over every integrator step, not over the 10 ms log.

From hanging, the quotient law (k = (10, 1, 1, 1), Table I, unwrapped) has a torque spike near
t ≈ 1.09 s that lasts about 12 ms: a 10 ms log misses most of it. The Drake run's figures are
compared with an independent fine-step integration of the same closed loop — the batch
simulator's RK4 at h = 0.1 ms, whose peaks are taken at every step and whose ∫u² is a Riemann sum
over 15 000 steps — and the log's own figures are shown to miss the spike by far more.
"""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.registry import plant_from_params
from qtoolkit.sim.metrics import summarize_run
from qtoolkit.sim.simulation import simulate_closed_loop
from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, simulate

HANGING = (np.pi, 0.0, 0.0, 0.0)
#: Through the spike and a little after it [s].
DURATION = 1.5
#: The fine reference's RK4 step [s]: a hundredth of the spike's width.
FINE_STEP = 1e-4
#: Relative agreement of the Drake run's figures with the fine reference [-]: both resolve the
#: spike; the peaks are maxima over different grids of times (RK3's adaptive steps, RK4's 0.1 ms),
#: so they differ by the curvature at the peak times the grid spacing squared. Measured: 2.6e-6
#: (|u|), 7.6e-5 (|x3|), 1.0e-4 (|x4|), 9.5e-8 (∫u²); this allows 3× the largest.
AGREEMENT = 3e-4
#: The 10 ms log misses the spike by more than this [-] (the issue measured 3.37e4 against 3.61e4).
LOG_MISSES_BY = 0.02


@pytest.fixture(scope="module")
def runs():
    params = AcrobotParams.table1()
    choice = ControllerChoice.quotient("unwrapped")
    drake = simulate_closed_loop(plant=plant_from_params(params, name="table1"), controller=make_controller(choice, params),
                                 x0_paper=HANGING, duration=DURATION)
    fine = simulate(choice_problem(choice, design=params, initial_states=np.array([HANGING]),
                                   settings=IntegrationSettings(step=FINE_STEP, duration=DURATION, settle_ball=0.0,
                                                                hold=0.0)), threads=1)
    return drake, fine


def test_peaks_and_effort_are_over_every_step(runs):
    drake, fine = runs
    summary = summarize_run(drake)
    for name, reference in (("peak_abs_u", fine.peak_torque[0]), ("peak_abs_x3", fine.peak_x3[0]),
                            ("peak_abs_x4", fine.peak_x4[0]), ("integral_u_squared", fine.torque_squared_integral[0])):
        assert getattr(summary, name) == pytest.approx(reference, rel=AGREEMENT), name


def test_the_log_alone_misses_the_spike(runs):
    drake, fine = runs
    logged = float(np.max(np.abs(drake.u)))
    assert logged < (1 - LOG_MISSES_BY) * fine.peak_torque[0], "the scenario has a spike shorter than the log period"
    assert drake.extras["step_figures"]["steps"] > len(drake.t), "more steps than samples"

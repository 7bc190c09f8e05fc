"""The batch simulator: same outcomes as independent integrators, a justified step, honest failures."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import QuotientLaw
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED
from qtoolkit.studies.batch.doa import StateSlice, doa_map, step_halving_study
from qtoolkit.studies.batch.simulator import (
    STATUS_DIVERGED,
    STATUS_NON_FINITE,
    IntegrationSettings,
    make_problem,
    plant_parameter_row,
    quotient_controller_parameters,
    simulate,
)
from qtoolkit.studies.batch.study import DEFAULT_STEP

TABLE1 = AcrobotParams.table1()
GAINS = (10.0, 1.0, 1.0, 1.0)


def _problem(family, states, settings, **options):
    return make_problem(family=family, initial_states=states, plant_parameters=plant_parameter_row(TABLE1),
                        controller_parameters=quotient_controller_parameters(TABLE1, GAINS), settings=settings,
                        **options)


def _reference_states():
    """The paper's three (in the unwrapped treatment one ends at a spurious equilibrium) and one more."""
    return [*INITIAL_STATES_AS_PRINTED.values(), (-0.575, -2.857, 0.0, 0.0)]


@pytest.mark.parametrize("angles", ["unwrapped", "wrapped"])
def test_same_outcome_as_the_reference_integration(angles):
    """Verdict, end state and time to upright against scipy's DOP853 (rtol 1e-10) on the derived model."""
    from qtoolkit.control.quotient import QuotientControllerSpec
    from qtoolkit.sim.metrics import summarize_run
    from qtoolkit.sim.reference import integrate_reference

    states = np.array(_reference_states())
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=30.0, settle_ball=0.0)
    result = simulate(_problem(f"quotient_{angles}", states, settings))
    controller = QuotientControllerSpec(TABLE1, GAINS, angles=angles)
    for index, x0 in enumerate(states):
        run = integrate_reference(params=TABLE1, controller=controller, x0_paper=x0, duration=30.0)
        summary = summarize_run(run, ball=settings.ball, hold=settings.hold)
        assert result.converged[index] == summary.converged, x0
        # Both runs end settled (upright or at a spurious equilibrium): measured ≤ 1.3e-8 apart.
        np.testing.assert_allclose(result.final_states[index], run.x[-1], rtol=0, atol=1e-6)
        if summary.converged:
            # The norm crosses the ball's radius slowly (about 0.06 per second from hanging), so the
            # ~1e-3 path difference of RK4 at 2 ms during the swing moves the entry by a few
            # hundredths of a second (measured 0.028 s); the reference is also logged every 0.01 s.
            assert abs(result.time_to_upright[index] - summary.time_to_upright) <= 0.1


@pytest.mark.slow
@pytest.mark.parametrize("angles, x0", [("unwrapped", (0.6, -0.4, 0.0, 0.0)), ("wrapped", (-0.575, -2.857, 0.0, 0.0))])
def test_same_outcome_as_the_drake_diagram(angles, x0):
    """Against the Drake diagram (runge_kutta3, accuracy 1e-9), 15 s from a state that settles by then."""
    from qtoolkit.control.quotient import QuotientControllerSpec
    from qtoolkit.robots.registry import plant_from_params
    from qtoolkit.sim.metrics import summarize_run
    from qtoolkit.sim.simulation import simulate_closed_loop

    x0 = np.array(x0)
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=15.0, settle_ball=0.0)
    result = simulate(_problem(f"quotient_{angles}", x0, settings))
    run = simulate_closed_loop(plant=plant_from_params(TABLE1, name="table1"),
                               controller=QuotientControllerSpec(TABLE1, GAINS, angles=angles), x0_paper=x0,
                               duration=15.0)
    summary = summarize_run(run, ball=settings.ball, hold=settings.hold)
    assert summary.converged and result.converged[0]
    # Mid-swing the two integrators are ~1e-3 apart; the settling closed loop contracts that.
    np.testing.assert_allclose(result.final_states[0], run.x[-1], rtol=0, atol=1e-5)


@pytest.mark.parametrize("angles", ["unwrapped", "wrapped"])
def test_halving_the_step_changes_fewer_than_one_percent_of_verdicts(angles):
    halving = step_halving_study(controller=ControllerChoice.quotient(angles), state_slice=StateSlice.angles(12),
                                 settings=IntegrationSettings(step=DEFAULT_STEP, duration=30.0))
    assert halving.runs == 144
    assert halving.changed_fraction < 0.01
    assert not halving.chaotic


def test_early_convergence_stops_do_not_change_verdicts():
    state_slice = StateSlice.angles(8)
    early = doa_map(controller=ControllerChoice.quotient("unwrapped"), state_slice=state_slice,
                    settings=IntegrationSettings(step=DEFAULT_STEP, duration=30.0, settle_ball=1e-3),
                    find_equilibria=False)
    full = doa_map(controller=ControllerChoice.quotient("unwrapped"), state_slice=state_slice,
                   settings=IntegrationSettings(step=DEFAULT_STEP, duration=30.0, settle_ball=0.0),
                   find_equilibria=False)
    np.testing.assert_array_equal(early.result.converged, full.result.converged)
    np.testing.assert_array_equal(early.result.time_to_upright, full.result.time_to_upright)
    assert early.result.state_steps < full.result.state_steps  # the stops happened


def test_spurious_equilibria_attract_and_are_classified_by_the_shared_classifier():
    from qtoolkit.model.stability import STABILITY_CLASSES

    result = doa_map(controller=ControllerChoice.quotient("unwrapped"), state_slice=StateSlice.angles(12),
                     settings=IntegrationSettings(step=DEFAULT_STEP, duration=30.0))
    assert result.equilibria  # the unwrapped law's spurious equilibria attract part of the box at rest
    for equilibrium in result.equilibria:
        assert equilibrium.classification in STABILITY_CLASSES
        # Runs end there, so the equilibrium attracts: no eigenvalue may have a positive real part.
        assert equilibrium.classification == "asymptotically stable"
        assert equilibrium.runs > 0


@pytest.mark.parametrize("family", ["quotient_unwrapped", "quotient_wrapped"])
def test_non_finite_states_are_failures(family):
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=1.0, hold=0.0)
    states = np.array([[0.0, 0.0, 1e200, 0.0], [0.1, 0.0, 0.0, 0.0]])  # x3² overflows at once
    result = simulate(_problem(family, states, settings))
    assert result.status[0] == STATUS_NON_FINITE
    assert not result.converged[0]
    assert result.steps_taken[0] == 1
    assert result.counts()["non_finite"] == 1
    assert np.all(np.isfinite(result.final_states[1]))


def test_divergence_bound_stops_runs_early():
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=30.0, divergence_bound=5.0)
    result = simulate(_problem("quotient_unwrapped", INITIAL_STATES_AS_PRINTED["swing-up from hanging"], settings))
    assert result.status[0] == STATUS_DIVERGED
    assert result.steps_taken[0] < settings.step_count
    assert np.max(np.abs(result.final_states[0])) > 5.0


@pytest.mark.parametrize("delay_steps", [0, 3])
def test_zero_order_hold_delay_and_limit_match_a_plain_numpy_loop(delay_steps):
    """The ZOH path: command from the state, delayed, saturated, held over an RK4 step."""
    step, steps, limit = DEFAULT_STEP, 400, 300.0
    x0 = np.array([0.8, -0.5, 0.3, -0.2])
    settings = IntegrationSettings(step=step, duration=step * steps, control="zero_order_hold", hold=0.0, settle_ball=0.0)
    result = simulate(_problem("quotient_unwrapped", x0, settings, torque_limits=limit, delays=delay_steps * step))
    law = QuotientLaw(TABLE1, GAINS, angles="unwrapped")
    model = AcrobotModel(TABLE1)
    x, commands = x0.copy(), []
    for k in range(steps):
        commands.append(float(law.torque(x)))
        u = np.clip(commands[k - delay_steps] if k >= delay_steps else commands[0], -limit, limit)
        k1 = model.xdot(x, u)
        k2 = model.xdot(x + step / 2 * k1, u)
        k3 = model.xdot(x + step / 2 * k2, u)
        k4 = model.xdot(x + step * k3, u)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # Same arithmetic up to operation order, 400 steps: 1e-9 absolute.
    np.testing.assert_allclose(result.final_states[0], x, rtol=0, atol=1e-9)


def test_noise_is_reproducible_per_run_and_seeded():
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=3.0, control="zero_order_hold", hold=0.0, seed=7)
    states = np.tile([0.3, -0.2, 0.0, 0.0], (6, 1))
    problem = _problem("quotient_unwrapped", states, settings, measurement_std=(0.01, 0.1), torque_std=0.5)
    first, again = simulate(problem), simulate(problem)
    np.testing.assert_array_equal(first.final_states, again.final_states)
    assert len(np.unique(first.final_states[:, 0])) == 6  # each run has its own stream
    reversed_order = replace(problem.subset(0, 6), initial_states=problem.initial_states[::-1].copy(),
                             run_indices=problem.run_indices[::-1].copy())
    np.testing.assert_array_equal(simulate(reversed_order).final_states[::-1], first.final_states)
    other_seed = simulate(replace(problem, settings=replace(settings, seed=8)))
    assert not np.array_equal(other_seed.final_states, first.final_states)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"measurement_std": 0.1}, "zero_order_hold"),
        ({"delays": 0.003}, "whole multiples"),
        ({"torque_limits": 0.0}, "positive"),
        ({"torque_std": -1.0}, "non-negative"),
    ],
)
def test_bad_problem_inputs_are_input_errors(options, message):
    control = "continuous" if "measurement_std" in options else "zero_order_hold"
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=1.0, control=control, hold=0.0)
    with pytest.raises(InputError, match=message):
        _problem("quotient_unwrapped", np.zeros(4), settings, **options)


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"step": 0.003, "duration": 1.0}, "whole number of steps"),
        ({"step": 0.0, "duration": 1.0}, "positive"),
        ({"step": 0.002, "duration": 1.0, "hold": 2.0}, "longer than the duration"),
        ({"step": 0.002, "duration": 1.0, "control": "sampled"}, "control mode"),
        ({"step": 1e-300, "duration": 1e300}, "beyond any number of steps"),
    ],
)
def test_bad_settings_are_input_errors(settings, message):
    with pytest.raises(InputError, match=message):
        IntegrationSettings(**settings)


def test_non_finite_initial_state_is_refused():
    with pytest.raises(InputError, match="finite"):
        _problem("quotient_unwrapped", [np.nan, 0, 0, 0], IntegrationSettings(step=DEFAULT_STEP, duration=1.0, hold=0.0))

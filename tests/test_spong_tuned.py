"""The Spong controller tuned for the Table I arm (qtoolkit.studies.comparison.tuned_spong): its
scaling, the seeded search and its stated criterion, and the tuned law in the Drake diagram."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.control.spong import SpongControllerParameters, SpongControllerSpec
from qtoolkit.core.conventions import PAPER_HANGING, wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.registry import named_plant
from qtoolkit.sim.metrics import summarize_run
from qtoolkit.sim.simulation import simulate_closed_loop
from qtoolkit.studies.comparison.plan import COMPARISON_ACCURACY, COMPARISON_INTEGRATOR
from qtoolkit.studies.comparison.runner import run_comparison
from qtoolkit.studies.comparison.tuned_spong import (
    CONFIRM_CANDIDATES, NEAR_HANGING_SPREAD, RANGE_FACTOR, SPREAD_RATE, arm_scaling, batch_verdicts,
    criterion_states, run_spong_tuning, scaled_parameters, tuned_spong_choice,
)

#: Relative tolerance of identities between floating-point evaluations of the same ratios
#: (a few roundings of products of the parameters).
IDENTITY_RTOL = 1e-12


@pytest.fixture(scope="module")
def small():
    """A small search: 6 sets × 4 states (seconds)."""
    return run_spong_tuning(samples=6, states=4, seed=5)


@pytest.fixture(scope="module")
def default():
    """The comparison's own search (cached per process, as the report and ``compare`` use it)."""
    return tuned_spong_choice("table1")


def test_scaling_of_drakes_arm_to_itself_is_the_identity():
    drake = AcrobotParams.drake_default()
    scaling = arm_scaling(drake)
    assert scaling.torque_ratio == pytest.approx(1.0, rel=IDENTITY_RTOL)
    assert scaling.energy_ratio == pytest.approx(1.0, rel=IDENTITY_RTOL)
    scaled, base = scaled_parameters(drake), SpongControllerParameters.drake_default()
    for name in ("k_e", "k_p", "k_d", "balancing_threshold", "lqr_input_weight", "torque_bound"):
        assert getattr(scaled, name) == pytest.approx(getattr(base, name), rel=IDENTITY_RTOL)


def test_energy_ratio_is_the_closed_form_swing_energy():
    # V(upright) − V(hanging) = 2 g (m1 lc1 + m2 (l1 + lc2)) for the two-link arm (each centre of
    # mass rises by twice its height); the toolkit takes it from its derived potential energy.
    def closed_form(p: AcrobotParams) -> float:
        return 2.0 * p.g * (p.m1 * p.lc1 + p.m2 * (p.l1 + p.lc2))

    table1, drake = AcrobotParams.table1(), AcrobotParams.drake_default()
    scaling = arm_scaling(table1)
    assert scaling.energy_gain == pytest.approx(closed_form(table1), rel=IDENTITY_RTOL)
    assert scaling.energy_ratio == pytest.approx(closed_form(table1) / closed_form(drake), rel=IDENTITY_RTOL)
    assert scaling.torque_ratio == pytest.approx(table1.m2 * table1.lc2 / (drake.m2 * drake.lc2), rel=IDENTITY_RTOL)


def test_scaled_parameters_keep_the_invariants_of_the_scaling():
    table1 = AcrobotParams.table1()
    scaled, base, scaling = scaled_parameters(table1), SpongControllerParameters.drake_default(), arm_scaling(table1)
    # Bryson: R u_max² unchanged; the energy term's share of the bound at the same fractional error.
    assert scaled.lqr_input_weight * scaled.torque_bound**2 == pytest.approx(
        base.lqr_input_weight * base.torque_bound**2, rel=IDENTITY_RTOL)
    assert scaled.k_e * scaling.energy_gain / scaled.torque_bound == pytest.approx(
        base.k_e * scaling.reference_energy_gain / base.torque_bound, rel=IDENTITY_RTOL)
    assert (scaled.k_p, scaled.k_d, scaled.lqr_state_weights, scaled.balancing_threshold) == (
        base.k_p, base.k_d, base.lqr_state_weights, base.balancing_threshold)


def test_criterion_states_are_seeded_and_where_stated():
    states = criterion_states(10, seed=3)
    np.testing.assert_array_equal(states, criterion_states(10, seed=3))
    assert not np.array_equal(states, criterion_states(10, seed=4))
    near, anywhere = states[:5], states[5:]
    assert np.all(np.abs(near - np.asarray(PAPER_HANGING)) <= NEAR_HANGING_SPREAD)
    assert np.all(np.abs(anywhere[:, :2]) <= math.pi) and np.all(np.abs(anywhere[:, 2:]) <= SPREAD_RATE)


def test_search_is_reproducible(small):
    again = run_spong_tuning(samples=6, states=4, seed=5)
    assert again.chosen == small.chosen
    np.testing.assert_array_equal(again.samples, small.samples)
    np.testing.assert_array_equal(again.successes, small.successes)
    assert not np.array_equal(run_spong_tuning(samples=6, states=4, seed=6).samples[1:], small.samples[1:])


def test_sample_zero_is_the_scaled_set_and_draws_stay_in_range(small):
    scaled = scaled_parameters(AcrobotParams.table1())
    centre = small.samples[0]
    assert centre[0] == scaled.k_e and centre[5] == scaled.lqr_input_weight
    ratio = small.samples / centre
    assert np.all(ratio >= 1 / RANGE_FACTOR - 1e-12) and np.all(ratio <= RANGE_FACTOR + 1e-12)


def test_chosen_set_is_the_best_by_the_stated_criterion(small):
    count = len(small.samples)
    order = sorted(range(count), key=lambda i: (-small.successes[i], small.median_time[i]
                                                if np.isfinite(small.median_time[i]) else math.inf, i))
    assert list(small.confirmed) == order[:min(CONFIRM_CANDIDATES, count)]
    robust = {int(i): min(int(small.successes[i]), int(c)) for i, c in zip(small.confirmed, small.confirmed_successes)}
    best = max(robust.values())
    finalists = [i for i, value in robust.items() if value == best]
    times = [small.median_time[i] if np.isfinite(small.median_time[i]) else math.inf for i in finalists]
    assert small.chosen_index == finalists[int(np.argmin(times))]
    assert small.chosen.torque_bound == scaled_parameters(AcrobotParams.table1()).torque_bound


def test_default_search_does_better_than_drakes_gains(default):
    # The point of tuning: more of the criterion states swung up than with Drake's out-of-the-box
    # gains and bound, and the count holds at half the step (Spong's verdicts are chaotic).
    _, tuning = default
    at_h, at_half_h = tuning.chosen_successes
    assert min(at_h, at_half_h) > tuning.drake_successes
    assert tuning.chosen_successes == (int(tuning.successes[tuning.chosen_index]),
                                       int(tuning.confirmed_successes[list(tuning.confirmed).index(tuning.chosen_index)]))


def test_tuned_law_in_the_drake_diagram_matches_the_batch_verdict(default):
    # The batch kernel (RK4, 2 ms) chose the law; a Drake diagram (runge_kutta5, error-controlled)
    # with the same law from the same criterion states must reach the same verdict.
    choice, tuning = default
    plant = named_plant("table1")
    states = {"near hanging": tuning.states[0], "anywhere": tuning.states[-1]}
    verdicts = batch_verdicts(choice.spong_parameters, plant.params, states)
    controller = SpongControllerSpec(plant.params, controller_parameters=choice.spong_parameters)
    for name, x0 in states.items():
        run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=30.0,
                                   integrator=COMPARISON_INTEGRATOR, accuracy=COMPARISON_ACCURACY)
        summary = summarize_run(run)
        assert summary.converged == verdicts[name][0], name
        assert np.max(np.abs(run.u)) <= choice.spong_parameters.torque_bound
        if summary.converged:
            assert np.linalg.norm(wrap_paper_angles(run.x[-1])) <= 0.1


def test_tuned_choice_runs_on_its_plant_only(default):
    choice, _ = default
    assert choice.family == "spong" and choice.label.startswith("spong tuned")
    with pytest.raises(InputError, match="nothing to compare"):
        run_comparison(duration=0.2, plants=("drake",), initial_states={"a": [0.1, 0.0, 0.0, 0.0]},
                       controllers=(choice,), cross_validate=False)
    result = run_comparison(duration=0.2, plants=("table1", "drake"), initial_states={"a": [0.1, 0.0, 0.0, 0.0]},
                            controllers=(choice,), cross_validate=False)
    (row,) = result.rows
    assert row.plant == "table1"
    recorded = result.runs[(row.plant, row.initial_state, row.controller)].extras["spong_parameters"]
    assert recorded["k_e"] == choice.spong_parameters.k_e and recorded["torque_bound"] == choice.spong_parameters.torque_bound


@pytest.mark.parametrize("arguments", [{"samples": 0}, {"states": 0}, {"samples": 2.5}])
def test_bad_search_input(arguments):
    with pytest.raises(InputError):
        run_spong_tuning(**arguments)


def test_spong_parameters_belong_to_the_spong_controller():
    with pytest.raises(InputError, match="spong controller only"):
        ControllerChoice("quotient", angles="unwrapped", spong_parameters=SpongControllerParameters.drake_default())
    with pytest.raises(InputError, match="SpongControllerParameters"):
        ControllerChoice.spong(parameters={"k_e": 5.0})
    with pytest.raises(InputError, match="plant name"):
        ControllerChoice.spong(parameters=SpongControllerParameters.drake_default(), tuned_for="")

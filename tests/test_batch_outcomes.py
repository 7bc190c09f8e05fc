"""The five outcome classes of batch runs, the linearised approach, longer runs and the maps' step checks.

The two examples of issue 13 must come out right: on Table I with unmodelled damping b1 = b2 = 0.1
the quotient law's run from hanging is a slow decay (still approaching at 30 s, upright in a longer
run), and with m2 × 0.99 it balances at an offset equilibrium near (x1, x2) = (−0.155, 0.349).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.params import AcrobotParams
from qtoolkit.sim.outcomes import (
    LINEAR_PREDICTION_STEP, NO_EQUILIBRIUM, OFFSET_EQUILIBRIUM, OFFSET_RADIUS, OUTCOME_CLASSES, SPURIOUS_EQUILIBRIUM,
    UPRIGHT, linear_entry_times, outcome_codes, wrap_coordinates,
)
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.doa import (
    CHAOTIC_CHANGE, StateSlice, _sub_lattice, doa_map, doa_map_estimate, halving_stride,
)
from qtoolkit.studies.batch.outcomes import (
    EXTENSION_FACTOR, classify_batch, extend_moving_runs, extension_allowance, extension_cap,
)
from qtoolkit.studies.batch.robustness import initial_states
from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, plant_parameter_row, simulate
from qtoolkit.studies.batch.study import DEFAULT_STEP

TABLE1 = AcrobotParams.table1()
QUOTIENT = ControllerChoice.quotient("unwrapped")


def _robustness_problem(plant: AcrobotParams, *, repeats: int = 3, duration: float = 30.0, seed: int = 0):
    """The robustness study's runs of one level: zero-order hold at the study's step, from hanging and seeded offsets."""
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=duration, control="zero_order_hold", seed=seed)
    return choice_problem(QUOTIENT, design=TABLE1, initial_states=initial_states(repeats, seed=seed), settings=settings,
                          plant_parameters=plant_parameter_row(plant))


@pytest.fixture(scope="module")
def damped():
    """Table I with b1 = b2 = 0.1 N·m·s/rad: its runs classified, and those still moving run four times longer."""
    problem = _robustness_problem(TABLE1.replace(b1=0.1, b2=0.1))
    result = simulate(problem)
    outcomes = classify_batch(problem, result)
    return problem, result, extend_moving_runs(problem, result, outcomes, runner=Runner())


@pytest.fixture(scope="module")
def lighter_forearm():
    problem = _robustness_problem(TABLE1.replace(m2=0.99 * TABLE1.m2))
    result = simulate(problem)
    return problem, result, classify_batch(problem, result)


# -- the linear prediction --------------------------------------------------------------------------


def _hurwitz(rng) -> np.ndarray:
    """A seeded 4×4 matrix whose slowest mode is lightly damped (as near the upright on a damped plant)."""
    basis = rng.normal(size=(4, 4))
    blocks = np.zeros((4, 4))
    blocks[:2, :2] = [[-0.02, 0.45], [-0.45, -0.02]]
    blocks[2:, 2:] = [[-2.3, 0.6], [-0.6, -2.3]]
    return basis @ blocks @ np.linalg.inv(basis)


@pytest.mark.parametrize("seed", [0, *(pytest.param(seed, marks=pytest.mark.slow) for seed in (1, 2))])  # more draws: slow suite
def test_linear_entry_times_match_a_fine_propagation(seed):
    rng = np.random.default_rng(seed)
    matrix, states = _hurwitz(rng), rng.normal(0.0, 0.15, size=(6, 4))
    sigma, times = linear_entry_times(matrix, states, ball=0.1)
    assert sigma == pytest.approx(0.02, rel=1e-9)
    # Reference: e^{A t} x(0) every 5 ms over 1000 s (far past the slowest decay to 0.1), last time outside.
    interval = 5e-3
    transition = expm(matrix * interval)
    state, last = states.copy(), np.zeros(len(states))
    for sample in range(1, int(1000 / interval) + 1):
        state = state @ transition.T
        last[np.linalg.norm(state, axis=1) > 0.1] = sample * interval
    # The prediction samples every LINEAR_PREDICTION_STEP at most: it may miss an excursion shorter than that.
    np.testing.assert_allclose(times, last, rtol=0, atol=LINEAR_PREDICTION_STEP + interval)


def test_linear_entry_times_refuse_an_unstable_linearisation():
    matrix = np.diag([0.1, -1.0, -1.0, -1.0])
    sigma, times = linear_entry_times(matrix, np.full((2, 4), 0.05), ball=0.1)
    assert sigma == pytest.approx(-0.1)
    assert np.all(np.isnan(times))


def test_a_state_inside_the_ball_for_good_enters_at_once():
    sigma, times = linear_entry_times(-np.eye(4), np.full((1, 4), 0.01), ball=0.1)
    assert sigma == pytest.approx(1.0) and times[0] == 0.0


# -- the two examples -----------------------------------------------------------------------


def test_damping_is_a_slow_decay_not_a_failure(damped):
    problem, result, outcomes = damped
    assert not result.converged.any()  # the 30-s verdict stays the study's
    assert np.all(outcomes.codes == NO_EQUILIBRIUM)
    assert np.all(outcomes.near_moving) and np.all(outcomes.approaching)
    # The linearisation of the continuous closed loop at the upright, on the damped plant: a slow decay.
    assert np.all((outcomes.decay_rate > 0) & (outcomes.decay_rate < 0.1))
    assert np.all(np.isfinite(outcomes.predicted_entry) & (outcomes.predicted_entry > problem.settings.duration))
    extension = outcomes.extension
    assert extension.duration == EXTENSION_FACTOR * problem.settings.duration
    assert len(extension.indices) == min(result.size, extension_cap(result.size))
    assert len(extension.indices) + extension.skipped == result.size
    assert np.all(extension.outcomes.codes == UPRIGHT)
    assert np.all((extension.time_to_upright > problem.settings.duration)
                  & (extension.time_to_upright < extension.duration - problem.settings.hold))
    assert "upright from t =" in outcomes.describe(int(extension.indices[0]))


def test_a_longer_run_is_the_same_run_continued(damped):
    """Rerun from the initial state: over the original horizon it ends where the original ended, bit for bit
    (zero-order hold: the noise-free sampled loop; the draws depend on (run, step, channel) only)."""
    problem, result, outcomes = damped
    indices = outcomes.extension.indices
    again = simulate(problem.select(indices, settings=problem.settings))
    np.testing.assert_array_equal(again.final_states, result.final_states[indices])


def test_a_lighter_forearm_balances_at_an_offset(lighter_forearm):
    from qtoolkit.model.dynamics import AcrobotModel

    problem, result, outcomes = lighter_forearm
    assert np.all(outcomes.codes == OFFSET_EQUILIBRIUM)
    offset = outcomes.deviations[:, :2]
    # The issue gives (−0.155, 0.349) to three digits.
    np.testing.assert_allclose(offset, np.broadcast_to([-0.155, 0.349], offset.shape), rtol=0, atol=1e-3)
    assert np.all(np.linalg.norm(offset, axis=1) < OFFSET_RADIUS)
    # An equilibrium of the perturbed plant: gravity on the passive shoulder vanishes and the elbow torque
    # holds gravity on the elbow. Independent of the kernel (the toolkit's derived model); the runs end at
    # rest to |ẋ| ≲ 1e-5, so the balance holds to about that times the inertia.
    model = AcrobotModel(TABLE1.replace(m2=0.99 * TABLE1.m2))
    for row, torque in zip(offset, outcomes.final_torque):
        gravity = np.asarray(model.gravity(row), dtype=float).reshape(2)
        assert abs(gravity[0]) < 1e-3
        assert gravity[1] == pytest.approx(torque, abs=1e-3)
    text = outcomes.describe(0)
    assert text.startswith("offset equilibrium at (x1, x2) = (-0.155, 0.349) rad")


# -- classes without a log ------------------------------------------------------------------------------


def test_a_length_coordinate_is_not_wrapped():
    """A cart 2π − 0.1 m from its target, at rest, is far away; wrapped as an angle it would look 0.1 away."""
    state = np.array([[2 * np.pi - 0.1, 0.0, 0.0, 0.0]])
    rest = np.zeros((1, 2))
    as_angle = outcome_codes(converged=[False], diverged=[False], final_states=state, final_accelerations=rest)
    as_length = outcome_codes(converged=[False], diverged=[False], final_states=state, final_accelerations=rest,
                              angles=(False, True))
    assert OUTCOME_CLASSES[int(as_angle[0])] == "offset_equilibrium"
    assert OUTCOME_CLASSES[int(as_length[0])] == "spurious_equilibrium"
    np.testing.assert_array_equal(wrap_coordinates(state, (False, True)), state)


def test_maps_classify_every_run_and_name_the_equilibrium_it_ended_at():
    item = doa_map(controller=QUOTIENT, state_slice=StateSlice.angles(12), settings=IntegrationSettings(
        step=DEFAULT_STEP, duration=30.0), halving_cells=0)
    codes = item.outcomes.codes
    assert sum(item.outcomes.counts().values()) == item.result.size
    np.testing.assert_array_equal(codes == UPRIGHT, item.result.converged)
    at_rest_elsewhere = codes == SPURIOUS_EQUILIBRIUM
    assert at_rest_elsewhere.any()  # the unwrapped law's spurious equilibria attract part of the box
    # Every run at rest at a spurious equilibrium is identified with one the root finder found.
    assert np.all(item.ended_at[at_rest_elsewhere] >= 0)
    for index in np.flatnonzero(at_rest_elsewhere):
        found = item.equilibria[item.ended_at[index]]
        assert item.outcomes.final_torque[index] == pytest.approx(found.torque, abs=1e-2)
    assert item.halving is None and item.domain_fraction is None  # no step check asked for


# -- the maps' step checks ------------------------------------------------------------------------


@pytest.mark.parametrize("sizes, cells, stride", [((60, 60), 900, 2), ((100, 100), 900, 4), ((12, 12), 144, 1),
                                                  ((30, 30), 225, 2), ((1, 1000), 900, 2), ((3, 2), 900, 1)])
def test_halving_stride_is_the_smallest_that_fits(sizes, cells, stride):
    assert halving_stride(sizes, cells) == stride
    checked = len(_sub_lattice(sizes, stride))
    assert checked <= cells
    if stride > 1:
        assert len(_sub_lattice(sizes, stride - 1)) > cells


def test_the_sub_lattice_is_every_s_th_cell_of_the_map():
    state_slice = StateSlice.angles(6)
    sample = _sub_lattice(state_slice.sizes, 2)
    first, second = state_slice.axis_values()
    expected = np.array([(a, b) for a in first[::2] for b in second[::2]])
    np.testing.assert_array_equal(state_slice.states()[sample][:, :2], expected)


def test_a_chaotic_map_has_no_domain_of_attraction():
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=30.0)
    spong = doa_map(controller=ControllerChoice.spong(), state_slice=StateSlice.angles(8), settings=settings,
                    halving_cells=64)
    halving = spong.halving
    assert halving.runs == 64 and halving.stride == 1
    assert halving.changed_fraction > CHAOTIC_CHANGE
    assert halving.changed_by_perturbation is not None  # poor agreement: the perturbation test ran
    assert halving.verdict == "chaotic" and halving.chaotic and not halving.reliable
    assert spong.domain_fraction is None
    data = spong.as_dict()
    assert data["domain_of_attraction"] is None and data["step_halving"]["verdict"] == "chaotic"
    quotient = doa_map(controller=QUOTIENT, state_slice=StateSlice.angles(8), settings=settings, halving_cells=16)
    assert quotient.halving.reliable and quotient.halving.changed_by_perturbation is None
    assert quotient.domain_fraction == quotient.fraction
    # The check's coarse verdicts are the map's own cells: the same as a direct run of those cells.
    sample = _sub_lattice(quotient.slice.sizes, quotient.halving.stride)
    assert quotient.halving.fraction_coarse == pytest.approx(float(np.mean(quotient.result.converged[sample])),
                                                             abs=1e-15)


def test_the_estimates_include_the_checks_and_the_longer_runs():
    from qtoolkit.studies.batch.robustness import robustness_estimate

    steps = 30.0 / DEFAULT_STEP
    plain = doa_map_estimate((60, 60), step=DEFAULT_STEP, duration=30.0, halving_cells=0)
    checked = doa_map_estimate((60, 60), step=DEFAULT_STEP, duration=30.0, halving_cells=900)
    assert checked.state_steps - plain.state_steps == pytest.approx(3 * 900 * steps, rel=1e-12)
    robustness = robustness_estimate(repeats=8, levels=145, step=DEFAULT_STEP, duration=30.0)
    per_controller = 145 * 8
    assert robustness.state_steps == pytest.approx(3 * (per_controller * steps + extension_allowance(per_controller, steps)),
                                                   rel=1e-12)
    assert extension_allowance(per_controller, steps) == EXTENSION_FACTOR * extension_cap(per_controller) * steps


def test_at_most_the_cap_is_run_again():
    """More runs still moving near the upright than the cap: the nearest are rerun, the others counted."""
    problem = _robustness_problem(TABLE1.replace(b1=0.1, b2=0.1), repeats=9, duration=20.0)
    result = simulate(problem)
    outcomes = classify_batch(problem, result)
    moving = int(outcomes.near_moving.sum())
    assert moving > extension_cap(result.size)
    extended = extend_moving_runs(problem, result, replace(outcomes), runner=Runner())
    assert len(extended.extension.indices) == extension_cap(result.size)
    assert extended.extension.skipped == moving - extension_cap(result.size)
    chosen = outcomes.distance[extended.extension.indices]
    others = np.delete(outcomes.distance[outcomes.near_moving], np.searchsorted(
        np.flatnonzero(outcomes.near_moving), extended.extension.indices))
    assert chosen.max() <= others.min()


# -- the report's batch sections ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick_context():
    import datetime

    from qtoolkit.report.context import ReportContext

    return ReportContext(seed=0, quick=True, params=TABLE1, date=datetime.date(2026, 1, 1), progress=lambda line: None)


@pytest.mark.parametrize("section, band", [("doa", range(50, 60)), ("gains", range(60, 70)),
                                           ("robustness", range(60, 70))])
def test_the_sections_give_findings_in_their_bands_and_claims_with_origins(quick_context, section, band):
    from qtoolkit.report.blocks import Anchor, Table
    from qtoolkit.report.sections import studies
    from qtoolkit.studies.batch.claims import CLAIM_ORIGINS

    build = {"doa": studies.build_domain_of_attraction, "gains": studies.build_gains,
             "robustness": studies.build_robustness}[section]
    output = build(quick_context)
    anchors = {block.key for block in output.blocks if isinstance(block, Anchor)}
    assert output.findings
    for finding in output.findings:
        assert finding.rank in band and finding.anchor in anchors
        assert "nan" not in finding.text.lower().split()
        assert set(finding.claims) <= {claim.id for claim in output.claims}
    assert {claim.origin for claim in output.claims} <= {"paper", "toolkit"}
    assert all(claim.origin == CLAIM_ORIGINS[claim.id] for claim in output.claims)
    if section == "doa":
        summary = next(block for block in output.blocks if isinstance(block, Table) and "domain of attraction"
                       in block.header)
        column = summary.header.index("domain of attraction")
        spong = next(row for row in summary.rows if row[0].startswith("Spong"))
        assert spong[column] == "none: chaotic"  # its fraction is not presented as a domain of attraction
    if section == "robustness":
        # Quick mode has damping 0.1 among its levels: the slow decay is a finding, not a failure.
        assert any(finding.text.startswith("A slow decay, not a failure") for finding in output.findings)


def test_a_study_is_computed_once_per_report(quick_context):
    from qtoolkit.report.sections import studies

    first = studies._doa_study(quick_context)
    assert studies._doa_study(quick_context) is first

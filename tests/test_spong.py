"""The re-implemented Spong swing-up (qtoolkit.control.spong) against Drake's AcrobotSpongController.

Drake's controller always designs on Drake's default acrobot, so equality is tested there; the
re-implementation's reason to exist (a design on other parameters) is tested by its LQR
differing, and satisfying the Riccati equation, for Table I.
"""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.control.spong import (
    DRAKE_UPRIGHT_THETA,
    DrakeSpongControllerSpec,
    SpongControllerParameters,
    SpongControllerSpec,
    SpongLaw,
    balancing_lqr,
    drake_wrap_to,
)
from qtoolkit.core.conventions import drake_theta_to_paper, paper_to_drake_theta
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.studies.comparison.plan import DRAKE_TEST_STATES_THETA
from qtoolkit.studies.comparison.spong_equality import EQUALITY_SEED as SEED
from qtoolkit.studies.comparison.spong_equality import equality_sample_states_theta

#: Equality tolerance relative to 1 + |u_p| + |u_e|: the two implementations evaluate the same
#: formulas in a different order (sympy's common subexpressions vs Drake's C++), so they differ
#: by rounding of the swing-up terms, which can be ~1e3 N·m and cancel to |u| ≤ 20 N·m. Observed:
#: 1.3e-14; 1e-13 leaves a margin of ~10 while a wrong term (a sign, a missing damping) is O(1).
RELATIVE_TOLERANCE = 1e-13


@pytest.fixture(scope="module")
def mine() -> SpongControllerSpec:
    return SpongControllerSpec(AcrobotParams.drake_default())


@pytest.fixture(scope="module")
def drake() -> DrakeSpongControllerSpec:
    return DrakeSpongControllerSpec()


def _family(name: str) -> np.ndarray:
    states = equality_sample_states_theta(2000, SEED)
    return states[:1000] if name == "global" else states[1000:]


@pytest.mark.parametrize("family", ["global", "near_upright"])
def test_law_equals_drake_on_seeded_states(mine, drake, family):
    theta = _family(family)
    difference = np.abs(mine.torque_theta(theta) - drake.torque_theta(theta))
    partial_feedback_linearisation, energy_pumping = mine.law.swing_up_terms_theta(theta)
    scale = 1.0 + np.abs(partial_feedback_linearisation) + np.abs(energy_pumping)
    assert np.all(difference <= RELATIVE_TOLERANCE * scale), np.max(difference / scale)


@pytest.mark.parametrize(
    ("family", "branch", "minimum"),
    [("global", "swing_up", 500), ("global", "saturated", 200), ("near_upright", "balancing", 800)],
)
def test_seeded_states_exercise_every_branch(mine, family, branch, minimum):
    # The equality test above means little unless both branches and the saturation are hit.
    theta = _family(family)
    balancing = mine.law.balancing_theta(theta)
    masks = {
        "balancing": balancing,
        "swing_up": ~balancing,
        "saturated": np.abs(mine.torque_theta(theta)) >= 20.0,
    }
    assert np.sum(masks[branch]) >= minimum


def test_switching_surface_is_drakes(mine, drake):
    """Just inside/outside the surface (θ − θ°)ᵀS(θ − θ°) = 1000 of the re-implementation's S,
    Drake's controller switches too: its S agrees to better than the 1e-6 relative offset."""
    rng = np.random.default_rng(SEED)
    directions = rng.normal(size=(300, 4)) * np.array([1.0, 1.0, 3.0, 3.0])
    S = mine.law.lqr.S
    radius = np.sqrt(1000.0 / np.einsum("ni,ij,nj->n", directions, S, directions))
    # Keep the surface points where no angle is wrapped (|deviation| < π/2), so that the cost
    # is the plain quadratic form there.
    unwrapped = np.all(np.abs(radius[:, None] * directions[:, :2]) < np.pi / 2, axis=1)
    directions, radius = directions[unwrapped], radius[unwrapped]
    inside = DRAKE_UPRIGHT_THETA + (radius * (1 - 1e-6))[:, None] * directions
    outside = DRAKE_UPRIGHT_THETA + (radius * (1 + 1e-6))[:, None] * directions
    lqr_inside = np.clip(mine.law.lqr_torque_theta(inside), -20, 20)
    swing_outside = np.clip(mine.law.swing_up_torque_theta(outside), -20, 20)
    discriminating = np.abs(lqr_inside - swing_outside) > 1e-3
    assert np.sum(discriminating) >= 50  # enough directions where the two branches differ
    assert np.all(mine.law.balancing_theta(inside)) and not np.any(mine.law.balancing_theta(outside))
    np.testing.assert_allclose(drake.torque_theta(inside[discriminating]), lqr_inside[discriminating],
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(drake.torque_theta(outside[discriminating]), swing_outside[discriminating],
                               rtol=0, atol=1e-10)


@pytest.mark.parametrize("family", ["global", "near_upright"])
def test_scalar_path_equals_vectorised(mine, family):
    theta = _family(family)[:300]
    single = np.array([mine.law.torque_theta_single(state.tolist()) for state in theta])
    partial_feedback_linearisation, energy_pumping = mine.law.swing_up_terms_theta(theta)
    scale = 1.0 + np.abs(partial_feedback_linearisation) + np.abs(energy_pumping)
    assert np.all(np.abs(single - mine.torque_theta(theta)) <= RELATIVE_TOLERANCE * scale)


def test_drakes_controller_through_its_input_rewritten_in_place_equals_a_fresh_fixed_input(drake):
    """The reference's path to Drake's controller (its fixed input value rewritten in place, which
    must make Drake recompute the output) against a new context with the input fixed afresh, state
    by state: a stale cached output would repeat the previous state's torque."""
    from pydrake.examples import AcrobotSpongController

    states = np.random.default_rng(7).uniform(-1.0, 1.0, size=(300, 4)) + np.array([np.pi, 0.0, 0.0, 0.0])
    states[::3] = states[0]  # repeats between changes: an unchanged input is still read right
    controller = AcrobotSpongController()
    fresh = []
    for theta in states:
        context = controller.CreateDefaultContext()
        controller.get_input_port(0).FixValue(context, theta)
        fresh.append(controller.get_output_port(0).Eval(context)[0])
    in_place = drake.torque_theta(states)
    assert np.array_equal(in_place, np.array(fresh))
    scalar = [drake.scalar_torque_paper(theta[0] - np.pi, *theta[1:]) for theta in states]
    assert len(set(np.round(in_place, 6))) > 100, "the states give many different torques"
    assert np.allclose(scalar, in_place, rtol=0.0, atol=1e-12)  # θ1 − π + π rounds by an ulp of π at most


def test_symbolic_system_output_is_the_law(mine):
    from pydrake.systems.primitives import SymbolicVectorSystem

    system = mine.make_system()
    assert type(system) is SymbolicVectorSystem  # Drake's C++ class: no Python per evaluation
    context = system.CreateDefaultContext()
    theta = _family("global")[:50]
    outputs = []
    for state in theta:
        system.get_input_port(0).FixValue(context, state)
        outputs.append(system.get_output_port(0).Eval(context)[0])
    np.testing.assert_allclose(outputs, mine.torque_theta(theta), rtol=0, atol=1e-12)


def test_a_new_law_equals_the_cached_one_and_paper_convention(mine):
    theta = _family("global")[:20]
    parameters = SpongControllerParameters.drake_default()
    np.testing.assert_array_equal(SpongLaw(AcrobotParams.drake_default(), parameters).torque_theta(theta),
                                  mine.torque_theta(theta))
    np.testing.assert_array_equal(mine.torque_paper(drake_theta_to_paper(theta)),
                                  mine.torque_theta(paper_to_drake_theta(drake_theta_to_paper(theta))))


def test_closed_loop_trajectory_equals_drakes(mine, drake):
    """Drake's diagram with Drake's controller vs with the re-implementation, default plant,
    from Drake's own run_swing_up test state: the same trajectory over 2 s of swing-up."""
    from qtoolkit.robots.registry import named_plant
    from qtoolkit.sim.simulation import simulate_closed_loop

    x0 = drake_theta_to_paper(DRAKE_TEST_STATES_THETA["Drake run_swing_up test"])
    plant = named_plant("drake")
    runs = [simulate_closed_loop(plant=plant, controller=spec, x0_paper=x0, duration=2.0,
                                 integrator="runge_kutta5", accuracy=1e-9) for spec in (mine, drake)]
    assert runs[0].t.shape == runs[1].t.shape
    # The laws agree to ~1e-13 N·m; the swing-up amplifies that (observed 1e-11 after 2 s,
    # 1e-8 at most over Drake's 10 s test). 1e-7 rad is far below any real difference.
    np.testing.assert_allclose(runs[0].x, runs[1].x, rtol=0, atol=1e-7)
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=0, atol=1e-5)


def test_lqr_is_designed_on_the_given_parameters():
    parameters = SpongControllerParameters.drake_default()
    drake_default = balancing_lqr(AcrobotParams.drake_default(), parameters)
    table1 = balancing_lqr(AcrobotParams.table1(), parameters)
    relative = np.linalg.norm(table1.K - drake_default.K) / np.linalg.norm(drake_default.K)
    assert relative > 0.1


@pytest.mark.parametrize("name", ["drake_default", "table1"])
def test_lqr_solves_the_riccati_equation(name):
    lqr = balancing_lqr(getattr(AcrobotParams, name)(), SpongControllerParameters.drake_default())
    A, B, Q, R, S, K = lqr.A, lqr.B, lqr.Q, lqr.R, lqr.S, lqr.K
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T) @ S + Q
    np.testing.assert_allclose(residual, 0.0, atol=1e-9 * np.linalg.norm(S))
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ S), rtol=1e-12)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


@pytest.mark.parametrize("name", ["drake_default", "table1"])
def test_drake_linearisation_equals_derived_model_jacobian(name):
    from qtoolkit.model.dynamics import AcrobotModel

    params = getattr(AcrobotParams, name)()
    lqr = balancing_lqr(params, SpongControllerParameters.drake_default())
    model = AcrobotModel(params)
    step = 1e-6
    jacobian = np.column_stack([(model.f(step * e) - model.f(-step * e)) / (2 * step) for e in np.eye(4)])
    # Central differences: truncation O(step²) ≈ 1e-12 and rounding O(1e-16/step) ≈ 1e-10.
    np.testing.assert_allclose(lqr.A, jacobian, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lqr.B[:, 0], model.g(np.zeros(4)), rtol=1e-12, atol=1e-14)


def test_table1_design_differs_from_drakes_controller(drake):
    table1 = SpongControllerSpec(AcrobotParams.table1())
    theta = _family("near_upright")[:200]
    assert np.max(np.abs(table1.torque_theta(theta) - drake.torque_theta(theta))) > 1.0


def test_swing_up_is_zero_at_the_hanging_equilibrium(mine):
    # Elbow straight and at rest, arm hanging: no bias, no PD error, no energy pumping (x4 = 0).
    assert abs(mine.law.swing_up_torque_theta(np.zeros(4))) <= 1e-14


def test_drake_wrap_is_half_open_on_the_right():
    np.testing.assert_array_equal(drake_wrap_to(np.array([np.pi, -np.pi, 3 * np.pi]), -np.pi, np.pi), -np.pi)
    assert drake_wrap_to(2 * np.pi, 0.0, 2 * np.pi) == 0.0


@pytest.mark.parametrize(
    "changes",
    [{"k_e": -1.0}, {"k_p": float("nan")}, {"balancing_threshold": 0.0}, {"torque_bound": -20.0},
     {"lqr_state_weights": (1.0, 1.0, 1.0)}],
)
def test_bad_controller_parameters(changes):
    values = {"k_e": 5.0, "k_p": 50.0, "k_d": 5.0, "balancing_threshold": 1e3, **changes}
    with pytest.raises(InputError):
        SpongControllerParameters(**values)


def test_bad_state_shape(mine):
    with pytest.raises(InputError, match="shape"):
        mine.torque_theta([0.0, 0.0, 0.0])


def test_drake_defaults_are_read_from_pydrake():
    from pydrake.examples import SpongControllerParams

    parameters = SpongControllerParameters.drake_default()
    # The order of Drake's SpongControllerParams vector.
    np.testing.assert_array_equal([parameters.k_e, parameters.k_p, parameters.k_d, parameters.balancing_threshold],
                                  SpongControllerParams().get_value())


#: Simulated time [s] of the comparison's Spong runs in the along-the-run test: its maps are chaotic
#: at 30 s (and a start on the invariant set θ2 = θ̇2 = 0 leaves it by rounding alone), so two
#: implementations are compared through the torque applied at each logged state, over the first
#: seconds of the swing-up.
ALONG_THE_RUN_DURATION = 2.0
#: Drake's tree evaluation of the sympy law (no shared subexpressions, another order of operations)
#: against the vectorised numpy law, relative to the swing-up terms' size: measured ≤ 1.3e-12 along
#: these runs (2.7e-13 on Table I, 5.7e-13 on Drake's, 1.2e-12 undamped; AMD EPYC), so 1e-11.
DRAKE_TREE_RELATIVE_TOLERANCE = 1e-11


@pytest.mark.parametrize("plant_name", ["table1", "drake", "drake_undamped"])
def test_drake_run_applies_the_numpy_law_along_the_comparison_runs(plant_name):
    """The comparison's Spong runs (Drake's gains designed on each plant, its initial states, its
    runge_kutta5): the torque Drake applied at every logged state is the vectorised numpy law there."""
    from qtoolkit.robots.registry import named_plant
    from qtoolkit.sim.simulation import simulate_closed_loop
    from qtoolkit.studies.comparison.plan import COMPARISON_ACCURACY, COMPARISON_INTEGRATOR, comparison_initial_states

    plant = named_plant(plant_name)
    controller = SpongControllerSpec(plant.params)
    for label, x0 in comparison_initial_states().items():
        run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=ALONG_THE_RUN_DURATION,
                                   integrator=COMPARISON_INTEGRATOR, accuracy=COMPARISON_ACCURACY)
        assert run.status == "ok", label
        theta = paper_to_drake_theta(run.x)
        partial_feedback_linearisation, energy_pumping = controller.law.swing_up_terms_theta(theta)
        scale = 1.0 + np.abs(partial_feedback_linearisation) + np.abs(energy_pumping)
        # A state exactly on the switching surface would take either branch (none lies within 1e-9 of it).
        assert np.all(np.abs(run.u - controller.torque_theta(theta)) <= DRAKE_TREE_RELATIVE_TOLERANCE * scale), label


@pytest.mark.parametrize("name", ["table1", "drake_default"])
def test_linearize_through_the_symbolic_system_is_the_lqr_closed_loop(name):
    """AutoDiff through the Piecewise law at the upright (the balancing branch): A − B K."""
    from pydrake.systems.primitives import Linearize

    from qtoolkit.robots.registry import plant_from_params
    from qtoolkit.sim.diagram import build_closed_loop_diagram

    params = getattr(AcrobotParams, name)()
    controller = SpongControllerSpec(params)
    built = build_closed_loop_diagram(plant=plant_from_params(params, name=name), controller=controller)
    context = built.create_context()
    built.set_paper_state(context, np.zeros(4))
    matrix = Linearize(built.diagram, context).A()
    lqr = controller.law.lqr
    # The plant's block (the controller's constant workaround state is the fifth, all zeros).
    np.testing.assert_allclose(matrix[:4, :4], lqr.A - lqr.B @ lqr.K, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(matrix[4], 0.0)

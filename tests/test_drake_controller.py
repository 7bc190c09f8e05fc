"""The quotient controller as a Drake SymbolicVectorSystem equals the numpy law, along the paper's
runs too; AutoDiff conversion and Linearize work through it."""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.method.backward import ANGLE_TREATMENTS, QuotientLaw
from qtoolkit.core.conventions import (
    BUNDLED_URDF_MAP,
    DRAKE_THETA_MAP,
    JointAngleMap,
    drake_theta_to_paper,
    drake_theta_to_paper_any_scalar,
    joint_state_to_drake_theta_affine,
    joint_state_to_paper_affine,
    paper_to_drake_theta,
    paper_to_joint_state_affine,
    wrap_angle,
    wrap_angle_any_scalar,
    wrap_paper_angles,
    wrap_paper_angles_any_scalar,
)
from qtoolkit.control.quotient import QuotientControllerSpec, quotient_law_in_paper_x, wrapped_angle_expression
from qtoolkit.control.registry import choice_from_name, make_controller
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED, INITIAL_STATES_AS_PRINTED

GAINS = (10.0, 1.0, 1.0, 1.0)
#: Simulated time [s] of the paper's runs in the along-the-run test: past the torque spike near
#: t = 1.09 s (3.6e4 N·m from hanging) and the wrapped law's first crossings of ±π.
ALONG_THE_RUN_DURATION = 2.0
#: |u_Drake − u_numpy| ≤ this · max(1, |u|) at every logged state [relative]: the Drake tree and
#: the numpy lambdification evaluate one expression in a different order (and wrap by a floor
#: instead of np.mod), so they differ by rounding, observed ≤ 2e-13; a wrong term is O(1).
ALONG_THE_RUN_TOLERANCE = 1e-9


def _states(seed: int, count: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # Angles over several turns so that wrapping and both ζ branches are exercised.
    return np.column_stack([rng.uniform(-3 * np.pi, 3 * np.pi, (count, 2)), rng.uniform(-5.0, 5.0, (count, 2))])


@pytest.fixture(scope="module")
def params() -> AcrobotParams:
    return AcrobotParams.table1()


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_symbolic_system_equals_numpy_law(params, angles):
    law = QuotientLaw(params, GAINS, angles=angles)
    system = QuotientControllerSpec(params, GAINS, angles=angles).make_system()
    context = system.CreateDefaultContext()
    states = _states(1)
    outputs = []
    for x in states:
        system.get_input_port(0).FixValue(context, paper_to_drake_theta(x))
        outputs.append(system.get_output_port(0).Eval(context)[0])
    # One expression, Drake's tree vs numpy's lambdification (and a floor vs np.mod): rounding only.
    np.testing.assert_allclose(outputs, law.torque(states), rtol=1e-11, atol=1e-9)


def test_the_system_is_evaluated_by_drake_not_python(params):
    from pydrake.systems.primitives import SymbolicVectorSystem

    # Drake's C++ class itself, not a Python subclass whose calculations call back into Python.
    for angles in ANGLE_TREATMENTS:
        assert type(QuotientControllerSpec(params, GAINS, angles=angles).make_system()) is SymbolicVectorSystem


def test_wrapped_angle_expression_equals_wrap_angle():
    import sympy as sp

    angle = sp.Symbol("angle")
    wrap = sp.lambdify([angle], wrapped_angle_expression(angle), modules="numpy")
    angles = np.concatenate([np.random.default_rng(7).uniform(-20.0, 20.0, 200), [np.pi, -np.pi, 3 * np.pi, 0.0]])
    # floor vs np.mod: a few ulps of 2π apart, on the same half-open interval (−π, π].
    np.testing.assert_allclose(wrap(angles), wrap_angle(angles), rtol=0, atol=8 * np.spacing(2 * np.pi))
    assert wrap(np.pi) == np.pi and wrap(-np.pi) == np.pi


#: The run of the along-the-run test kept in `make test`: from hanging, the torque spike and the
#: wrapped law's crossings of ±π; the paper's other runs are in the slow suite.
REPRESENTATIVE_RUN = "swing-up from hanging"
assert REPRESENTATIVE_RUN in INITIAL_STATES_AS_PRINTED


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
@pytest.mark.parametrize("label", [label if label == REPRESENTATIVE_RUN else pytest.param(label, marks=pytest.mark.slow)
                                   for label in INITIAL_STATES_AS_PRINTED])
def test_drake_run_applies_the_numpy_law_along_the_paper_runs(params, angles, label):
    """Section IV's runs (Table I, the paper's gains) in Drake's diagram: the torque Drake applied at
    every logged state is the numpy law (QuotientLaw.torque, an independent evaluation) there."""
    from qtoolkit.robots.registry import plant_from_params
    from qtoolkit.sim.simulation import simulate_closed_loop

    controller = QuotientControllerSpec(params, GAINS_AS_PRINTED, angles=angles)
    run = simulate_closed_loop(plant=plant_from_params(params, name="table1"), controller=controller,
                               x0_paper=INITIAL_STATES_AS_PRINTED[label], duration=ALONG_THE_RUN_DURATION)
    assert run.status == "ok" and len(run.t) > ALONG_THE_RUN_DURATION / 0.01
    expected = controller.torque_paper(run.x)
    assert np.all(np.abs(run.u - expected) <= ALONG_THE_RUN_TOLERANCE * np.maximum(1.0, np.abs(expected)))
    assert run.extras["step_figures"]["peak_abs_u"] >= np.max(np.abs(run.u))


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_autodiff_gradient_matches_central_differences(params, angles):
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    system = QuotientControllerSpec(params, GAINS, angles=angles).make_system().ToAutoDiffXd()
    context = system.CreateDefaultContext()
    law = QuotientLaw(params, GAINS, angles=angles)
    # 7 rad (past 2π) exercises the wrap for "wrapped"; away from ±π the law is smooth.
    x = np.array([7.0, -0.4, 0.3, -0.2])
    system.get_input_port(0).FixValue(context, InitializeAutoDiff(paper_to_drake_theta(x)))
    output = system.get_output_port(0).Eval(context)
    gradient = ExtractGradient(output)[0]
    step = 1e-6
    central = np.array([(law.torque(x + step * e) - law.torque(x - step * e)) / (2 * step) for e in np.eye(4)])
    # Central differences with h = 1e-6: truncation ~h²|u'''| and rounding ~ε|u|/h, both < 1e-6 relative here.
    np.testing.assert_allclose(gradient, central, rtol=1e-6, atol=1e-6)
    assert output[0].value() == pytest.approx(float(law.torque(x)), rel=1e-12)


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_linearize_of_the_closed_loop_is_the_exact_jacobian(params, angles):
    """Drake's Linearize of AcrobotPlant + the symbolic controller at the upright, the plant's block
    (the controller's constant workaround state adds a zero row and column), against the exact A."""
    from pydrake.systems.primitives import Linearize

    from qtoolkit.checks.eigenvalues import analytic_jacobian
    from qtoolkit.robots.registry import plant_from_params
    from qtoolkit.sim.diagram import build_closed_loop_diagram

    built = build_closed_loop_diagram(plant=plant_from_params(params, name="linearised"),
                                      controller=QuotientControllerSpec(params, GAINS, angles=angles))
    context = built.create_context()
    built.set_paper_state(context, np.zeros(4))
    matrix = Linearize(built.diagram, context).A()
    assert matrix.shape == (5, 5)
    np.testing.assert_array_equal(matrix[4], 0.0)
    np.testing.assert_array_equal(matrix[:, 4], 0.0)
    # AutoDiff of the same expression vs the exact rational Jacobian rounded: rounding, ~1e-13.
    np.testing.assert_allclose(matrix[:4, :4], analytic_jacobian(params, GAINS), rtol=1e-10, atol=1e-10)


def test_law_expression_has_only_the_state_left(params):
    from qtoolkit.core import notation

    for angles in ANGLE_TREATMENTS:
        assert quotient_law_in_paper_x(params, GAINS, angles).free_symbols <= set(notation.STATE)


def test_spec_protocol(params):
    spec = QuotientControllerSpec(params, GAINS, angles="wrapped")
    assert spec.name == "quotient"
    assert spec.extras == {"angles": "wrapped", "gains": list(GAINS)}
    system = spec.make_system()
    assert system.num_input_ports() == 1 and system.get_input_port(0).size() == 4
    assert system.num_output_ports() == 1 and system.get_output_port(0).size() == 1


@pytest.mark.parametrize(
    "gains, angles",
    [((10.0, 1.0, 0.0, 1.0), "unwrapped"), ((10.0, 1.0, 1.0), "unwrapped"), (GAINS, "modulo")],
)
def test_bad_controller_input(params, gains, angles):
    with pytest.raises(InputError):
        QuotientControllerSpec(params, gains, angles=angles)


def test_controller_by_name(params):
    assert make_controller(choice_from_name("quotient"), params).angles == "unwrapped"
    with pytest.raises(InputError):
        choice_from_name("lqr")
    with pytest.raises(InputError):
        choice_from_name("spong", gains=GAINS)


# -- the conversions added to qtoolkit.core.conventions -------------------------------------------------


def test_wrap_any_scalar_equals_wrap_angle():
    angles = np.random.default_rng(3).uniform(-20.0, 20.0, 200)
    angles = np.concatenate([angles, [np.pi, -np.pi, 3 * np.pi, 0.0]])
    np.testing.assert_array_equal([wrap_angle_any_scalar(float(a)) for a in angles], wrap_angle(angles))


def test_wrap_any_scalar_keeps_autodiff_slope():
    from pydrake.autodiffutils import AutoDiffXd

    wrapped = wrap_angle_any_scalar(AutoDiffXd(7.0, np.array([1.0, 2.0])))
    assert wrapped.value() == pytest.approx(float(wrap_angle(7.0)), abs=1e-15)
    np.testing.assert_array_equal(wrapped.derivatives(), [1.0, 2.0])
    x = _states(4, 5)
    for state in x:
        np.testing.assert_allclose(wrap_paper_angles_any_scalar(state).astype(float), wrap_paper_angles(state), atol=0)


def test_drake_theta_any_scalar_equals_float_conversion():
    theta = paper_to_drake_theta(_states(5))
    for row in theta:
        np.testing.assert_array_equal(drake_theta_to_paper_any_scalar(row), drake_theta_to_paper(row))
        as_objects = drake_theta_to_paper_any_scalar(row.astype(object))
        np.testing.assert_array_equal(as_objects.astype(float), drake_theta_to_paper(row))


@pytest.mark.parametrize(
    "joint_map",
    [DRAKE_THETA_MAP, BUNDLED_URDF_MAP, JointAngleMap(sign=(-1.0, 1.0), offset=(0.3, -2.0))],
    ids=["drake", "bundled", "mirrored"],
)
def test_affine_forms_equal_joint_angle_map(joint_map):
    x = _states(6, 10)
    q, v = joint_map.paper_to_urdf(x)
    joint_state = np.concatenate([q, v], axis=1)
    to_paper, to_paper_offset = joint_state_to_paper_affine(joint_map)
    np.testing.assert_allclose(joint_state @ to_paper.T + to_paper_offset, x, atol=1e-14)
    to_joint, to_joint_offset = paper_to_joint_state_affine(joint_map)
    np.testing.assert_allclose(x @ to_joint.T + to_joint_offset, joint_state, atol=1e-14)
    to_theta, to_theta_offset = joint_state_to_drake_theta_affine(joint_map)
    np.testing.assert_allclose(joint_state @ to_theta.T + to_theta_offset, paper_to_drake_theta(x), atol=1e-14)

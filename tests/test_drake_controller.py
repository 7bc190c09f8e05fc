"""The quotient controller as a Drake LeafSystem equals the numpy law; AutoDiff conversion works."""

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
from qtoolkit.control.quotient import QuotientController, QuotientController_, QuotientControllerSpec
from qtoolkit.control.registry import choice_from_name, make_controller
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams

GAINS = (10.0, 1.0, 1.0, 1.0)


def _states(seed: int, count: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # Angles over several turns so that wrapping and both ζ branches are exercised.
    return np.column_stack([rng.uniform(-3 * np.pi, 3 * np.pi, (count, 2)), rng.uniform(-5.0, 5.0, (count, 2))])


@pytest.fixture(scope="module")
def params() -> AcrobotParams:
    return AcrobotParams.table1()


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_leaf_system_equals_numpy_law(params, angles):
    law = QuotientLaw(params, GAINS, angles=angles)
    system = QuotientController(params, GAINS, angles)
    context = system.CreateDefaultContext()
    states = _states(1)
    outputs = []
    for x in states:
        system.get_input_port(0).FixValue(context, paper_to_drake_theta(x))
        outputs.append(system.get_output_port(0).Eval(context)[0])
    # The same expression lambdified for math (the system) and numpy (the law): rounding only.
    np.testing.assert_allclose(outputs, law.torque(states), rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_scalar_fast_path_equals_torque_paper(params, angles):
    spec = QuotientControllerSpec(params, GAINS, angles=angles)
    states = _states(2)
    scalar = [spec.scalar_torque_paper(*x) for x in states]
    np.testing.assert_allclose(scalar, spec.torque_paper(states), rtol=1e-11, atol=1e-9)


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_autodiff_gradient_matches_central_differences(params, angles):
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

    system = QuotientController_[None](params, GAINS, angles).ToAutoDiffXd()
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

"""The three angle conventions and their conversions, checked against Drake's plant where it matters."""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.core.conventions import (
    BUNDLED_URDF_MAP,
    DRAKE_THETA_MAP,
    PAPER_HANGING,
    PAPER_UPRIGHT,
    JointAngleMap,
    as_paper_state,
    drake_theta_to_paper,
    paper_to_drake_theta,
    paper_to_q1_from_horizontal,
    q1_from_horizontal_to_paper,
    wrap_angle,
    wrap_paper_angles,
)
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams


def random_states(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(-7, 7, size=(count, 2)), rng.normal(0, 3, size=(count, 2))], axis=1)


def test_drake_theta_round_trip_and_shift():
    x = random_states(100, seed=1)
    theta = paper_to_drake_theta(x)
    np.testing.assert_allclose(theta[:, 0], x[:, 0] + np.pi, rtol=0, atol=0)
    np.testing.assert_array_equal(theta[:, 1:], x[:, 1:])
    np.testing.assert_allclose(drake_theta_to_paper(theta), x, rtol=0, atol=1e-15)


def test_conversions_do_not_modify_their_input():
    x = random_states(5, seed=2)
    original = x.copy()
    paper_to_drake_theta(x)
    wrap_paper_angles(x)
    np.testing.assert_array_equal(x, original)


def test_upright_and_hanging_in_drake_theta():
    np.testing.assert_allclose(paper_to_drake_theta(PAPER_UPRIGHT), [np.pi, 0, 0, 0], atol=0)
    np.testing.assert_allclose(paper_to_drake_theta(PAPER_HANGING), [2 * np.pi, 0, 0, 0], atol=0)
    np.testing.assert_allclose(wrap_angle(paper_to_drake_theta(PAPER_HANGING)[0]), 0.0, atol=1e-15)


def test_q1_from_the_horizontal():
    np.testing.assert_allclose(paper_to_q1_from_horizontal(0.0), np.pi / 2)
    np.testing.assert_allclose(q1_from_horizontal_to_paper(paper_to_q1_from_horizontal(0.3)), 0.3, rtol=1e-15)


@pytest.mark.parametrize(
    "angle, expected",
    [(np.pi, np.pi), (-np.pi, np.pi), (3 * np.pi, np.pi), (0.0, 0.0), (2 * np.pi + 0.1, 0.1), (-0.1, -0.1)],
)
def test_wrap_angle_is_half_open(angle, expected):
    np.testing.assert_allclose(wrap_angle(angle), expected, atol=1e-15)


def test_wrap_angle_range_and_equivalence():
    angles = np.random.default_rng(3).uniform(-50, 50, size=1000)
    wrapped = wrap_angle(angles)
    assert np.all(wrapped > -np.pi) and np.all(wrapped <= np.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)


def test_wrap_paper_angles_leaves_rates_alone():
    x = random_states(50, seed=4)
    wrapped = wrap_paper_angles(x)
    np.testing.assert_array_equal(wrapped[:, 2:], x[:, 2:])
    np.testing.assert_allclose(wrapped[:, :2], wrap_angle(x[:, :2]), atol=0)


@pytest.mark.parametrize("joint_map", [JointAngleMap((1.0, -1.0), (0.3, -1.2)), DRAKE_THETA_MAP, BUNDLED_URDF_MAP])
def test_joint_angle_map_round_trip(joint_map):
    x = random_states(20, seed=5)
    q, v = joint_map.paper_to_urdf(x)
    np.testing.assert_allclose(joint_map.urdf_to_paper(q, v), x, atol=1e-14)


def test_drake_theta_map_is_paper_to_drake_theta():
    x = random_states(20, seed=6)
    q, v = DRAKE_THETA_MAP.paper_to_urdf(x)
    np.testing.assert_allclose(np.concatenate([q, v], axis=1), paper_to_drake_theta(x), atol=0)


def test_joint_angle_map_refuses_a_sign_other_than_plus_minus_one():
    with pytest.raises(InputError, match="±1"):
        JointAngleMap(sign=(1.0, 0.5))


@pytest.mark.parametrize("bad", [np.zeros(3), np.array([0, 0, np.nan, 0]), np.float64(1.0)])
def test_as_paper_state_refuses_bad_states(bad):
    with pytest.raises(InputError):
        as_paper_state(bad)


def test_drake_theta_of_the_papers_hanging_state_is_drakes_rest_state():
    # Physical check of θ1 = x1 + π: Drake's AcrobotPlant has zero bias (an equilibrium) there,
    # and its gravity torque has the sign of the derived model's at a tilted state.
    from qtoolkit.robots.drake_adapter import DrakeAcrobotPlantEvaluator
    from qtoolkit.model.dynamics import AcrobotModel

    params = AcrobotParams.table1()
    drake = DrakeAcrobotPlantEvaluator(params)
    # θ1 = π + π is evaluated through sin(2π) ≈ −2.4e-16 times torques of g (c4 + c5) ≈ 44 N·m.
    np.testing.assert_allclose(drake.dynamics_bias_paper(PAPER_HANGING), 0.0, atol=1e-13)
    tilted = np.array([0.4, -0.3, 0.0, 0.0])
    np.testing.assert_allclose(
        drake.dynamics_bias_paper(tilted), AcrobotModel(params).gravity(tilted[:2]), rtol=1e-13, atol=1e-13
    )

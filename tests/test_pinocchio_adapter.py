"""The Pinocchio adapter and the acrobot built on it: every loading path, every Pinocchio
convention the adapter handles, identification."""

from __future__ import annotations

import hashlib
import math
from importlib import metadata
from pathlib import Path

import numpy as np
import pinocchio
import pytest

from qtoolkit.core.conventions import DRAKE_THETA_MAP
from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import central_difference_jacobian
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.robots.drake_adapter import (
    drake_acrobot_urdf_path,
    load_multibody_acrobot,
)
from qtoolkit.robots.pinocchio_acrobot import PinocchioAcrobot
from qtoolkit.robots.pinocchio_adapter import symmetrised_from_upper
from qtoolkit.robots.registry import (
    ROBOTS,
    example_robot_data_urdf_path,
    robot_names,
    robot_urdf_path,
)
from qtoolkit.robots.urdf_io import read_urdf, with_world_link

DATA = Path(__file__).parent / "data"
VALID_FIXTURES = ("flipped_elbow", "offset_frames", "tilted_plane")
#: Step [rad, rad/s] of the central differences that check analytic Jacobians.
FINITE_DIFFERENCE_STEP = 1e-6


def random_states(count: int, seed: int) -> np.ndarray:
    """Paper states: angles uniform in [−π, π), rates normal with standard deviation 3 rad/s."""
    return sample_paper_states(count, seed=seed, rate_scale=3.0, rates="normal")[0]


def load_robot(name: str) -> PinocchioAcrobot:
    return PinocchioAcrobot.from_urdf(robot_urdf_path(name), robot_name=name)


def centres_of_mass(robot: PinocchioAcrobot, q) -> np.ndarray:
    """World positions (2, 3) of the two links' centres of mass at paper angles q (2,)."""
    angles, _ = robot.angle_map.paper_to_urdf(np.concatenate([q, np.zeros(2)]))
    pinocchio.forwardKinematics(robot.model, robot.data, robot.configuration_urdf(angles))
    return np.array([robot.data.oMi[joint].act(np.array(robot.model.inertias[joint].lever)) for joint in (1, 2)])


def xdot(robot: PinocchioAcrobot, x, u) -> np.ndarray:
    """ẋ = f(x) + g(x) u in paper coordinates, URDF damping included."""
    return robot.f(x) + robot.g(x) * u


def xdot_jacobian(robot: PinocchioAcrobot, x, u) -> np.ndarray:
    """∂ẋ/∂x (4, 4) in paper coordinates from the adapter's ``computeABADerivatives``.

    With the damping torque −B v folded into τ, ∂q̈/∂q is Pinocchio's ddq_dq at that τ and
    ∂q̈/∂v = ddq_dv − M⁻¹ B.
    """
    angles, rates = robot.angle_map.paper_to_urdf(np.asarray(x, dtype=float))
    sign = np.asarray(robot.angle_map.sign)
    signs = sign[:, None] * sign[None, :]
    damping = np.diag(robot.damping)
    tau = np.array([0.0, sign[1] * u]) - damping @ rates
    d_dq, d_dv, inverse_mass = robot.adapter.forward_dynamics_derivatives(robot.configuration_urdf(angles), rates, tau)
    out = np.zeros((4, 4))
    out[0:2, 2:4] = np.eye(2)
    out[2:4, 0:2] = d_dq * signs
    out[2:4, 2:4] = (d_dv - inverse_mass @ damping) * signs
    return out


@pytest.fixture(scope="module")
def robots() -> dict[str, PinocchioAcrobot]:
    loaded = {name: load_robot(name) for name in ROBOTS}
    loaded.update({name: PinocchioAcrobot.from_urdf(DATA / f"{name}.urdf") for name in VALID_FIXTURES})
    return loaded


# -- loading paths --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(ROBOTS))
def test_every_named_robot_loads_with_two_velocities(robots, name):
    robot = robots[name]
    document = read_urdf(robot_urdf_path(name))
    movable = [joint for joint in document.root.findall("joint") if joint.get("type") != "fixed"]
    # Continuous joints are (cos, sin) in Pinocchio: nq counts 2 for each.
    expected_nq = sum(2 if joint.get("type") == "continuous" else 1 for joint in movable)
    assert robot.model.nq == expected_nq
    assert robot.model.nv == 2
    assert robot.geometry.joint_names == tuple(joint.get("name") for joint in movable)


def test_table1_is_an_alias_of_bundled():
    assert robot_urdf_path("table1") == robot_urdf_path("bundled")
    assert "table1" in robot_names()


def test_unknown_robot_is_an_input_error_naming_the_known_ones():
    with pytest.raises(InputError, match="unknown robot 'nope'; known robots: bundled"):
        robot_urdf_path("nope")


@pytest.mark.parametrize(
    "filename", ["double_pendulum.urdf", "double_pendulum_continuous.urdf", "double_pendulum_simple.urdf"]
)
def test_example_robot_data_urdfs_come_from_the_installed_distribution(filename):
    path = example_robot_data_urdf_path(filename)
    distribution = metadata.distribution("example-robot-data")
    listed = {Path(distribution.locate_file(file)).resolve() for file in distribution.files}
    assert path.resolve() in listed


def test_drakes_urdf_needs_the_world_link_and_is_never_edited():
    path = drake_acrobot_urdf_path()
    before = hashlib.sha256(path.read_bytes()).hexdigest()
    document = read_urdf(path)
    with pytest.raises(ValueError):
        pinocchio.buildModelFromXML(document.text)  # `world` is implicit in Drake, undefined for urdfdom
    model = pinocchio.buildModelFromXML(with_world_link(document))
    assert model.nv == 2
    PinocchioAcrobot.from_urdf(path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == before


def test_continuous_joint_configurations_are_cos_sin_pairs(robots):
    robot = robots["double_pendulum_continuous"]
    angles = np.array([0.7, -2.9])
    q = robot.configuration_urdf(angles)
    np.testing.assert_allclose(q, [np.cos(0.7), np.sin(0.7), np.cos(-2.9), np.sin(-2.9)], atol=1e-15)
    np.testing.assert_allclose(pinocchio.difference(robot.model, pinocchio.neutral(robot.model), q), angles, atol=1e-15)


def test_continuous_and_revolute_double_pendulums_have_the_same_dynamics(robots):
    x = random_states(50, seed=1)
    revolute, continuous = robots["double_pendulum"], robots["double_pendulum_continuous"]
    np.testing.assert_allclose(continuous.f(x), revolute.f(x), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(continuous.g(x), revolute.g(x), rtol=1e-12, atol=1e-12)


# -- Pinocchio's conventions and pitfalls, and the adapter's handling of them ---------------------------


def _pinocchio_state(robot: PinocchioAcrobot, seed: int):
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, size=2)
    return robot.configuration_urdf(angles), rng.normal(0, 3, size=2), angles


def test_symmetrised_from_upper_mirrors_the_upper_triangle():
    matrix = np.array([[1.0, 2.0], [99.0, 3.0]])
    np.testing.assert_array_equal(symmetrised_from_upper(matrix), [[1.0, 2.0], [2.0, 3.0]])
    assert matrix[1, 0] == 99.0  # the argument is not modified


def test_crba_upper_triangle_is_the_mass_matrix(robots):
    # C++ crba fills only the upper triangle; pin's Python binding symmetrises. The adapter
    # symmetrises from the upper triangle, which must therefore be the right one.
    robot = robots["drake_acrobot"]
    q, _, angles = _pinocchio_state(robot, seed=2)
    mass = np.array(pinocchio.crba(robot.model, robot.model.createData(), q))
    np.testing.assert_array_equal(mass, mass.T)
    np.testing.assert_array_equal(robot.mass_matrix_urdf(angles), mass)
    assert mass[0, 1] != 0.0


def test_generalized_gravity_is_plus_the_gradient_of_the_potential(robots):
    robot = robots["drake_acrobot"]
    data = robot.model.createData()
    _, _, angles = _pinocchio_state(robot, seed=3)
    step = 1e-6
    gradient = []
    for unit in np.eye(2):
        high = pinocchio.computePotentialEnergy(robot.model, data, robot.configuration_urdf(angles + step * unit))
        low = pinocchio.computePotentialEnergy(robot.model, data, robot.configuration_urdf(angles - step * unit))
        gradient.append((high - low) / (2 * step))
    phi = pinocchio.computeGeneralizedGravity(robot.model, data, robot.configuration_urdf(angles))
    # Central differences of V (|V| ~ 20 J): rounding ~ 1e-16 · 20 / 1e-6 ≈ 1e-9.
    np.testing.assert_allclose(phi, gradient, atol=1e-7)


def test_drake_gravity_force_is_minus_pinocchios_phi(robots):
    robot = robots["drake_acrobot"]
    _, _, angles = _pinocchio_state(robot, seed=4)
    drake = load_multibody_acrobot(robot.urdf_path)
    drake.set_joint_state(angles, np.zeros(2))
    drake_gravity_force = drake.plant.CalcGravityGeneralizedForces(drake.context)
    np.testing.assert_allclose(drake_gravity_force, -robot.gravity_urdf(angles), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(drake.gravity_torque(angles), robot.gravity_urdf(angles), rtol=1e-13, atol=1e-13)


def test_rnea_at_zero_acceleration_is_bias_plus_gravity(robots):
    robot = robots["drake_acrobot"]
    data = robot.model.createData()
    q, v, angles = _pinocchio_state(robot, seed=5)
    total = pinocchio.rnea(robot.model, data, q, v, np.zeros(2))
    np.testing.assert_allclose(pinocchio.nonLinearEffects(robot.model, data, q, v), total, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(robot.bias_urdf(angles, v) + robot.gravity_urdf(angles), total, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(robot.bias_urdf(angles, np.zeros(2)), 0.0, atol=1e-15)


def test_damping_is_parsed_but_not_applied_by_pinocchio(robots):
    robot = robots["drake_acrobot"]
    np.testing.assert_array_equal(robot.model.damping, [0.1, 0.1])  # Acrobot.urdf: damping="0.1"
    q, v, _ = _pinocchio_state(robot, seed=6)
    undamped = robot.model.copy()
    undamped.damping[:] = 0.0
    tau = np.array([0.0, 0.4])
    np.testing.assert_array_equal(
        pinocchio.aba(robot.model, robot.model.createData(), q, v, tau),
        pinocchio.aba(undamped, undamped.createData(), q, v, tau),
    )
    np.testing.assert_array_equal(
        pinocchio.rnea(robot.model, robot.model.createData(), q, v, v),
        pinocchio.rnea(undamped, undamped.createData(), q, v, v),
    )


def test_the_acrobot_applies_the_damping_itself(robots):
    robot = robots["drake_acrobot"]
    x = random_states(20, seed=7)
    difference = robot.f(x, include_damping=True) - robot.f(x, include_damping=False)
    expected = -np.linalg.solve(robot.mass_matrix(x[:, :2]), (np.array(robot.damping) * x[:, 2:])[..., None])[..., 0]
    np.testing.assert_allclose(difference[:, 2:], expected, rtol=1e-12, atol=1e-14)


def test_derivative_outputs_alias_data_and_are_overwritten(robots):
    robot = robots["drake_acrobot"]
    data = robot.model.createData()
    q, v, _ = _pinocchio_state(robot, seed=8)
    first = pinocchio.computeABADerivatives(robot.model, data, q, v, np.zeros(2))
    assert np.shares_memory(first[0], data.ddq_dq) and np.shares_memory(first[1], data.ddq_dv)
    snapshot = first[0].copy()
    pinocchio.computeABADerivatives(robot.model, data, q + 0.3, 2 * v, np.ones(2))
    assert not np.allclose(first[0], snapshot)  # the earlier result changed under our feet


def test_the_adapters_derivatives_are_copies_and_match_finite_differences(robots):
    robot = robots["drake_acrobot"]
    x = random_states(2, seed=9)
    q, v, _ = _pinocchio_state(robot, seed=8)
    outputs = robot.adapter.forward_dynamics_derivatives(q, v, np.zeros(2))
    kept = [array.copy() for array in outputs]
    robot.adapter.forward_dynamics_derivatives(q + 0.3, 2 * v, np.ones(2))
    for array, copy in zip(outputs, kept):
        np.testing.assert_array_equal(array, copy)
    first = xdot_jacobian(robot, x[0], 0.5)
    assert not np.allclose(first, xdot_jacobian(robot, x[1], -0.5))
    numeric = central_difference_jacobian(lambda state: xdot(robot, state, 0.5), x[0], step=FINITE_DIFFERENCE_STEP)
    # Central differences of accelerations of order 10 rad/s²: error ~ 1e-8.
    np.testing.assert_allclose(first, numeric, atol=1e-6)


def test_jacobian_of_a_flipped_elbow_matches_finite_differences(robots):
    robot = robots["flipped_elbow"]
    x = random_states(1, seed=10)[0]
    numeric = central_difference_jacobian(lambda state: xdot(robot, state, 0.2), x, step=FINITE_DIFFERENCE_STEP)
    np.testing.assert_allclose(xdot_jacobian(robot, x, 0.2), numeric, atol=1e-6)


# -- identification ------------------------------------------------------------------------------


def test_bundled_map_and_parameters(robots):
    robot = robots["bundled"]
    assert robot.angle_map.sign == (1.0, 1.0)
    np.testing.assert_allclose(robot.angle_map.offset, (0.0, 0.0), atol=1e-15)
    for name, value in AcrobotParams.table1().as_dict().items():
        np.testing.assert_allclose(getattr(robot.params, name), value, rtol=1e-14, atol=1e-15, err_msg=name)


def test_drake_map_and_parameters(robots):
    robot = robots["drake_acrobot"]
    assert robot.angle_map.sign == DRAKE_THETA_MAP.sign
    np.testing.assert_allclose(robot.angle_map.offset, DRAKE_THETA_MAP.offset, atol=1e-15)
    for name, value in AcrobotParams.drake_default().as_dict().items():
        np.testing.assert_allclose(getattr(robot.params, name), value, rtol=1e-14, atol=1e-15, err_msg=name)


def test_flipped_elbow_gets_a_negative_elbow_sign(robots):
    assert robots["flipped_elbow"].angle_map.sign == (1.0, -1.0)
    assert robots["flipped_elbow"].damping == (0.02, 0.03)


@pytest.mark.parametrize("name", [*ROBOTS, *VALID_FIXTURES])
def test_paper_zero_is_upright_with_link2_continuing_link1(robots, name):
    """At the paper's x = 0 the elbow (and link 1's centre, when on its joint line) is straight above the
    shoulder and link 2's centre straight above the elbow, by forward kinematics through the identified map."""
    robot = robots[name]
    geometry = robot.geometry
    centres = centres_of_mass(robot, np.zeros(2))
    pinocchio.forwardKinematics(robot.model, robot.data, robot.configuration_urdf(robot.angle_map.paper_to_urdf(np.zeros(4))[0]))
    elbow = np.array(robot.data.oMi[2].translation)
    checks = [(elbow, geometry.shoulder), (centres[1], elbow)]
    if robot.model_class.departure["link1_centre_angle_rad"] == 0.0:
        checks.append((centres[0], geometry.shoulder))
    for point, base in checks:
        offset = point - base
        in_plane = offset - np.dot(offset, geometry.axis) * geometry.axis
        np.testing.assert_allclose(np.cross(in_plane, geometry.upward), 0.0, atol=1e-14)
        assert np.dot(in_plane, geometry.upward) >= 0.0


@pytest.mark.parametrize("name", [*ROBOTS, *VALID_FIXTURES])
def test_derived_model_with_identified_parameters_matches_pinocchio(robots, name):
    robot = robots[name]
    if not robot.model_class.fits and robot.model_class.departure["link1_centre_angle_rad"] != 0.0:
        pytest.skip(
            "outside the model class by a centre of mass off the link axis "
            "(see test_example_robot_data_double_pendulum_departs_by_its_link1_centre)"
        )
    model = AcrobotModel(robot.params)
    x = random_states(100, seed=11)
    scale = np.max(np.abs(robot.f(x)))
    np.testing.assert_allclose(model.mass_matrix(x[:, :2]), robot.mass_matrix(x[:, :2]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(model.f(x), robot.f(x), rtol=1e-11, atol=1e-13 * scale)
    np.testing.assert_allclose(model.g(x), robot.g(x), rtol=1e-11, atol=1e-13)


def test_lumped_fit_recovers_the_derived_constants(robots):
    fit = robots["bundled"].identified_lumped
    np.testing.assert_allclose(list(fit.constants), list(AcrobotParams.table1().lumped_constants()), rtol=1e-13)
    assert max(fit.residual.values()) < 1e-13
    assert fit.gravity == 9.81


@pytest.mark.parametrize("name", ["bundled", "drake_acrobot", "double_pendulum_simple", "flipped_elbow", "offset_frames"])
def test_robots_in_the_model_class_fit(robots, name):
    verdict = robots[name].model_class
    assert verdict.fits, verdict.reasons
    assert abs(verdict.departure["link1_centre_angle_rad"]) <= verdict.tolerance


@pytest.mark.parametrize("name", ["double_pendulum", "double_pendulum_continuous"])
def test_example_robot_data_double_pendulum_departs_by_its_link1_centre(robots, name):
    robot = robots[name]
    document = read_urdf(robot.urdf_path)
    link = next(link for link in document.root.findall("link") if link.get("name") == "link1")
    x, y, z = (float(value) for value in link.find("inertial/origin").get("xyz").split())
    verdict = robot.model_class
    assert not verdict.fits
    # The joint axis is +x and link 1's joint line is +z; the centre's y offset is the departure.
    np.testing.assert_allclose(verdict.departure["link1_centre_offset_m"], abs(y), rtol=1e-12)
    np.testing.assert_allclose(abs(verdict.departure["link1_centre_angle_rad"]), math.atan2(abs(y), z), rtol=1e-12)
    assert verdict.departure["lumped_structure_residual"] > verdict.tolerance


def test_tilted_plane_reports_its_tilt_and_in_plane_gravity(robots):
    robot = robots["tilted_plane"]
    verdict = robot.model_class
    assert not verdict.fits
    np.testing.assert_allclose(verdict.departure["gravity_tilt_rad"], 0.1, rtol=1e-12)  # rpy = "0.1 0 0"
    np.testing.assert_allclose(robot.gravity_magnitude, 9.81 * math.cos(0.1), rtol=1e-14)


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "fixture, message",
    [
        ("missing_file", "URDF file not found"),
        ("malformed", "malformed XML"),
        ("entity_bomb", "DOCTYPE or ENTITY"),
        ("not_a_robot", "root element is <sdf>"),
        ("three_joints", "exactly two revolute or continuous joints"),
        ("prismatic_elbow", "'elbow' \\(prismatic\\)"),
        ("nonparallel_axes", "joint axes are not parallel"),
        ("zero_mass", "non-positive mass"),
        ("negative_mass", "negative mass"),
        ("negative_inertia", "negative moment of inertia"),
        ("zero_axis_inertia", "non-positive moment of inertia"),
        ("invalid_inertia_tensor", "physically invalid inertia"),
        ("shoulder_actuated", "exactly one actuated joint, the elbow"),
        ("not_serial", "not in series"),
        ("revolute_without_limits", "does not specify limits"),
    ],
)
def test_bad_urdfs_are_one_line_input_errors(fixture, message, capfd):
    with pytest.raises(InputError, match=message) as caught:
        PinocchioAcrobot.from_urdf(DATA / f"{fixture}.urdf")
    assert "\n" not in str(caught.value)
    captured = capfd.readouterr()
    assert captured.err == "" and captured.out == ""  # urdfdom's own messages are captured

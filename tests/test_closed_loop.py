"""Closed-loop runs in Drake diagrams: both treatments, Drake vs solve_ivp, the exact error dynamics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from qtoolkit.control.quotient import QuotientControllerSpec
from qtoolkit.core.conventions import BUNDLED_URDF_MAP, DRAKE_THETA_MAP, JointAngleMap
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import ANGLE_TREATMENTS, QuotientLaw
from qtoolkit.robots.drake_adapter import drake_acrobot_urdf_path
from qtoolkit.robots.pinocchio_acrobot import PinocchioAcrobot
from qtoolkit.robots.registry import (
    PLANT_NAMES,
    bundled_urdf_path,
    named_plant,
    plant_from_params,
    plant_from_urdf,
)
from qtoolkit.sim.reference import (
    cross_validate,
    integrate_reference,
    reference_for,
    scalar_xdot,
)
from qtoolkit.sim.run_files import check_run_file, write_run
from qtoolkit.sim.simulation import simulate_closed_loop

DATA = Path(__file__).parent / "data"
BUNDLED_URDF_PATH = bundled_urdf_path("acrobot")

GAINS = (10.0, 1.0, 1.0, 1.0)
#: A state 0.05 rad from the upright: the run settles with |u| < 100 N·m and no wrap crossing.
#: (From 0.1 rad the law already swings the arm through ±π with |u| in the thousands of N·m.)
NEAR_UPRIGHT = (0.05, -0.03, 0.02, 0.0)


@pytest.fixture(scope="module")
def table1():
    return named_plant("table1")


@pytest.mark.parametrize("name", PLANT_NAMES)
def test_named_plants(name):
    plant = named_plant(name)
    assert plant.kind == "acrobot_plant" and plant.joint_map == DRAKE_THETA_MAP
    assert (plant.params.b1 > 0) == (name == "drake")


def test_unknown_plant_is_input_error():
    with pytest.raises(InputError, match="unknown plant"):
        named_plant("pendubot")


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_short_run_agrees_with_solve_ivp(table1, angles):
    controller = QuotientControllerSpec(table1.params, GAINS, angles=angles)
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=NEAR_UPRIGHT, duration=2.0)
    assert run.status == "ok" and run.message == ""
    assert run.t[0] == 0.0 and run.t[-1] == pytest.approx(2.0)
    assert run.x.shape == (len(run.t), 4) and run.u.shape == run.t.shape
    np.testing.assert_allclose(run.x[0], NEAR_UPRIGHT, atol=1e-15)
    np.testing.assert_allclose(run.u, controller.torque_paper(run.x), rtol=1e-9, atol=1e-9)
    assert run.extras["angles"] == angles and "runge_kutta3" in run.integrator and "accuracy 1e-09" in run.integrator
    reference = reference_for(run, plant=table1, controller=controller)
    validation = cross_validate(run, reference)
    # Drake RK3 at accuracy 1e-9 vs DOP853 at 1e-10 over 2 s of a smooth, contracting motion
    # (measured: 2.3e-9).
    assert validation.max_deviation < 1e-7
    assert validation.agree


def test_reference_field_equals_model(table1):
    from qtoolkit.model.dynamics import AcrobotModel

    params = AcrobotParams.drake_default()  # with damping
    model = AcrobotModel(params)
    xdot = scalar_xdot(params)
    rng = np.random.default_rng(7)
    for x, u in zip(rng.uniform(-4, 4, (20, 4)), rng.uniform(-10, 10, 20)):
        np.testing.assert_allclose(xdot(*x, u), model.xdot(x, u), rtol=1e-12, atol=1e-12)


def _error_decay(run, law, index, gain):
    errors = law.errors(run.x)[:, index]
    predicted = errors[0] * np.exp(-gain * run.t)
    return errors, predicted


def test_e3_decays_exactly(table1):
    law = QuotientLaw(table1.params, (10.0, 1.0, 2.0, 3.0), angles="unwrapped")
    controller = QuotientControllerSpec(table1.params, law.gains, angles="unwrapped")
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=NEAR_UPRIGHT, duration=1.5)
    errors, predicted = _error_decay(run, law, 2, law.gains[3])
    assert abs(errors[0]) > 1e-2
    # ė3 = −k4 e3 holds exactly by construction; the residual is integration error (accuracy 1e-9).
    np.testing.assert_allclose(errors, predicted, rtol=0, atol=1e-6 * abs(errors[0]))


def test_e2_decays_exactly_when_e3_starts_at_zero(table1):
    law = QuotientLaw(table1.params, (10.0, 1.0, 2.0, 3.0), angles="unwrapped")
    x1, x2, x3 = NEAR_UPRIGHT[:3]
    # e3 = z4 − z4d is monotone in x4 near here: solve e3(x1, x2, x3, x4) = 0 for x4.
    x4 = brentq(lambda value: law.errors([x1, x2, x3, value])[2], -20.0, 20.0, xtol=1e-14)
    x0 = np.array([x1, x2, x3, x4])
    assert abs(law.errors(x0)[2]) < 1e-10
    controller = QuotientControllerSpec(table1.params, law.gains, angles="unwrapped")
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=x0, duration=1.5)
    errors, predicted = _error_decay(run, law, 1, law.gains[2])
    assert abs(errors[0]) > 1e-2
    # With e3 ≡ 0, ė2 = −k3 e2 exactly (Corollary 1); residual again integration error.
    np.testing.assert_allclose(errors, predicted, rtol=0, atol=1e-6 * abs(errors[0]))


def test_e2_e3_zero_is_invariant_but_e1_decay_is_only_approximate(table1):
    """y3d comes from a linearisation, so ė1 = −k2 e1 fails away from the origin even with e2 = e3 = 0."""
    law = QuotientLaw(table1.params, GAINS, angles="unwrapped")
    controller = QuotientControllerSpec(table1.params, GAINS, angles="unwrapped")
    x1, x3 = 0.2, 0.0
    x2, x4 = fsolve(lambda unknown: law.errors([x1, unknown[0], x3, unknown[1]])[1:], [0.0, 0.0], xtol=1e-12)
    x0 = np.array([x1, x2, x3, x4])
    assert np.max(np.abs(law.errors(x0)[1:])) < 1e-12
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=x0, duration=1.0)
    errors, predicted = _error_decay(run, law, 0, GAINS[1])
    # e2 = e3 = 0 is invariant (both error equations are exact): only integration error remains.
    assert np.max(np.abs(law.errors(run.x)[:, 1:])) < 1e-9
    # ... while e1 leaves e1(0) exp(−k2 t) by far more than the integration error (~1e-9 relative).
    assert np.max(np.abs(errors - predicted)) > 1e-3 * abs(errors[0])


@pytest.mark.parametrize(
    "urdf, joint_map, params",
    [
        (drake_acrobot_urdf_path(), DRAKE_THETA_MAP, AcrobotParams.drake_default()),
        (BUNDLED_URDF_PATH, BUNDLED_URDF_MAP, AcrobotParams.table1()),
    ],
    ids=["drake_urdf", "bundled_urdf"],
)
def test_multibody_plant_matches_acrobot_plant(urdf, joint_map, params):
    plant = plant_from_urdf(urdf)
    assert plant.kind == "multibody" and plant.joint_map == joint_map
    np.testing.assert_allclose(list(plant.params.as_dict().values()), list(params.as_dict().values()), rtol=1e-12)
    controller = QuotientControllerSpec(params, GAINS, angles="unwrapped")
    multibody = simulate_closed_loop(plant=plant, controller=controller, x0_paper=NEAR_UPRIGHT, duration=1.0)
    acrobot = simulate_closed_loop(plant=plant_from_params(params, name="p"), controller=controller, x0_paper=NEAR_UPRIGHT, duration=1.0)
    assert multibody.status == "ok"
    # Two plants of the same dynamics, each integrated at accuracy 1e-9.
    np.testing.assert_allclose(multibody.x, acrobot.x, atol=1e-6)


def test_mirrored_joint_map_is_refused_by_identification():
    wrong = JointAngleMap(sign=(1.0, 1.0), offset=(0.0, 0.0))  # Drake's URDF hangs at zero
    with pytest.raises(InputError, match="not an acrobot"):
        plant_from_urdf(drake_acrobot_urdf_path(), joint_map=wrong)


class ElbowRateDamper:
    """u = −x4 [N·m per rad/s]: a ControllerSpec that works on any plant (Drake θ4 = x4)."""

    name = "elbow_rate_damper"

    def make_system(self):
        from pydrake.systems.primitives import MatrixGain

        return MatrixGain(np.array([[0.0, 0.0, 0.0, -1.0]]))

    def torque_paper(self, x):
        return -np.asarray(x)[..., 3]


def test_flipped_elbow_urdf_plant_takes_the_torque_with_the_joint_sign():
    """An elbow axis pointing the other way: the plant gets the elbow joint torque −u, and the
    MultibodyPlant then follows the paper's model with the identified parameters."""
    path = DATA / "flipped_elbow.urdf"
    plant = plant_from_urdf(path)
    identified = PinocchioAcrobot.from_urdf(path)
    assert plant.joint_map == identified.angle_map and plant.joint_map.sign == (1.0, -1.0)
    assert plant.params == identified.params
    # The quotient law is undefined for these links; any state feedback shows the torque's sign.
    controller = ElbowRateDamper()
    multibody = simulate_closed_loop(plant=plant, controller=controller, x0_paper=NEAR_UPRIGHT, duration=1.0)
    acrobot = simulate_closed_loop(plant=plant_from_params(plant.params, name="p"), controller=controller,
                                   x0_paper=NEAR_UPRIGHT, duration=1.0)
    assert multibody.status == "ok"
    # Two plants of the same dynamics, each integrated at accuracy 1e-9.
    np.testing.assert_allclose(multibody.x, acrobot.x, atol=1e-6)


def test_torque_limit_saturates(table1):
    controller = QuotientControllerSpec(table1.params, GAINS, angles="wrapped")
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=(np.pi, 0, 0, 0), duration=0.5, torque_limit=20.0)
    assert run.torque_limit == 20.0
    assert np.max(np.abs(run.u)) <= 20.0
    assert np.max(np.abs(controller.torque_paper(run.x))) > 20.0


def test_diverging_run_keeps_partial_log(table1):
    controller = QuotientControllerSpec(table1.params, GAINS, angles="unwrapped")
    # Explicit Euler at 0.01 s cannot follow the swing-up's 100 rad/s transients.
    run = simulate_closed_loop(
        plant=table1, controller=controller, x0_paper=(np.pi, 0, 0, 0), duration=5.0, integrator="explicit_euler"
    )
    assert run.status == "diverged" and "t =" in run.message
    assert 0.0 < run.t[-1] < 5.0 and len(run.t) > 10
    assert np.max(np.abs(run.x[-1])) > 1e4
    assert "fixed step" in run.integrator


@pytest.mark.parametrize(
    "options, message",
    [
        ({"x0_paper": (np.nan, 0, 0, 0)}, "finite"),
        ({"x0_paper": (0, 0, 0)}, "4 components"),
        ({"duration": -1.0}, "duration"),
        ({"integrator": "leapfrog"}, "unknown integrator"),
        ({"torque_limit": 0.0}, "torque limit"),
    ],
)
def test_bad_simulation_input(table1, options, message):
    controller = QuotientControllerSpec(table1.params, GAINS, angles="unwrapped")
    arguments = {"plant": table1, "controller": controller, "x0_paper": NEAR_UPRIGHT, "duration": 1.0, **options}
    with pytest.raises(InputError, match=message):
        simulate_closed_loop(**arguments)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_write_run_round_trip(tmp_path, table1, suffix):
    controller = QuotientControllerSpec(table1.params, GAINS, angles="unwrapped")
    run = integrate_reference(params=table1.params, controller=controller, x0_paper=NEAR_UPRIGHT, duration=0.2)
    path = write_run(run, tmp_path / f"run{suffix}", metadata={"x0": list(NEAR_UPRIGHT)})
    if suffix == ".npz":
        data = np.load(path)
        t, x, u = data["t"], data["x"], data["u"]
    else:
        table = _read_csv(path)
        t, x, u = table[:, 0], table[:, 1:5], table[:, 5]
    np.testing.assert_array_equal(t, run.t)
    np.testing.assert_array_equal(x, run.x)
    np.testing.assert_array_equal(u, run.u)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def _read_csv(path):
    lines = [line for line in path.read_text(encoding="utf-8").splitlines() if not line.startswith("#")]
    return np.array([[float(value) for value in line.split(",")] for line in lines[1:]])


def test_run_file_suffix_checked(tmp_path):
    with pytest.raises(InputError, match="must end in"):
        check_run_file(tmp_path / "run.txt")
    with pytest.raises(InputError, match="does not exist"):
        check_run_file(tmp_path / "missing" / "run.csv")


@pytest.mark.parametrize("angles", ANGLE_TREATMENTS)
def test_wrap_crossing_located_and_jump_measured(table1, angles):
    from qtoolkit.studies.paper_runs.crossings import (
        LIMIT_OFFSET,
        locate_wrap_crossings,
    )

    controller = QuotientControllerSpec(table1.params, GAINS, angles=angles)
    # From hanging, x2 passes π within 0.4 s (measured: t ≈ 0.31 s).
    run = simulate_closed_loop(plant=table1, controller=controller, x0_paper=(np.pi, 0, 0, 0), duration=0.4)
    crossings = locate_wrap_crossings(run, params=table1.params, controller=controller)
    assert len(crossings) >= 1
    first = crossings[0]
    index = int(first.angle[1]) - 1
    assert first.state[index] == pytest.approx(first.level, abs=1e-9)
    assert (first.level / np.pi) % 2 == pytest.approx(1.0)  # an odd multiple of π
    law = controller.law
    slope_bound = 1e6  # N·m/rad: far above the law's slope on this run (~1e5)
    if angles == "unwrapped":
        # Continuous ζ, no wrapping: the one-sided limits differ only by the 2·LIMIT_OFFSET step.
        assert abs(first.jump) < 2 * LIMIT_OFFSET * slope_bound
    else:
        # The wrapped law jumps: at x2 = ±π the principal branch of ζ jumps by its period increment.
        assert abs(first.jump) > 1.0
    assert first.u_before == pytest.approx(float(law.torque(np.where(np.arange(4) == index, first.level - first.direction * LIMIT_OFFSET, first.state))), rel=1e-12)

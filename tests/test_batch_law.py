"""The batch kernel's law and plant equal the toolkit's numpy ones, Drake's LeafSystem and the Spong law.

Everything here goes through the compiled kernel module's own code: the lane code
(:func:`qtoolkit.studies.batch.simulator.closed_loop_rates` → ``closed_loop_rates_many`` →
``_closed_loop_rates``) the simulations run, and its inlined building blocks (polynomial sin, cos,
atan, the angle wrap, the noise draws), compiled here into small test functions.
"""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.core.conventions import paper_to_drake_theta, wrap_angle
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import QuotientLaw
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.studies.batch.codegen import KERNEL_FAMILIES, kernel_module
from qtoolkit.studies.batch.simulator import (
    closed_loop_rates,
    plant_parameter_row,
    quotient_controller_parameters,
    spong_controller_parameters,
)

TABLE1 = AcrobotParams.table1()
PAPER_GAINS = (10.0, 1.0, 1.0, 1.0)
# The law reaches ~1e5 N·m and is a long chain of products and quotients; the batch code evaluates
# it with a different operation order (common subexpressions, polynomial sin/cos/atan within a few
# ulp). Measured agreement is ~1e-13 relative; 1e-11 relative (of max(1, |u|)) is two orders of
# margin, while any wrong term would show at O(1).
LAW_TOLERANCE = 1e-11


def _random_states(count: int, seed: int, *, angle_scale: float = 12.0, rate_scale: float = 20.0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-angle_scale, angle_scale, (count, 2)), rng.uniform(-rate_scale, rate_scale, (count, 2))])


def _relative_error(value, reference):
    return np.max(np.abs(value - reference) / np.maximum(1.0, np.abs(reference)))


# -- the polynomial elementary functions ------------------------------------------------------------


@pytest.fixture(scope="module")
def elementary_functions():
    """(sin, cos, atan, wrap) of many values by the kernel's inlined ``_sincos``, ``_atan`` and
    ``_wrap_angle``, compiled with the kernel's flags."""
    from numba import njit

    module = kernel_module("quotient_wrapped")
    sincos, atan, wrap = module._sincos, module._atan, module._wrap_angle

    @njit(error_model="numpy", fastmath=module.FASTMATH)
    def evaluate(values):
        out = np.empty((values.shape[0], 4))
        for index in range(values.shape[0]):
            sine, cosine = sincos(values[index])
            out[index, 0] = sine
            out[index, 1] = cosine
            out[index, 2] = atan(values[index])
            out[index, 3] = wrap(values[index])
        return out

    return evaluate


@pytest.fixture(scope="module")
def normal_draws():
    """The kernel's counter-based normal draws ``_normal(key, counter)`` for one key."""
    from numba import njit

    normal = kernel_module("quotient_unwrapped")._normal

    @njit
    def draws(key, counters):
        out = np.empty(counters.shape[0])
        for index in range(counters.shape[0]):
            out[index] = normal(key, counters[index])
        return out

    return draws


@pytest.mark.parametrize("scale", [1.0, 100.0, 1e4])
def test_sincos_within_one_ulp_of_numpy(elementary_functions, scale):
    values = np.random.default_rng(1).uniform(-scale, scale, 100_000)
    out = elementary_functions(values)
    # One ulp of 1.0 (2.2e-16), up to |x| = 1e4 (the divergence bound).
    np.testing.assert_allclose(out[:, 0], np.sin(values), rtol=0, atol=np.spacing(1.0))
    np.testing.assert_allclose(out[:, 1], np.cos(values), rtol=0, atol=np.spacing(1.0))


def test_atan_within_a_few_ulp_of_numpy(elementary_functions):
    rng = np.random.default_rng(2)
    values = rng.standard_normal(100_000) * 10.0 ** rng.uniform(-6, 6, 100_000)
    out = elementary_functions(values)[:, 2]
    reference = np.arctan(values)
    # Octant reduction (one division) and the series: measured ≤ 3 ulp of the result.
    assert np.max(np.abs(out - reference) / np.spacing(np.abs(reference))) <= 8


def test_atan_within_four_ulp_of_libm_on_a_dense_grid(elementary_functions):
    """Every 1e-5 on [−8, 8] (each octant boundary tan((2k − 1)π/16) crossed at that resolution),
    plus the doubles next to the boundaries, against libm's atan (math.atan)."""
    import math

    boundaries = np.tan((2 * np.arange(1, 5) - 1) * np.pi / 16)
    near = np.concatenate([np.nextafter(boundaries, 0.0), boundaries, np.nextafter(boundaries, np.inf)])
    values = np.concatenate([np.linspace(-8.0, 8.0, 1_600_001), near, -near])
    out = elementary_functions(values)[:, 2]
    reference = np.array([math.atan(value) for value in values])
    # Measured 3 ulp at most; 4 ulp (about 9e-16 rad near π/2) is the bound.
    ulps = np.abs(out - reference) / np.spacing(np.maximum(np.abs(reference), np.finfo(float).tiny))
    assert np.max(ulps) <= 4


def test_elementary_functions_propagate_non_finite_values(elementary_functions):
    out = elementary_functions(np.array([np.nan, np.inf, -np.inf]))
    assert np.all(np.isnan(out[0]))
    assert np.all(np.isnan(out[1:, :2]))
    np.testing.assert_allclose(out[1:, 2], [np.pi / 2, -np.pi / 2], rtol=0, atol=1e-16)


def test_wrap_is_exactly_the_conventions_formula(elementary_functions):
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.uniform(-60, 60, 50_000), np.pi * np.arange(-7, 8), [0.0, -0.0, 1e-300, 2e4]])
    out = elementary_functions(values)[:, 3]
    np.testing.assert_array_equal(out, wrap_angle(values))


# -- the quotient law and the plant ----------------------------------------------------------------


@pytest.mark.parametrize("angles", ["unwrapped", "wrapped"])
def test_quotient_law_equals_numpy_law(angles):
    states = _random_states(4000, 10)
    _, torque = closed_loop_rates(
        f"quotient_{angles}", states, plant_parameters=plant_parameter_row(TABLE1),
        controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS),
    )
    reference = QuotientLaw(TABLE1, PAPER_GAINS, angles=angles).torque(states)
    assert _relative_error(torque, reference) < LAW_TOLERANCE


@pytest.mark.parametrize("angles", ["unwrapped", "wrapped"])
def test_quotient_law_with_gains_per_run(angles):
    rng = np.random.default_rng(11)
    states = _random_states(400, 12)
    gains = np.exp(rng.uniform(np.log(0.1), np.log(50.0), (400, 4)))
    _, torque = closed_loop_rates(
        f"quotient_{angles}", states, plant_parameters=plant_parameter_row(TABLE1),
        controller_parameters=quotient_controller_parameters(TABLE1, gains),
    )
    reference = np.array([QuotientLaw(TABLE1, k, angles=angles).torque(x) for k, x in zip(gains, states)])
    assert _relative_error(torque, reference) < LAW_TOLERANCE


def test_plant_rates_with_parameters_per_run_equal_the_model():
    rng = np.random.default_rng(13)
    states = _random_states(300, 14)
    scales = rng.uniform(0.5, 1.5, (300, 7))
    plants = [
        TABLE1.replace(m1=TABLE1.m1 * s[0], m2=TABLE1.m2 * s[1], l1=TABLE1.l1 * s[2], lc2=TABLE1.lc2 * s[3],
                       I1=TABLE1.I1 * s[4], I2=TABLE1.I2 * s[5], b1=0.3 * s[6], b2=0.2 * s[6])
        for s in scales
    ]
    rates, torque = closed_loop_rates(
        "quotient_unwrapped", states, plant_parameters=np.array([plant_parameter_row(p) for p in plants]),
        controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS),
    )
    reference = np.array([AcrobotModel(p).xdot(x, u) for p, x, u in zip(plants, states, torque)])
    # ẋ reaches ~1e5 rad/s² at these states: relative 1e-12 of max(1, |ẋ|).
    assert _relative_error(rates, reference) < 1e-12


@pytest.mark.parametrize("limit", [5.0, 200.0])
def test_torque_limit_clips_the_law(limit):
    states = _random_states(500, 15)
    _, raw = closed_loop_rates("quotient_unwrapped", states, plant_parameters=plant_parameter_row(TABLE1),
                               controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS))
    rates, clipped = closed_loop_rates("quotient_unwrapped", states, plant_parameters=plant_parameter_row(TABLE1),
                                       controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS),
                                       torque_limits=limit)
    np.testing.assert_array_equal(clipped, np.clip(raw, -limit, limit))
    reference = AcrobotModel(TABLE1).xdot(states, clipped)
    assert _relative_error(rates, reference) < 1e-12


def test_nan_state_gives_nan_torque_even_when_limited():
    _, torque = closed_loop_rates("quotient_unwrapped", np.array([[np.nan, 0.0, 0.0, 0.0]]),
                                  plant_parameters=plant_parameter_row(TABLE1),
                                  controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS),
                                  torque_limits=20.0)
    assert np.isnan(torque[0])


# -- against Drake's LeafSystem and the toolkit's Spong law -----------------------------------------


@pytest.mark.parametrize("angles", ["unwrapped", "wrapped"])
def test_quotient_law_equals_drake_leaf_system(angles):
    drake_controller = pytest.importorskip("qtoolkit.control.quotient")
    spec = drake_controller.QuotientControllerSpec(TABLE1, PAPER_GAINS, angles=angles)
    system = spec.make_system()
    context = system.CreateDefaultContext()
    states = _random_states(300, 16)
    drake_torque = []
    for x in states:
        system.get_input_port(0).FixValue(context, paper_to_drake_theta(x))
        drake_torque.append(system.get_output_port(0).Eval(context)[0])
    _, torque = closed_loop_rates(f"quotient_{angles}", states, plant_parameters=plant_parameter_row(TABLE1),
                                  controller_parameters=quotient_controller_parameters(TABLE1, PAPER_GAINS))
    assert _relative_error(torque, np.array(drake_torque)) < LAW_TOLERANCE


def _spong_states(count: int, seed: int):
    """Half everywhere, half near the upright (where the LQR branch is active)."""
    rng = np.random.default_rng(seed)
    far = _random_states(count // 2, seed, angle_scale=9.0, rate_scale=8.0)
    near = rng.normal(0.0, 0.05, (count - count // 2, 4)) + rng.integers(-2, 3, (count - count // 2, 1)) * np.array(
        [2 * np.pi, 0, 0, 0])
    return np.vstack([far, near])


@pytest.mark.parametrize("design", ["table1", "drake_default"])
def test_spong_law_equals_the_reimplementation(design):
    spong = pytest.importorskip("qtoolkit.control.spong")
    params = TABLE1 if design == "table1" else AcrobotParams.drake_default()
    controller = spong.SpongControllerParameters.drake_default()
    law = spong.SpongLaw(params, controller)
    states = _spong_states(4000, 17)
    theta = paper_to_drake_theta(states)
    cost = law.balancing_cost_theta(theta)
    # A state within rounding of the switching threshold could take either branch in either code.
    clear = np.abs(cost - controller.balancing_threshold) > 1e-9 * controller.balancing_threshold
    _, torque = closed_loop_rates("spong", states, plant_parameters=plant_parameter_row(params),
                                  controller_parameters=spong_controller_parameters(params, controller))
    reference = law.torque_paper(states)
    assert np.mean(law.balancing_theta(theta)) > 0.1  # both branches are exercised
    assert np.mean(np.abs(reference) == controller.torque_bound) > 0.1  # and the saturation
    # |u| ≤ 20 N·m; the swing-up branch subtracts terms of ~1e3 N·m at the fast states: 1e-10 N·m.
    np.testing.assert_allclose(torque[clear], reference[clear], rtol=0, atol=1e-10)


def test_noise_draws_are_standard_normal_and_reproducible(normal_draws):
    counters = np.arange(200_000, dtype=np.int64)
    draws = normal_draws(np.uint64(123456789), counters)
    np.testing.assert_array_equal(draws, normal_draws(np.uint64(123456789), counters))
    # 2e5 draws: standard error of the mean 2.2e-3 and of the variance 3.2e-3; 0.015 is ~5 of them.
    assert abs(np.mean(draws)) < 0.015
    assert abs(np.var(draws) - 1.0) < 0.015
    other = normal_draws(np.uint64(123456790), counters[:1000])
    assert abs(np.corrcoef(draws[:1000], other)[0, 1]) < 0.15  # different keys, unrelated streams


@pytest.mark.parametrize("family", KERNEL_FAMILIES)
def test_kernel_modules_are_cached_outside_the_repository(family):
    from pathlib import Path

    module = kernel_module(family)
    repository = Path(__file__).resolve().parents[1]
    source = Path(module.__file__).resolve()
    assert repository / ".venv" in source.parents or repository not in source.parents
    assert module.FAMILY == family


@pytest.mark.parametrize("gains", [(10.0, 1.0, 1.0, 1.0), (3.0, 0.5, 2.0, 7.0)])
def test_complex_step_jacobian_equals_the_exact_linearisation(gains):
    """The gain search's fast Jacobian against the exact one of the eigenvalue check (rational arithmetic)."""
    eigen = pytest.importorskip("qtoolkit.checks.eigenvalues")
    from qtoolkit.studies.batch.tune import upright_jacobian

    fast = upright_jacobian(TABLE1, np.array(gains))[0]
    exact = eigen.analytic_jacobian(TABLE1, gains)
    # Complex step has no subtraction error: agreement to rounding of entries up to ~400.
    np.testing.assert_allclose(fast, exact, rtol=1e-12, atol=1e-12 * np.max(np.abs(exact)))

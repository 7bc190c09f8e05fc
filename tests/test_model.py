"""The derived model: mechanical properties, energy, and the lumped structure of the derivation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from qtoolkit.core import notation
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_expressions
from qtoolkit.model.dynamics import AcrobotModel

PARAMETER_SETS = {
    "table1": AcrobotParams.table1(),
    "drake_default": AcrobotParams.drake_default(),
}


def random_states(count: int, seed: int) -> np.ndarray:
    states, _ = sample_paper_states(count, seed=seed, rate_scale=3.0, rates="normal")
    return states


@pytest.fixture(scope="module", params=list(PARAMETER_SETS))
def model(request) -> AcrobotModel:
    return AcrobotModel(PARAMETER_SETS[request.param])


def test_mass_matrix_is_symmetric_positive_definite(model):
    mass = model.mass_matrix(random_states(500, seed=1)[:, :2])
    np.testing.assert_array_equal(mass, np.swapaxes(mass, -1, -2))
    assert np.all(np.linalg.eigvalsh(mass) > 0)


def test_mass_matrix_rate_minus_twice_coriolis_is_skew_symmetric(model):
    x = random_states(500, seed=2)
    skew = model.mass_matrix_rate(x) - 2 * model.coriolis_matrix(x)
    scale = np.max(np.abs(model.mass_matrix_rate(x)))
    np.testing.assert_allclose(skew + np.swapaxes(skew, -1, -2), 0.0, atol=1e-13 * scale)


def test_mass_matrix_rate_is_the_time_derivative_of_the_mass_matrix(model):
    x = random_states(50, seed=3)
    step = 1e-6
    forward = model.mass_matrix(x[:, :2] + step * x[:, 2:])
    backward = model.mass_matrix(x[:, :2] - step * x[:, 2:])
    # Central differences: truncation ~ step² |M'''| |q̇|³ ≈ 1e-10 for rates of a few rad/s.
    np.testing.assert_allclose(model.mass_matrix_rate(x), (forward - backward) / (2 * step), atol=1e-7)


def test_bias_is_the_coriolis_matrix_times_the_rates(model):
    x = random_states(200, seed=4)
    np.testing.assert_allclose(
        model.bias(x), np.einsum("...ij,...j->...i", model.coriolis_matrix(x), x[:, 2:]), rtol=1e-13, atol=1e-13
    )


def test_equations_of_motion_are_assembled_from_the_terms(model):
    x = random_states(200, seed=5)
    u = np.random.default_rng(6).normal(size=200)
    mass = model.mass_matrix(x[:, :2])
    rhs = -model.bias(x) - model.gravity(x[:, :2]) - model.damping_torque(x) + np.stack([0 * u, u], axis=-1)
    accelerations = np.linalg.solve(mass, rhs[..., None])[..., 0]
    xdot = model.xdot(x, u)
    np.testing.assert_allclose(xdot[:, :2], x[:, 2:], rtol=0, atol=0)
    np.testing.assert_allclose(xdot[:, 2:], accelerations, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(xdot, model.f(x) + model.g(x) * u[:, None], rtol=1e-14, atol=1e-14)


def test_gravity_is_the_gradient_of_the_potential_energy(model):
    q = random_states(100, seed=7)[:, :2]
    step = 1e-6
    gradient = np.stack(
        [
            (model.potential_energy(q + step * unit) - model.potential_energy(q - step * unit)) / (2 * step)
            for unit in np.eye(2)
        ],
        axis=-1,
    )
    # Central differences of V (|V| ~ 50 J): rounding ~ 1e-16 · 50 / 1e-6 ≈ 1e-8.
    np.testing.assert_allclose(model.gravity(q), gradient, atol=1e-7)


def test_vectorised_over_leading_axes(model):
    x = random_states(12, seed=8).reshape(3, 4, 4)
    assert model.f(x).shape == (3, 4, 4)
    assert model.g(x).shape == (3, 4, 4)
    assert model.mass_matrix(x[..., :2]).shape == (3, 4, 2, 2)
    assert model.xdot(x, np.zeros((3, 4))).shape == (3, 4, 4)
    np.testing.assert_array_equal(model.f(x)[1, 2], model.f(x[1, 2]))


@pytest.mark.parametrize("name", list(PARAMETER_SETS))
def test_energy_is_conserved_without_input_and_damping(name):
    model = AcrobotModel(PARAMETER_SETS[name].replace(b1=0.0, b2=0.0))
    initial = np.array([2.0, -1.0, 1.5, -2.5])
    solution = solve_ivp(
        lambda t, x: model.xdot(x, 0.0), (0.0, 10.0), initial, method="DOP853", rtol=1e-12, atol=1e-12,
        dense_output=False, t_eval=np.linspace(0.0, 10.0, 101),
    )
    assert solution.success
    energy = model.total_energy(solution.y.T)
    # DOP853 at rtol = atol = 1e-12 over 10 s of chaotic motion: drift of order 1e-10 · |E| scale.
    scale = np.max(np.abs(model.kinetic_energy(solution.y.T))) + np.max(np.abs(model.potential_energy(solution.y.T[:, :2])))
    np.testing.assert_allclose(energy, energy[0], atol=1e-8 * scale)


@pytest.mark.parametrize("name", list(PARAMETER_SETS))
def test_power_balance_with_input_and_damping(name):
    params = PARAMETER_SETS[name].replace(b1=0.3, b2=0.2)
    model = AcrobotModel(params)
    x = random_states(50, seed=9)
    u = np.random.default_rng(10).normal(size=50)
    xdot = model.xdot(x, u)
    step = 1e-6
    energy_rate = (model.total_energy(x + step * xdot) - model.total_energy(x - step * xdot)) / (2 * step)
    expected = u * x[:, 3] - params.b1 * x[:, 2] ** 2 - params.b2 * x[:, 3] ** 2
    # dE/dt by central differences along ẋ: rounding ~ 1e-16 · |E| / step ≈ 1e-8 W.
    np.testing.assert_allclose(energy_rate, expected, atol=1e-6)


def test_lumped_structure_residual_is_zero():
    # M_physical − M_lumped(c) and V_physical − V_lumped(c), with c identified, simplify to 0.
    constants = derivation.identify_lumped_constants()
    physical = derivation.derive_physical()
    mass_residual = (physical.mass_matrix - derivation.lumped_mass_matrix().subs(constants)).applyfunc(
        lambda entry: sp.simplify(sp.expand(entry))
    )
    potential_residual = sp.simplify(
        sp.expand_trig(physical.potential_energy - derivation.lumped_potential_energy().subs(constants))
    )
    assert mass_residual == sp.zeros(2, 2)
    assert potential_residual == 0


@pytest.mark.parametrize("name", list(PARAMETER_SETS))
def test_lumped_constants_equal_the_symbolic_identification(name):
    params = PARAMETER_SETS[name]
    values = {symbol: getattr(params, str(symbol)) for symbol in notation.PHYSICAL}
    identified = derivation.identify_lumped_constants()
    expected = [float(identified[symbol].subs(values)) for symbol in notation.LUMPED]
    np.testing.assert_allclose(list(params.lumped_constants()), expected, rtol=1e-15)


@pytest.mark.parametrize("name", list(PARAMETER_SETS))
def test_lumped_derivation_equals_the_physical_one_numerically(name):
    params = PARAMETER_SETS[name]
    lumped = derivation.derive_lumped()
    c = params.lumped_constants()
    arguments = (*notation.STATE, *derivation.LUMPED_PARAMETERS)
    f_lumped = compile_expressions(list(lumped.f), arguments)
    x = random_states(100, seed=11)
    values = f_lumped(*x.T, *c, params.g, params.b1, params.b2)
    np.testing.assert_allclose(values, AcrobotModel(params).f(x), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("state", [(0.0, 0.0, 0.0, 0.0), (np.pi, 0.0, 0.0, 0.0), (0.0, np.pi, 0.0, 0.0), (np.pi, np.pi, 0.0, 0.0)])
def test_the_four_configurations_with_links_vertical_are_equilibria(state):
    model = AcrobotModel(AcrobotParams.table1())
    np.testing.assert_allclose(model.f(np.array(state)), 0.0, atol=1e-13)

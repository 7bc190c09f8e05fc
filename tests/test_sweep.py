"""Each step of the recomputed forward sweep (qtoolkit.method.sweep) verified against the dynamics.

The "dynamics" are the toolkit's physical model (AcrobotModel, from the Lagrangian in m, l, I)
and, independently, Drake's AcrobotPlant; the sweep itself runs on the lumped model in c1…c5.
Rates are compared by the chain rule at seeded random states; the sweep's expressions are exact,
so agreement is to rounding (atol=1e-10 on quantities of order 1–100).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.notation import (
    Y, Z, Zeta, c1, c2, c3, c4, c5, g, u, x1, x2, x3, x4, y3, z1, z2, z3, z4, zeta_integrand,
)
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.method.sweep import forward_sweep, tidy
from qtoolkit.method.zeta import zeta_expression
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_plain
from qtoolkit.model.dynamics import AcrobotModel

X = notation.STATE
PARAMETER_SETS = {
    "table1": AcrobotParams.table1(),
    "drake_default_undamped": AcrobotParams.drake_default().replace(b1=0.0, b2=0.0),
}
SAMPLES = 64


@lru_cache(maxsize=None)
def _lambdified(expression: sp.Expr):
    closed = expression.replace(
        lambda node: isinstance(node, Zeta), lambda node: zeta_expression(*node.args, branch="continuous")
    )
    symbols = tuple(sorted(closed.free_symbols, key=str))
    return symbols, compile_plain(symbols, closed, backend="numpy", cse=False)


def numeric(expression: sp.Expr, values: dict) -> np.ndarray:
    symbols, function = _lambdified(sp.sympify(expression))
    return np.broadcast_to(np.asarray(function(*(values[s] for s in symbols)), dtype=float), (SAMPLES,))


@pytest.fixture(params=sorted(PARAMETER_SETS), scope="module")
def setting(request):
    params = PARAMETER_SETS[request.param]
    states, rng = sample_paper_states(SAMPLES, seed=11, rate_scale=2.0, rates="uniform")
    inputs = rng.uniform(-5.0, 5.0, SAMPLES)
    values = dict(zip((c1, c2, c3, c4, c5, g), (*params.lumped_constants(), params.g)))
    values.update(zip(X, states.T))
    values[u] = inputs
    model = AcrobotModel(params)
    return params, model, states, inputs, values


def chain_rule(expression: sp.Expr, values: dict, xdot: np.ndarray) -> np.ndarray:
    """d/dt expression(x) = Σ ∂expression/∂x_i ẋ_i, numerically."""
    return sum(numeric(sp.diff(expression, state), values) * xdot[:, index] for index, state in enumerate(X))


def with_coordinates(values: dict, symbols, columns) -> dict:
    updated = dict(values)
    updated.update(zip(symbols, columns))
    return updated


def test_first_subsidiary_invariants_annihilate_g_symbolically():
    first = forward_sweep().first
    g_field = derivation.derive_lumped().g
    for invariant in first.subsidiary.invariants:
        assert tidy((sp.Matrix([invariant]).jacobian(sp.Matrix(X)) * g_field)[0]) == 0


def test_phi_annihilates_the_physical_input_field(setting):
    _, model, states, _, values = setting
    input_field = model.g(states)
    for component in forward_sweep().first.phi[:3]:
        np.testing.assert_allclose(chain_rule(component, values, input_field), 0.0, rtol=0, atol=1e-12)
    # ψ = x3 satisfies condition (2): its rate along g does not vanish.
    assert np.min(np.abs(chain_rule(forward_sweep().first.phi[3], values, input_field))) > 1e-3


def test_phi_inverse_round_trip(setting):
    _, _, states, _, values = setting
    first = forward_sweep().first
    z = [numeric(component, values) for component in first.phi]
    z_values = with_coordinates(values, Z, z)
    for index, state in enumerate(X):
        np.testing.assert_allclose(
            numeric(first.inverse[state], z_values), states[:, index], rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("row", range(4))
def test_first_reduction_rates_equal_the_chain_rule(setting, row):
    _, model, states, inputs, values = setting
    first = forward_sweep().first
    xdot = model.xdot(states, inputs)
    z_values = with_coordinates(values, Z, [numeric(component, values) for component in first.phi])
    transformed = numeric(first.f_z[row] + first.g_z[row] * u, z_values)
    np.testing.assert_allclose(transformed, chain_rule(first.phi[row], values, xdot), rtol=1e-10, atol=1e-10)


def test_first_reduction_rates_equal_drakes_acrobot_plant():
    from qtoolkit.robots.drake_adapter import DrakeAcrobotPlantEvaluator

    params = PARAMETER_SETS["table1"]
    states, rng = sample_paper_states(SAMPLES, seed=12, rate_scale=2.0, rates="uniform")
    inputs = rng.uniform(-5.0, 5.0, SAMPLES)
    xdot = DrakeAcrobotPlantEvaluator(params).xdot_paper(states, inputs)
    values = dict(zip((c1, c2, c3, c4, c5, g), (*params.lumped_constants(), params.g)))
    values.update(zip(X, states.T))
    values[u] = inputs
    first = forward_sweep().first
    z_values = with_coordinates(values, Z, [numeric(component, values) for component in first.phi])
    for row in range(4):
        np.testing.assert_allclose(
            numeric(first.f_z[row] + first.g_z[row] * u, z_values),
            chain_rule(first.phi[row], values, xdot),
            rtol=1e-10,
            atol=1e-10,
        )


def test_input_enters_only_the_representative():
    first = forward_sweep().first
    assert all(tidy(entry) == 0 for entry in first.g_z[:3])
    assert tidy(first.g_z[3]) != 0


def test_quotient_split_is_exact_and_affine():
    first = forward_sweep().first
    assert all(entry == 0 for entry in first.affine_residual)
    rebuilt = first.quotient_drift + first.quotient_input * z4
    assert all(tidy(entry) == 0 for entry in rebuilt - first.f_z[:3, 0])
    assert not any(entry.has(z4) for entry in (*first.quotient_drift, *first.quotient_input))


def test_second_subsidiary_invariants_annihilate_the_quotient_input():
    sweep = forward_sweep()
    jacobian = sweep.second.phi_z.jacobian(sp.Matrix([z1, z2, z3]))
    applied = jacobian * sweep.first.quotient_input
    assert tidy(applied[0]) == 0 and tidy(applied[1]) == 0
    assert tidy(applied[2]) != 0  # ψ = z2 satisfies condition (2)


def test_phi_z_inverse_round_trip():
    second = forward_sweep().second
    round_trip = second.phi_z.subs(second.inverse, simultaneous=True) - sp.Matrix(Y)
    assert all(sp.simplify(entry) == 0 for entry in round_trip)


@pytest.mark.parametrize("row", range(3))
def test_second_reduction_rates_equal_the_chain_rule(setting, row):
    _, model, states, inputs, values = setting
    sweep = forward_sweep()
    xdot = model.xdot(states, inputs)
    w = [numeric(component, values) for component in sweep.w_in_x]
    w_values = with_coordinates(values, (*Y, z4), w)
    rates = [*sweep.second.reduced, sweep.second.y3_drift + sweep.second.y3_input * z4]
    np.testing.assert_allclose(
        numeric(rates[row], w_values),
        chain_rule(sweep.second.y_in_x[row], values, xdot),
        rtol=1e-10,
        atol=1e-10,
    )


def test_reduced_rates_do_not_depend_on_the_representatives():
    second = forward_sweep().second
    for rate in second.reduced:
        assert not rate.has(z4)
    assert not second.y3_drift.has(z4) and not second.y3_input.has(z4)


def test_y_in_x_is_the_composition_of_both_diffeomorphisms():
    sweep = forward_sweep()
    composed = sweep.second.phi_z.subs(dict(zip((z1, z2, z3), sweep.first.phi[:3])), simultaneous=True)
    assert all(sp.expand(entry) == 0 for entry in composed - sweep.second.y_in_x)


def test_zeta_function_differentiates_to_its_integrand():
    assert sp.simplify(sp.diff(Zeta(y3, c1, c2, c3), y3) - zeta_integrand(y3, c1, c2, c3)) == 0
    assert Zeta(0, c1, c2, c3) == 0
    with pytest.raises(NotImplementedError):
        sp.diff(Zeta(y3, c1, c2, c3), c1)


def test_y2_is_the_momentum_conjugate_to_q1(setting):
    _, model, states, _, values = setting
    mass = model.mass_matrix(states[:, :2])
    momentum = np.einsum("nj,nj->n", mass[:, 0, :], states[:, 2:])
    y2_values = numeric(forward_sweep().second.y_in_x[1], values)
    np.testing.assert_allclose(y2_values, momentum, rtol=0, atol=1e-12)


def test_undamped_premise_is_used():
    from qtoolkit.method.sweep import undamped_lumped_fields

    f, g_field = undamped_lumped_fields()
    assert not (f.free_symbols | g_field.free_symbols) & {notation.b1, notation.b2}
    assert {x1, x2, x3, x4} <= f.free_symbols

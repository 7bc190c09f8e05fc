"""Closed-loop eigenvalues at the upright: exact, Drake Linearize and finite differences agree."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from qtoolkit.checks.eigenvalues import (
    analytic_jacobian,
    compare_eigenvalues,
    drake_jacobian,
    exact_eigenvalues,
    finite_difference_jacobian,
    hanging_closed_loop,
    paper_eigenvalue_claim,
)
from qtoolkit.checks.linearization import first_order_expansion, place_gains, symbolic_linearization
from qtoolkit.core.errors import InputError
from qtoolkit.core.notation import GAINS, Zeta, b1, b2, c1, c2, c3, c4, c5, g, x1, x2, x3, x4
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.zeta import zeta_expression
from qtoolkit.paper.section4 import GAINS_AS_PRINTED

TABLE1 = AcrobotParams.table1()
#: Gains with four distinct eigenvalues for Table I (M11(0) = c1 + c2 + 2c3 there).
DISTINCT_GAINS = (4.5, 1.5, 2.5, 3.5)


def test_first_order_expansion_matches_differentiation():
    expression = sp.sin(x1 + Zeta(x2, c1, c2, c3)) * x3**2 / (c4 + sp.cos(x2)) + g * x4 * sp.atan(x1 * x2 + 1)
    point = {x1: sp.Rational(1, 3), x2: sp.Rational(-1, 2), x3: sp.Integer(2), x4: sp.Rational(1, 5)}
    value, gradient = first_order_expansion(expression, point)
    values = {c1: sp.Rational(7, 3), c2: sp.Rational(8, 3), c3: 2, c4: 3, g: sp.Rational(981, 100)}

    def number(expr):
        closed = expr.subs(values).replace(lambda node: isinstance(node, Zeta), lambda node: zeta_expression(*node.args, branch="continuous"))
        return sp.N(closed, 30)

    for variable, entry in zip((x1, x2, x3, x4), gradient):
        assert number(entry - sp.diff(expression, variable).subs(point)) == pytest.approx(0, abs=1e-25)
    assert number(value - expression.subs(point)) == pytest.approx(0, abs=1e-25)


def test_closed_form_eigenvalues_match_numeric_characteristic_polynomial():
    linearization = symbolic_linearization()
    rng = np.random.default_rng(11)
    for _ in range(3):
        values = dict(zip((c1, c2, c3, c4, c5, g), rng.uniform(0.5, 3.0, 6)))
        values.update(zip(GAINS, rng.uniform(0.5, 5.0, 4)))
        matrix = np.array(linearization.jacobian.subs({b1: 0, b2: 0}).subs(values).evalf().tolist(), dtype=float)
        numeric = np.poly(matrix)
        closed = np.poly([complex(value.subs(values)) for value in linearization.eigenvalues]).real
        # Characteristic-polynomial coefficients are well conditioned in the entries (~1e-12 here).
        np.testing.assert_allclose(numeric, closed, rtol=1e-9, atol=1e-9)


def test_each_gain_sets_one_eigenvalue():
    linearization = symbolic_linearization()
    assert linearization.gain_of_factor == tuple(GAINS)
    for eigenvalue, gain in zip(linearization.eigenvalues, GAINS):
        assert eigenvalue.free_symbols & set(GAINS) == {gain}
        assert sp.diff(eigenvalue, gain).free_symbols <= {c1, c2, c3}


@pytest.mark.parametrize("gains", [GAINS_AS_PRINTED, DISTINCT_GAINS], ids=["printed", "distinct"])
def test_three_methods_agree(gains):
    comparison = compare_eigenvalues(TABLE1, gains)
    assert comparison.agree
    assert set(comparison.methods) == {"analytic", "drake", "finite_differences"}


def test_jacobians_agree_entrywise():
    exact = analytic_jacobian(TABLE1, DISTINCT_GAINS)
    scale = np.max(np.abs(exact))
    # Drake's AutoDiff differentiates the same expression: rounding only.
    np.testing.assert_allclose(drake_jacobian(TABLE1, DISTINCT_GAINS), exact, rtol=0, atol=1e-12 * scale)
    difference, estimate = finite_difference_jacobian(TABLE1, DISTINCT_GAINS)
    assert np.max(np.abs(difference - exact)) < 10 * estimate + 1e-9 * scale


def test_distinct_eigenvalues_are_known_to_near_machine_precision():
    comparison = compare_eigenvalues(TABLE1, DISTINCT_GAINS)
    exact = np.sort([item.value.real for item in comparison.exact])
    np.testing.assert_allclose(np.sort(comparison.methods["drake"].eigenvalues.real), exact, atol=1e-10)
    np.testing.assert_allclose(np.sort(comparison.methods["finite_differences"].eigenvalues.real), exact, atol=1e-6)


def test_repeated_eigenvalue_spread_follows_jordan_scale():
    comparison = compare_eigenvalues(TABLE1, GAINS_AS_PRINTED)
    triple = [item for item in comparison.exact if item.algebraic_multiplicity == 3]
    assert len(triple) == 1 and triple[0].geometric_multiplicity == 1
    drake = comparison.methods["drake"]
    # A 3-block perturbed by δ ~ 5e-14 spreads by ~δ^(1/3) ~ 4e-5, far above δ itself ...
    assert np.max(drake.error) > 1e3 * drake.jacobian_error
    # ... while the cluster mean (a trace) is as accurate as the matrix.
    mean = comparison.cluster_means["drake"][[i for i, item in enumerate(comparison.exact) if item is triple[0]][0]]
    assert mean[0] == pytest.approx(triple[0].value.real, abs=1e-9)


@pytest.mark.parametrize(
    "requested",
    [(-1.0, -1.0, -1.0, -1.0), (-0.5, -1.5, -2.5, -3.5), (-3.0, -0.2, -1.0, -7.0)],
)
def test_placement_hits_requested_eigenvalues(requested):
    gains = place_gains(requested, TABLE1)
    spectrum = [item.value for item in exact_eigenvalues(TABLE1, gains) for _ in range(item.algebraic_multiplicity)]
    np.testing.assert_allclose(np.sort_complex(spectrum), np.sort_complex(np.array(requested, dtype=complex)), atol=1e-12)


@pytest.mark.parametrize(
    "requested, message",
    [((-1.0, 1.0, -1.0, -1.0), "not a positive gain"), ((0.0, -1.0, -1.0, -1.0), "not a positive gain"),
     ((-1.0 + 0.5j, -1.0, -1.0, -1.0), "complex"), ((-1.0, -1.0, -1.0), "four")],
)
def test_placement_refuses_unrealisable_requests(requested, message):
    with pytest.raises(InputError, match=message):
        place_gains(requested, TABLE1)


def test_paper_claim_verdict_is_computed():
    verdict = paper_eigenvalue_claim(TABLE1)
    numeric = np.linalg.eigvals(drake_jacobian(TABLE1, GAINS_AS_PRINTED))
    # The verdict must agree with Drake's eigenvalues at the accuracy a triple eigenvalue allows.
    assert verdict.holds == bool(np.allclose(numeric, -1.0, atol=1e-2))
    assert verdict.gains_for_claim == pytest.approx(place_gains((-1.0, -1.0, -1.0, -1.0), TABLE1), rel=1e-15)
    assert "needs k1" in verdict.hypotheses["toolkit_constants"]


def test_closed_form_is_negative_for_every_positive_gain():
    linearization = symbolic_linearization()
    assert linearization.negative_for_all_positive_gains()
    rng = np.random.default_rng(5)
    for _ in range(3):
        values = dict(zip((c1, c2, c3), rng.uniform(0.5, 3.0, 3)))
        values.update(zip(GAINS, rng.uniform(0.1, 10.0, 4)))
        assert all(float(value.subs(values)) < 0 for value in linearization.eigenvalues)


def test_hanging_closed_loop_is_the_law_applied_to_the_model():
    from qtoolkit.core.conventions import PAPER_HANGING
    from qtoolkit.method.backward import QuotientLaw
    from qtoolkit.model.dynamics import AcrobotModel

    hanging = hanging_closed_loop(TABLE1, GAINS_AS_PRINTED)
    torque = float(QuotientLaw(TABLE1, GAINS_AS_PRINTED, angles="unwrapped").torque(PAPER_HANGING))
    assert hanging.torque == torque
    np.testing.assert_array_equal(hanging.rate, AcrobotModel(TABLE1).xdot(PAPER_HANGING, torque))
    assert hanging.is_equilibrium == (np.linalg.norm(hanging.rate) <= 1e-9)


def test_damped_plant_methods_agree():
    comparison = compare_eigenvalues(AcrobotParams.drake_default(), GAINS_AS_PRINTED)
    assert comparison.agree


@pytest.mark.slow
def test_cli_eig_json_with_placement():
    result = subprocess.run(
        [sys.executable, "-m", "qtoolkit", "eig", "--place=-1,-1,-1,-1", "--json"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert set(data["eigenvalues"]) == {"analytic", "drake", "finite_differences"}
    assert all(len(pair) == 2 for values in data["eigenvalues"].values() for pair in values)
    assert data["gains"] == pytest.approx(list(place_gains((-1.0, -1.0, -1.0, -1.0), TABLE1)), rel=1e-12)
    assert data["methods_agree"] is True


@pytest.mark.parametrize("arguments", [["--gains", "1,0,1,1"], ["--place", "1,2"], ["--params", "pendubot"]])
def test_cli_eig_bad_input(arguments, cli_in_process):
    # The first case through a real process, as a user runs it; the others through ``main`` here.
    if arguments == ["--gains", "1,0,1,1"]:
        result = subprocess.run([sys.executable, "-m", "qtoolkit", "eig", *arguments], capture_output=True, text=True,
                                timeout=300)
    else:
        result = cli_in_process("eig", *arguments)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr

"""The equation-by-equation checks of Section III (qtoolkit.checks.equations and the modules of its table).

These tests do not pin which printed equation is wrong (that is the toolkit's finding, not an
input). They check that the checks run and are self-consistent, that every verdict follows from
its residual — the toolkit's own derived form fed in as the "printed" one holds, and the same
form perturbed slightly fails — and that every corrected form holds against the dynamics.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from qtoolkit.checks import equations
from qtoolkit.checks.comparison import ATOL, evaluate
from qtoolkit.checks.context import X, CheckContext
from qtoolkit.checks.equations import CHECK_IDS, CHECKS, evaluate_check, run_equation_checks
from qtoolkit.checks.equilibria import find_equilibria
from qtoolkit.core.errors import InputError
from qtoolkit.core.notation import Z, x2, x3, x4
from qtoolkit.paper import section3a, section3b
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.sweep import forward_sweep
from qtoolkit.core.notation import y2, y3, z1, z2, z3, z4
from qtoolkit.core.notation import y3d, zeta_integrand

PARAMETER_SETS = {
    "table1": AcrobotParams.table1(),
    "drake_default_undamped": AcrobotParams.drake_default().replace(b1=0.0, b2=0.0),
}
SAMPLES = 40
#: Claims whose verdict is not "printed = truth" (see each check's ``measure``).
CLAIMS = {"eq9_10_not_affine_in_y3", "zeta_singularity"}
#: The printed equations and claims of Sections II and III that must be checked.
REQUIRED_IDS = {
    "eq4", "eq6", "eq7", "eq8", "phi_z", "zeta", "eq9", "eq10", "eq11", "y1", "y2",
    "eq6_affine_in_z4", "eq9_10_not_affine_in_y3", "equilibria", "e1_rate", "y3d",
}


@pytest.fixture(params=sorted(PARAMETER_SETS), scope="module")
def report(request):
    return run_equation_checks(samples=SAMPLES, seed=0, params=PARAMETER_SETS[request.param])


@pytest.fixture(scope="module")
def context():
    return CheckContext(PARAMETER_SETS["table1"], samples=SAMPLES, seed=1)


# -- the report -------------------------------------------------------------------------------------------


def test_every_id_is_checked_in_the_papers_order(report):
    assert [check.id for check in report.checks] == list(CHECK_IDS)
    assert REQUIRED_IDS <= set(CHECK_IDS)


def test_the_recomputed_sweep_is_self_consistent(report):
    failed = [(check.name, check.max_residual) for check in report.self_consistency if not check.passed]
    assert report.self_consistent, failed
    names = {check.name for check in report.self_consistency}
    assert {"phi_annihilates_g", "first_reduction_chain_rule", "second_reduction_chain_rule"} <= names
    assert {"zeta_derivative", "zeta_continuous_quadrature", "zeta_principal_quadrature"} <= names


def test_verdicts_follow_the_residuals(report):
    for check in report.checks:
        assert check.verdict in ("holds", "fails")
        assert check.measure and check.premise and check.note
        if check.id in CLAIMS:
            continue
        if check.verdict == "holds":
            # within ATOL + RTOL |truth| with |truth| ≲ 1e3 for these states
            assert check.max_residual <= 1e-6, check.id
        else:
            assert not check.max_residual <= ATOL, check.id


def test_claim_not_affine_holds_exactly_when_its_measure_is_above_tolerance(report):
    check = report.check("eq9_10_not_affine_in_y3")
    assert (check.verdict == "holds") == (check.max_residual > ATOL)


def test_symbolic_status_never_contradicts_the_numeric_verdict(report):
    for check in report.checks:
        if check.symbolic == "zero":
            assert check.verdict == "holds" or check.id in CLAIMS, check.id
        if check.symbolic == "nonzero" and check.id not in CLAIMS:
            assert check.verdict == "fails", check.id


def test_every_failing_equation_has_a_corrected_form_that_holds(report):
    for check in report.checks:
        if check.verdict == "fails" and check.id not in CLAIMS:
            assert check.corrected is not None, check.id
        if check.corrected is not None:
            assert check.corrected_residual is not None and check.corrected_residual <= 10 * ATOL, check.id
            assert check.corrected_latex and check.corrected_premise


def test_readings_are_complete(report):
    for check in report.checks:
        for reading in check.readings:
            assert reading.premise and reading.verdict in ("holds", "fails")
    for identifier in ("eq9", "eq10"):
        assert "readings_where_both_hold" in report.check(identifier).details
        premises = " ".join(reading.premise for reading in report.check(identifier).readings)
        assert "y1 = z1 − ζ(z2)" in premises and "q1 = x1 + π/2" in premises and "relative" in premises


def test_json_contract(report):
    content = json.loads(report.to_json())
    assert set(content) >= {"equations", "self_consistency", "params", "samples", "seed", "tolerance"}
    assert [entry["id"] for entry in content["equations"]] == list(CHECK_IDS)
    for entry in content["equations"]:
        assert set(entry) >= {"id", "verdict", "max_residual", "premise", "corrected", "readings"}
        assert entry["printed_latex"]
        assert entry["verdict"] in ("holds", "fails")
        assert entry["corrected"] is None or isinstance(entry["corrected"], str)
        assert "Zeta(" not in (entry["corrected"] or "") + entry["printed"]
    assert content["self_consistency"]["passed"] is True


def test_same_seed_same_states_and_residuals():
    params = PARAMETER_SETS["table1"]
    first, second = (CheckContext(params, samples=8, seed=5) for _ in range(2))
    np.testing.assert_array_equal(first.states, second.states)
    assert evaluate_check("eq6", first).max_residual == evaluate_check("eq6", second).max_residual
    other = CheckContext(params, samples=8, seed=6)
    assert not np.array_equal(first.states, other.states)


def test_format_table_lists_every_check(report):
    table = equations.format_table(report)
    for identifier in CHECK_IDS:
        assert f"\n{identifier} " in table
    assert "self-consistency of the recomputed sweep" in table


# -- the table of checks ------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", CHECKS, ids=lambda spec: spec.id)
def test_every_entry_says_what_is_printed_where_and_what_it_measures(spec):
    assert spec.title and spec.source and spec.measure and spec.premise
    assert CHECK_IDS.count(spec.id) == 1


def test_an_unknown_transcription_is_refused(context):
    with pytest.raises(TypeError, match="reads no transcription"):
        evaluate_check("eq6", context, no_such_transcription=sp.Integer(0))


# -- the verdict logic: the toolkit's own form holds, a perturbed one fails ---------------------------


def _sweep():
    return forward_sweep()


def _backward():
    from qtoolkit.method.backward import backward_sweep

    return backward_sweep()


def _y3_rate():
    return _sweep().second.y3_drift + _sweep().second.y3_input * z4


def _e1_rate():
    return _backward().e1_rate_equation.subs(y3, y3d)


def _members(direction):
    return ((section3a.dz1, direction[0]), (section3a.dz2, direction[1]), (section3a.dz3, direction[2]))


CASES = {
    "eq4": (
        lambda: {"printed": _sweep().first.phi},
        lambda: {"printed": _sweep().first.phi + sp.Matrix([0, 0, sp.Rational(1, 1000) * x4, 0])},
    ),
    "eq6": (
        lambda: {"printed": _sweep().first.f_z[:3, 0]},
        lambda: {"printed": _sweep().first.f_z[:3, 0] + sp.Matrix([0, 0, sp.Rational(1, 10**6) * z3])},
    ),
    "eq8": (
        lambda: {"drift": _sweep().first.quotient_drift, "input_field": _sweep().first.quotient_input},
        lambda: {
            "drift": _sweep().first.quotient_drift,
            "input_field": _sweep().first.quotient_input + sp.Matrix([0, sp.Rational(1, 10**4), 0]),
        },
    ),
    "subsidiary_second": (
        lambda: {"printed": _members(_sweep().first.quotient_input)},
        lambda: {"printed": _members(_sweep().first.quotient_input + sp.Matrix([0, sp.Rational(1, 100), 0]))},
    ),
    "phi_z": (
        lambda: {
            "printed": _sweep().second.phi_z,
            "printed_inverse": sp.Matrix([_sweep().second.inverse[s] for s in (z1, z2, z3)]),
        },
        lambda: {
            "printed": _sweep().second.phi_z + sp.Matrix([sp.Rational(1, 1000) * z2, 0, 0]),
            "printed_inverse": sp.Matrix([_sweep().second.inverse[s] for s in (z1, z2, z3)]),
        },
    ),
    "zeta": (
        lambda: {"printed": zeta_integrand(z2, *sp.symbols("c1 c2 c3", positive=True))},
        lambda: {"printed": zeta_integrand(z2, *sp.symbols("c1 c2 c3", positive=True)) + sp.cos(z2) / 1000},
    ),
    "eq9": (
        lambda: {"printed": _sweep().second.reduced[0]},
        lambda: {"printed": _sweep().second.reduced[0] + y2 / 10**4},
    ),
    "eq10": (
        lambda: {"printed": _sweep().second.reduced[1]},
        lambda: {"printed": _sweep().second.reduced[1] * (1 + sp.Rational(1, 10**6))},
    ),
    "eq11": (
        lambda: {"printed": _y3_rate()},
        lambda: {"printed": _y3_rate() + y3 / 10**4},
    ),
    "y1": (
        lambda: {"printed": _sweep().second.y_in_x[0]},
        lambda: {"printed": _sweep().second.y_in_x[0] + sp.Rational(1, 1000) * sp.sin(x2)},
    ),
    "y2": (
        lambda: {"printed": _sweep().second.y_in_x[1]},
        lambda: {"printed": _sweep().second.y_in_x[1] + sp.Rational(1, 1000) * x3},
    ),
    "e1_rate": (
        lambda: {"printed": (section3b.E1_RATE_EQUATION_AS_PRINTED[0], _e1_rate())},
        lambda: {"printed": (section3b.E1_RATE_EQUATION_AS_PRINTED[0], _e1_rate() + y2 / 10**4)},
    ),
    "y3d": (
        lambda: {"printed": _backward().y3d},
        lambda: {"printed": _backward().y3d * (1 + sp.Rational(1, 10**6))},
    ),
}


@pytest.mark.parametrize("identifier", sorted(CASES))
def test_the_toolkits_form_holds(context, identifier):
    truth, _ = CASES[identifier]
    check = evaluate_check(identifier, context, **truth())
    assert check.verdict == "holds", (identifier, check.max_residual, check.note)
    assert check.corrected is None


@pytest.mark.parametrize("identifier", sorted(CASES))
def test_a_perturbed_form_fails(context, identifier):
    _, perturbed = CASES[identifier]
    check = evaluate_check(identifier, context, **perturbed())
    assert check.verdict == "fails", (identifier, check.max_residual, check.note)
    assert check.corrected is not None


def test_the_printed_transcription_verdict_is_reproduced_by_hand(context):
    """eq6 row by row: the verdict is the residual's, computed here independently at the same states."""
    check = evaluate_check("eq6", context)
    phi = section3a.EQ4_PHI_AS_PRINTED
    xdot = context.true_xdot()
    values = context.x_values()
    z = context.printed_z
    for row in range(3):
        gradient = np.stack(
            [evaluate(sp.diff(phi[row], state), values, context.samples) for state in X],
            axis=-1,
        )
        truth = np.sum(gradient * xdot, axis=-1)
        z_values = context.with_values(Z, z)
        printed = evaluate(section3a.EQ6_AS_PRINTED[row], z_values, context.samples)
        residual = float(np.max(np.abs(printed - truth)))
        assert check.details["row_residuals"][row] == pytest.approx(residual, abs=1e-12)
    assert (check.verdict == "holds") == all(residual <= ATOL for residual in check.details["row_residuals"])


def test_equilibria_verdict_follows_the_classification(context):
    computed = find_equilibria(context.params)
    stable_classes = ("stable (not asymptotically)", "asymptotically stable")
    labels = {
        tuple(entry["state"]): "stable" if entry["classification"] in stable_classes else "unstable"
        for entry in computed
    }
    assert evaluate_check("equilibria", context, printed=labels).verdict == "holds"
    flipped = dict(labels)
    first = next(iter(flipped))
    flipped[first] = "stable" if flipped[first] == "unstable" else "unstable"
    assert evaluate_check("equilibria", context, printed=flipped).verdict == "fails"
    not_an_equilibrium = {**labels, (1.0, 0.0, 0.0, 0.0): "stable"}
    assert evaluate_check("equilibria", context, printed=not_an_equilibrium).verdict == "fails"


# -- the equilibria themselves ----------------------------------------------------------------------------


def test_four_equilibria_on_the_torus_all_found_numerically_too():
    found = find_equilibria(PARAMETER_SETS["table1"])
    assert len(found) == 4
    assert all(entry["found_numerically"] and entry["residual"] < 1e-12 for entry in found)
    assert {(round(abs(entry["state"][0]), 9), round(abs(entry["state"][1]), 9)) for entry in found} == {
        (0.0, 0.0), (0.0, round(np.pi, 9)), (round(np.pi, 9), 0.0), (round(np.pi, 9), round(np.pi, 9))
    }


def test_hanging_is_the_only_stable_equilibrium_and_damping_makes_it_asymptotic():
    # Lagrange–Dirichlet without damping; with Drake's b = 0.1 the linearisation decides.
    for params, expected in (
        (PARAMETER_SETS["table1"], "stable (not asymptotically)"),
        (AcrobotParams.drake_default(), "asymptotically stable"),
    ):
        classes = {
            (round(abs(entry["state"][0]), 6), round(abs(entry["state"][1]), 6)): entry["classification"]
            for entry in find_equilibria(params)
        }
        hanging = (round(np.pi, 6), 0.0)
        assert classes.pop(hanging) == expected
        assert set(classes.values()) == {"unstable"}


# -- bad input ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        ({"samples": 0}, "samples must be a positive integer"),
        ({"samples": 2.5}, "samples must be a positive integer"),
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"params": AcrobotParams.drake_default()}, "assumes no damping"),
    ],
)
def test_bad_input_is_refused_with_one_clear_message(keywords, message):
    with pytest.raises(InputError, match=message):
        run_equation_checks(**keywords)


def test_checks_leave_the_transcriptions_untouched():
    # sympy matrices are mutable; a check must never write into a transcription.
    before = sp.srepr(section3a.EQ6_AS_PRINTED)
    evaluate_check("eq6", CheckContext(PARAMETER_SETS["table1"], samples=4, seed=0))
    assert sp.srepr(section3a.EQ6_AS_PRINTED) == before

"""The cross-check: derived model vs Pinocchio and Drake, and the machinery that locates printed errors."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from qtoolkit.checks.crosscheck import (
    DERIVED_TERMS,
    PRINTED_CONSTANTS,
    PRINTED_TERMS,
    RATE_STANDARD_DEVIATION,
    TOLERANCE,
    constant_sensitivities,
    corrected_form,
    error_statistics,
    evaluate_pinocchio,
    fit_numerator_terms,
    printed_term_values,
    recognise_factor,
    reference_term_values,
    result_json_ready,
    run_crosscheck,
    sample_states,
    term_evidence,
)
from qtoolkit.core import notation
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import sample_paper_states
from qtoolkit.model import derivation
from qtoolkit.paper import section2
from qtoolkit.robots.pinocchio_acrobot import PinocchioAcrobot
from qtoolkit.robots.registry import ROBOTS, robot_urdf_path
from qtoolkit.robots.urdf_gen import acrobot_urdf_text, write_urdf

DATA = Path(__file__).parent / "data"
SAMPLES = 300
#: The derived model and the references evaluate the same equations in floating point, so they
#: agree to rounding (~1e-13 relative); this is far tighter than the verdict's 1e-9.
MACHINE_AGREEMENT = 1e-11


@pytest.fixture(scope="module")
def drake_parameter_urdf(tmp_path_factory) -> Path:
    """Drake's default parameters written as a URDF by the generator (frames of the bundled one)."""
    path = tmp_path_factory.mktemp("urdf") / "drake_default.urdf"
    write_urdf(path, acrobot_urdf_text(AcrobotParams.drake_default()))
    return path


@pytest.fixture(scope="module")
def results(drake_parameter_urdf) -> dict:
    found = {name: run_crosscheck(robot=name, samples=SAMPLES, seed=1) for name in ROBOTS}
    found["drake_default_generated"] = run_crosscheck(drake_parameter_urdf, samples=SAMPLES, seed=1)
    for fixture in ("flipped_elbow", "offset_frames"):
        found[fixture] = run_crosscheck(DATA / f"{fixture}.urdf", samples=SAMPLES, seed=1)
    return found


# -- the derived model against every reference ---------------------------------------------------------


IN_CLASS = ("bundled", "drake_acrobot", "double_pendulum_simple", "drake_default_generated", "flipped_elbow", "offset_frames")


@pytest.mark.parametrize("name", IN_CLASS)
@pytest.mark.parametrize("reference", ["pinocchio", "drake_acrobot_plant", "drake_multibody"])
def test_derived_model_agrees_to_machine_precision(results, name, reference):
    rows = [t for t in results[name].terms if t.source == "derived" and t.reference == reference]
    expected = set(DERIVED_TERMS) | (set(PRINTED_CONSTANTS) if reference == "pinocchio" else set())
    assert {row.name for row in rows} == expected
    for row in rows:
        assert row.max_rel_error <= MACHINE_AGREEMENT, (row.name, row.max_rel_error)
        assert row.verdict == "agrees"


@pytest.mark.parametrize("name", IN_CLASS)
def test_in_class_robots_exit_zero(results, name):
    assert results[name].model_class.fits
    assert results[name].exit_code == 0
    assert results[name].skipped == []


def test_bundled_derived_model_uses_table1_and_states_the_assumption(results):
    result = results["bundled"]
    assert result.derived_params == AcrobotParams.table1()
    assert any("lc1 = l1/2" in note for note in result.notes)


def test_drake_urdf_is_identified_as_drakes_default_parameters(results):
    identified = results["drake_acrobot"].params
    for name, value in AcrobotParams.drake_default().as_dict().items():
        np.testing.assert_allclose(getattr(identified, name), value, rtol=1e-14, atol=1e-15, err_msg=name)


@pytest.mark.parametrize("name", ["double_pendulum", "double_pendulum_continuous"])
def test_urdf_outside_the_model_class_makes_the_derived_model_disagree(results, name):
    result = results[name]
    assert not result.model_class.fits
    assert result.exit_code == 1
    assert [item["reference"] for item in result.skipped] == ["drake_acrobot_plant"]
    failing = {(t.name, t.reference) for t in result.terms if t.source == "derived" and t.verdict == "disagrees"}
    assert ("phi", "pinocchio") in failing and ("phi", "drake_multibody") in failing
    # The mass matrix does not see a centre of mass moved sideways within the same distance.
    assert all(t.verdict == "agrees" for t in result.terms if t.source == "derived" and t.name == "M")


# -- printed terms: numeric and symbolic verdicts must agree ----------------------------------------------


@pytest.mark.parametrize("name", PRINTED_TERMS)
@pytest.mark.parametrize("robot", IN_CLASS)
def test_numeric_verdict_of_each_printed_term_equals_the_symbolic_one(results, robot, name):
    """Two independent ways to judge a printed formula: sampling against Pinocchio, and sympy's
    simplification of printed − derived. Neither is told the answer; they must agree."""
    (row,) = [t for t in results[robot].terms if t.source == "printed" and t.name == name]
    assert (row.verdict == "agrees") == corrected_form(name)["symbolically_equal"]


@pytest.mark.parametrize("name", PRINTED_CONSTANTS)
@pytest.mark.parametrize("robot", IN_CLASS)
def test_numeric_verdict_of_each_printed_constant_equals_the_symbolic_one(results, robot, name):
    """A printed constant agrees in value where sympy's printed − derived vanishes at the robot's
    parameters, and is flagged whenever printed − derived is not identically zero (even where it
    happens to vanish, as m1 − m2 does for m1 = m2)."""
    result = results[robot]
    (row,) = [t for t in result.terms if t.source == "printed" and t.name == name]
    form = corrected_form(name)
    difference = sp.sympify(form["printed_minus_derived"], locals=vars(derivation))
    values = {symbol: getattr(result.params, str(symbol)) for symbol in notation.PHYSICAL}
    value = abs(float(difference.subs(values)))
    assert (row.verdict == "agrees") == (value <= TOLERANCE * abs(getattr(result.lumped_fit.constants, name)))
    flagged = row.evidence is not None and row.evidence["dependence_differs"]
    assert flagged == (not form["symbolically_equal"])


@pytest.mark.parametrize("name", PRINTED_TERMS)
def test_symbolic_difference_evaluates_to_the_numeric_residual(name):
    """printed − derived from sympy, evaluated numerically, equals printed − Pinocchio at the samples."""
    robot = PinocchioAcrobot.from_urdf(robot_urdf_path("bundled"))
    x = sample_states(100, seed=2)
    fit = robot.lumped_fit(x)
    difference = sp.sympify(corrected_form(name)["printed_minus_derived"], locals=vars(derivation))
    arguments = (*notation.STATE, *notation.LUMPED, notation.g)
    evaluate = sp.lambdify(arguments, difference, modules="numpy")
    symbolic = np.broadcast_to(evaluate(*x.T, *fit.constants, fit.gravity), (len(x),))
    printed = printed_term_values(name, x, fit.constants, fit.gravity)
    reference = reference_term_values(name, robot.mass_matrix(x[:, :2]), robot.bias(x), robot.gravity(x[:, :2]))
    np.testing.assert_allclose(symbolic, printed - reference, rtol=1e-9, atol=1e-9 * np.max(np.abs(reference)))


@pytest.mark.parametrize("robot", IN_CLASS)
def test_printed_disagreements_carry_evidence(results, robot):
    for term in results[robot].terms:
        if term.source == "printed" and term.verdict == "disagrees":
            assert term.evidence is not None and "corrected_form" in term.evidence
            if term.name in PRINTED_TERMS:
                assert {"rates_zero", "velocity_dependent_part", "gravity_off"} <= set(term.evidence)
            if term.name in ("f3", "f4"):
                assert "numerator_fit" in term.evidence
        elif term.source == "derived" or term.name in PRINTED_TERMS:
            assert term.evidence is None


@pytest.mark.parametrize("name", ["f3", "f4"])
def test_fitted_factors_reproduce_the_symbolic_difference(name):
    """Σ (1 − a_k) T_k / γ, the numerator fit's account of the error, equals sympy's printed − derived
    (the evidence is computed here whatever the verdict, so both f3 and f4 are checked)."""
    robot = PinocchioAcrobot.from_urdf(robot_urdf_path("bundled"))
    x = sample_states(200, seed=7)
    fit = robot.lumped_fit(x)
    reference = evaluate_pinocchio(robot, x, include_damping=False)
    evidence = term_evidence(name, x, fit.constants, fit.gravity, robot, reference)
    factors = np.array([term["factor"] for term in evidence["numerator_fit"]["terms"]])
    terms = printed_term_values(f"{name}_numerator_terms", x, fit.constants, fit.gravity)
    gamma = printed_term_values("gamma", x, fit.constants, fit.gravity)
    difference = sp.sympify(evidence["corrected_form"]["printed_minus_derived"], locals=vars(derivation))
    evaluate = sp.lambdify((*notation.STATE, *notation.LUMPED, notation.g), difference, modules="numpy")
    symbolic = np.broadcast_to(evaluate(*x.T, *fit.constants, fit.gravity), (len(x),))
    scale = np.max(np.abs(printed_term_values(name, x, fit.constants, fit.gravity)))
    np.testing.assert_allclose(terms @ (1 - factors) / gamma, symbolic, rtol=1e-9, atol=1e-9 * scale)


# -- the locating machinery on synthetic data -----------------------------------------------------------


def test_numerator_fit_recovers_known_factors():
    rng = np.random.default_rng(3)
    terms = rng.normal(size=(200, 4))
    true_factors = np.array([1.0, 9.81, -1.0, 0.0])
    result = fit_numerator_terms(terms @ true_factors, terms, ["a", "b", "c", "d"], gravity=9.81)
    assert [row["recognised_as"] for row in result["terms"]] == [
        "1 (as printed)", "g", "-1 (sign flipped)", "0 (the term should be absent)"
    ]
    assert result["fit_residual"] < 1e-13


def test_numerator_fit_reports_a_missing_term_as_misfit():
    rng = np.random.default_rng(4)
    terms = rng.normal(size=(200, 2))
    missing = rng.normal(size=200)
    result = fit_numerator_terms(terms.sum(axis=1) + missing, terms, ["a", "b"], gravity=9.81)
    assert result["fit_residual"] > 0.1


@pytest.mark.parametrize("factor, label", [(1.0, "1 (as printed)"), (9.81, "g"), (1 / 9.81, "1/g"), (0.5, "1/2"), (3.7, None)])
def test_recognise_factor(factor, label):
    assert recognise_factor(factor, 9.81) == label


@pytest.fixture(scope="module")
def sensitivities():
    return constant_sensitivities(AcrobotParams.table1())


@pytest.mark.parametrize("name", PRINTED_CONSTANTS)
@pytest.mark.parametrize(
    "source, formulas",
    [("printed", section2.LUMPED_CONSTANTS_AS_PRINTED), ("pinocchio", derivation.identify_lumped_constants())],
    ids=["printed", "pinocchio"],
)
def test_sensitivities_equal_the_symbolic_derivatives(sensitivities, name, source, formulas):
    """Central differences on perturbed generated URDFs (Pinocchio) and on the printed formulas vs sympy."""
    params = AcrobotParams.table1()
    symbol = getattr(derivation, name)
    values = {s: getattr(params, str(s)) for s in notation.PHYSICAL}
    for parameter in sensitivities[source][name]:
        exact = float(sp.diff(formulas[symbol], getattr(derivation, parameter)).subs(values))
        np.testing.assert_allclose(sensitivities[source][name][parameter], exact, atol=1e-9, err_msg=parameter)


def test_error_statistics_uses_the_stated_floor():
    reference = np.array([1000.0, 1e-9, -2.0])
    value = reference + np.array([1e-6, 1e-6, 0.0])
    max_abs, max_rel = error_statistics(value, reference)
    assert max_abs == pytest.approx(1e-6, rel=1e-6)
    # The entry 1e-9 is floored at 1e-3 · 1000 = 1: relative error 1e-6 there, not 1e3.
    assert max_rel == pytest.approx(1e-6, rel=1e-6)


def test_error_statistics_of_identical_values_is_zero():
    assert error_statistics(np.zeros(3), np.zeros(3)) == (0.0, 0.0)


def test_sample_states_are_seeded_and_in_range():
    first, second = sample_states(2000, seed=5), sample_states(2000, seed=5)
    np.testing.assert_array_equal(first, second)
    assert np.all(np.abs(first[:, :2]) <= np.pi)
    np.testing.assert_allclose(np.std(first[:, 2:]), RATE_STANDARD_DEVIATION, rtol=0.05)  # 4000 normal draws
    assert not np.array_equal(first, sample_states(2000, seed=6))


@pytest.mark.parametrize("samples, seed", [(0, 0), (-3, 0), (10, -1), (True, 0)])
def test_bad_sample_counts_and_seeds_are_input_errors(samples, seed):
    with pytest.raises(InputError):
        sample_states(samples, seed=seed)


def test_urdf_and_robot_together_is_an_input_error():
    with pytest.raises(InputError, match="not both"):
        run_crosscheck("x.urdf", robot="bundled", samples=5)


def test_result_is_json_serialisable(results):
    text = json.dumps(result_json_ready(results["bundled"]), allow_nan=False)
    decoded = json.loads(text)
    assert decoded["tolerance"] == TOLERANCE
    assert decoded["samples"] == SAMPLES


def test_non_finite_numbers_are_json_null(results):
    result = copy.copy(results["bundled"])
    result.terms = [dataclasses.replace(result.terms[0], max_rel_error=float("nan"), max_abs_error=float("inf"))]
    (term,) = json.loads(json.dumps(result_json_ready(result), allow_nan=False))["terms"]
    assert term["max_rel_error"] is None and term["max_abs_error"] is None


def test_sample_states_are_the_shared_samplers():
    states, _ = sample_paper_states(50, seed=4, rate_scale=RATE_STANDARD_DEVIATION, rates="normal")
    np.testing.assert_array_equal(sample_states(50, seed=4), states)

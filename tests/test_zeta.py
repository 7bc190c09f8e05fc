"""ζ(z2): both closed forms against scipy quadrature, the period increment, the principal jumps.

Quadrature (scipy ``quad``, tolerances 1e-13) reaches ~1e-14 on these integrals; the closed forms
are compared at atol=1e-11, a margin for the accumulation over up to 14π of segments.
"""

from __future__ import annotations

import numpy as np
import pytest

from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.zeta import (
    find_principal_jumps,
    principal_jump_size,
    principal_jump_size_symbolic,
    zeta,
    zeta_by_quadrature,
    zeta_derivative,
    zeta_findings,
    zeta_period_increment,
)

PARAMETER_SETS = {
    "table1": AcrobotParams.table1(),
    "drake_default": AcrobotParams.drake_default(),
}


@pytest.fixture(params=sorted(PARAMETER_SETS), scope="module")
def constants(request) -> tuple[float, float, float]:
    c1, c2, c3, _, _ = PARAMETER_SETS[request.param].lumped_constants()
    return c1, c2, c3


def test_quadrature_reproduces_a_known_integral():
    # c3 = 0: the integrand is the constant c2/(c1 + c2), so ζ(z) = z c2/(c1 + c2) exactly.
    z = np.linspace(-9.0, 9.0, 37)
    np.testing.assert_allclose(zeta_by_quadrature(z, 1.5, 0.5, 0.0), z * 0.5 / 2.0, rtol=0, atol=1e-13)


def test_continuous_branch_matches_quadrature_on_the_real_line(constants):
    rng = np.random.default_rng(3)
    z = rng.uniform(-5 * np.pi, 5 * np.pi, size=300)
    np.testing.assert_allclose(
        zeta(z, *constants, branch="continuous"), zeta_by_quadrature(z, *constants), rtol=0, atol=1e-11
    )


def test_principal_branch_matches_quadrature_on_the_principal_interval(constants):
    rng = np.random.default_rng(4)
    z = rng.uniform(-np.pi, np.pi, size=300)
    np.testing.assert_allclose(
        zeta(z, *constants, branch="principal"), zeta_by_quadrature(z, *constants), rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("period", [-3, -2, -1, 1, 2, 3])
def test_principal_branch_is_offset_by_whole_increments_on_other_periods(constants, period):
    # On ((2n−1)π, (2n+1)π) the principal form lacks n (Δ − π) of the true integral.
    rng = np.random.default_rng(5 + period)
    z = rng.uniform((2 * period - 1) * np.pi, (2 * period + 1) * np.pi, size=50)
    offset = period * (zeta_period_increment(*constants) - np.pi)
    np.testing.assert_allclose(
        zeta(z, *constants, branch="principal"),
        zeta_by_quadrature(z, *constants) - offset,
        rtol=0,
        atol=1e-11,
    )


def test_period_increment_matches_quadrature(constants):
    rng = np.random.default_rng(6)
    z = rng.uniform(-4 * np.pi, 4 * np.pi, size=40)
    shifted = zeta(z + 2 * np.pi, *constants, branch="continuous")
    increments = shifted - zeta(z, *constants, branch="continuous")
    one_period = float(zeta_by_quadrature(2 * np.pi, *constants))
    np.testing.assert_allclose(increments, one_period, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zeta_period_increment(*constants), one_period, rtol=0, atol=1e-12)


def test_principal_jumps_are_at_odd_multiples_of_pi_with_the_predicted_size(constants):
    jumps = find_principal_jumps(*constants, lower=-6.0 * np.pi + 0.01, upper=6.0 * np.pi - 0.01)
    assert sorted(jump.odd_multiple for jump in jumps) == [-5, -3, -1, 1, 3, 5]
    for jump in jumps:
        assert jump.location == pytest.approx(jump.odd_multiple * np.pi, abs=1e-12)
        # one-sided limits extrapolated from ±1e-7: error ~ 1e-14 |ζ''|
        assert jump.size == pytest.approx(principal_jump_size(*constants), abs=1e-9)
    symbolic = principal_jump_size_symbolic(*constants)
    assert symbolic == pytest.approx(principal_jump_size(*constants), abs=1e-12)


def test_no_jump_when_c1_equals_c2():
    # (c2 − c1) multiplies the arctan term: with c1 = c2 the closed form is z/2, with no jump.
    assert find_principal_jumps(2.0, 2.0, 1.5, lower=-3 * np.pi + 0.01, upper=3 * np.pi - 0.01) == ()


def test_continuous_branch_is_smooth_at_pi(constants):
    # Centred differences of the closed form at π equal the (finite) integrand there.
    for step in (1e-3, 1e-4):
        right = zeta(np.pi + step, *constants, branch="continuous")
        left = zeta(np.pi - step, *constants, branch="continuous")
        slope = (right - left) / (2 * step)
        assert slope == pytest.approx(float(zeta_derivative(np.pi, *constants)), abs=1e-6)


def test_integrand_is_bounded_because_its_denominator_is(constants):
    c1, c2, c3 = constants
    z = np.linspace(-np.pi, np.pi, 2001)
    denominator = c1 + c2 + 2 * c3 * np.cos(z)
    assert np.min(denominator) == pytest.approx(c1 + c2 - 2 * c3, abs=1e-12)
    assert np.min(denominator) > 0
    assert np.all(np.isfinite(zeta_derivative(z, *constants)))


def test_findings_state_that_the_singularity_is_an_artefact(constants):
    findings = zeta_findings(*constants)
    assert findings.singularity_is_artefact
    assert findings.jumps_only_at_odd_multiples_of_pi
    assert findings.continuous_vs_quadrature < 1e-11
    assert findings.principal_vs_quadrature_in_principal_interval < 1e-11
    assert findings.principal_offset_error < 1e-11
    assert findings.derivative_error < 1e-12
    statement = findings.statement()
    assert "artefact" in statement and f"{findings.period_increment:.12f}" in statement
    assert set(findings.as_dict()) >= {"jumps", "period_increment", "singularity_is_artefact", "statement"}


@pytest.mark.parametrize("bad", [(0.0, 1.0, 0.1), (1.0, -1.0, 0.1), (1.0, 1.0, 1.0)])
def test_constants_without_positive_definite_mass_are_refused(bad):
    with pytest.raises(ValueError, match="c1 \\+ c2 > 2\\|c3\\|"):
        zeta(0.3, *bad, branch="continuous")

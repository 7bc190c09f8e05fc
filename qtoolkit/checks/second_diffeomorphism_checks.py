r"""The second step of Section III-A's forward sweep checked: the second subsidiary system, Φ_z and ζ.

The printed Lagrange system for ĝ_z and the printed Φ_z are compared with the true ĝ_z (the affine
split of the true quotient rates at ẑ = Φ(x)[:3] of the printed Φ); ζ's printed integrand with
M12/M11 of the physical mass matrix, its closed forms (principal and continuous branch,
:mod:`qtoolkit.method.zeta`) with quadrature; and the claim of Section III-B that ζ is undefined at
the equilibria with x2 = π with ζ as the integral it is defined as.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from qtoolkit.checks.comparison import ATOL, RANK_TOLERANCE, compare, evaluate, row_note, symbolic_status
from qtoolkit.checks.context import Z_HAT, CheckContext
from qtoolkit.checks.display import display_latex, display_string
from qtoolkit.checks.equation_results import Reading, verdict_of
from qtoolkit.checks.equation_spec import Corrected, EquationSpec, Outcome, outcome_of
from qtoolkit.core.notation import Y, c1, c2, c3, x2, z2
from qtoolkit.method.sweep import forward_sweep, tidy
from qtoolkit.method.zeta import ZetaFindings, zeta_expression, zeta_findings
from qtoolkit.paper import section3a

__all__ = ["PHI_Z", "SUBSIDIARY_SECOND", "ZETA", "ZETA_SINGULARITY", "context_zeta_findings"]


def _lagrange_direction(
    members: Sequence[tuple[sp.Expr, sp.Expr]], differentials: Sequence[sp.Symbol]
) -> sp.Matrix:
    """The direction v of a Lagrange system dz1/d1 = … written as members (a_i dz_i, d_i):
    each member equals dt, so dz_i = d_i/a_i dt and v_i = d_i/a_i."""
    direction = []
    for (numerator, denominator), differential in zip(members, differentials):
        coefficient = sp.simplify(numerator / differential)
        if coefficient.has(differential) or coefficient == 0:
            raise ValueError(f"member {numerator}/{denominator} is not linear in {differential}")
        direction.append(sp.simplify(denominator / coefficient))
    return sp.Matrix(direction)


def _parallel_residual(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """|a × b|/(|a||b|), the sine of the angle between 3-vectors per sample."""
    cross = np.cross(a, b)
    return np.linalg.norm(cross, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))


# -- the second subsidiary system and Φ_z ----------------------------------------------------------


def subsidiary_second_truth(
    context: CheckContext, *, printed: tuple[tuple[sp.Expr, sp.Expr], ...], preceding: sp.Matrix
) -> Outcome:
    """The printed Lagrange system for ĝ_z: is its direction that of the true ĝ_z?"""
    direction = _lagrange_direction(printed, (section3a.dz1, section3a.dz2, section3a.dz3))
    z_hat, _, true_input = context.true_quotient_split
    printed_direction = context.evaluate_with(list(direction), Z_HAT, z_hat)
    sine = _parallel_residual(printed_direction, true_input)
    comparison = compare(sine[:, None], np.zeros((context.samples, 1)))
    first = forward_sweep().first
    derived_direction = (first.quotient_input / first.quotient_input[0]).applyfunc(tidy)
    status, differences = symbolic_status(list(direction - derived_direction), numeric_holds=comparison.holds)
    preceding_values = context.evaluate_with(list(preceding), Z_HAT, z_hat)
    relative_sine = _parallel_residual(printed_direction, preceding_values)
    relative = compare(relative_sine[:, None], np.zeros((context.samples, 1)))
    odes = section3a.SUBSIDIARY_SECOND_ODES_AS_PRINTED
    ode_direction_z1 = sp.simplify(odes[0].rhs / section3a.dz2)
    ode_consistent = (
        tidy(ode_direction_z1 - direction[0] / direction[1]) == 0 and odes[1].rhs == 0 and direction[2] == 0
    )
    readings = (
        Reading.of("relative to the printed (8): parallel to the printed ĝ_z", relative),
        Reading.exact(
            "the printed ODEs dz1 = … dz2, dz3 = 0 follow from the printed Lagrange system", ode_consistent
        ),
    )

    def corrected() -> tuple[sp.Tuple, float]:
        slope = tidy(first.quotient_input[0] / first.quotient_input[1])
        derived_values = context.evaluate_with(list(derived_direction), Z_HAT, z_hat)
        return (
            sp.Tuple(sp.Eq(section3a.dz1, slope * section3a.dz2), sp.Eq(section3a.dz3, 0)),
            float(np.max(_parallel_residual(derived_values, true_input))),
        )

    return outcome_of(
        comparison,
        symbolic=status, readings=readings, corrected=corrected,
        note=(
            "the printed direction is that of the true ĝ_z"
            if comparison.holds
            else "the printed direction is not parallel to the true ĝ_z"
            + ("; it is parallel to the printed ĝ_z of (8)" if relative.holds else "")
        ),
        details={"printed_direction": display_string(direction), "symbolic_differences": differences},
    )


def phi_z_truth(
    context: CheckContext, *, printed: sp.Matrix, printed_inverse: sp.Matrix, preceding: sp.Matrix
) -> Outcome:
    """Φ_z: its first two components annihilate the true ĝ_z; ψ = z2 satisfies (2); the printed inverse."""
    z_hat, _, true_input = context.true_quotient_split
    jacobian = printed.jacobian(sp.Matrix(Z_HAT))
    jacobian_values = context.evaluate_with(list(jacobian), Z_HAT, z_hat).reshape(context.samples, 3, 3)
    applied = np.einsum("nij,nj->ni", jacobian_values, true_input)
    annihilation = compare(applied[:, :2], np.zeros((context.samples, 2)))
    condition2 = bool(np.min(np.abs(applied[:, 2])) > ATOL)
    singular = np.linalg.svd(jacobian_values, compute_uv=False)
    rank_ok = bool(np.all(singular[:, -1] > RANK_TOLERANCE * singular[:, 0]))
    holds = annihilation.holds and condition2 and rank_ok
    first = forward_sweep().first
    status, differences = symbolic_status(
        list((jacobian * first.quotient_input)[:2, 0]), numeric_holds=annihilation.holds
    )
    preceding_values = context.evaluate_with(list(preceding), Z_HAT, z_hat)
    relative_applied = np.einsum("nij,nj->ni", jacobian_values, preceding_values)[:, :2]
    relative = compare(relative_applied, np.zeros((context.samples, 2)))
    round_trip = printed.subs(dict(zip(Z_HAT, printed_inverse)), simultaneous=True) - sp.Matrix(Y)
    y_values = context.evaluate_with(list(printed), Z_HAT, z_hat)
    round_values = context.evaluate_with(list(round_trip), Y, y_values)
    inverse_comparison = compare(round_values, np.zeros_like(round_values))
    inverse_status, _ = symbolic_status(list(round_trip), numeric_holds=inverse_comparison.holds)
    readings = (
        Reading.of("relative to the printed (8): the first two components annihilate the printed ĝ_z",
                   relative),
        Reading.of("the printed Φ_z⁻¹ inverts the printed Φ_z: Φ_z(Φ_z⁻¹(y)) = y", inverse_comparison,
                   symbolic=inverse_status),
    )
    corrected = None
    if not holds:
        derived = forward_sweep().second.phi_z
        derived_jacobian = context.evaluate_with(
            list(derived.jacobian(sp.Matrix(Z_HAT))), Z_HAT, z_hat
        ).reshape(context.samples, 3, 3)
        derived_applied = np.einsum("nij,nj->ni", derived_jacobian, true_input)[:, :2]
        corrected = Corrected(derived, float(np.max(np.abs(derived_applied))))
    return Outcome(
        holds=holds, max_residual=annihilation.max_residual, symbolic=status, readings=readings,
        corrected=corrected,
        note=(
            "Φ_z,1 and Φ_z,2 are invariants of the true ĝ_z"
            if annihilation.holds
            else row_note(annihilation, names=("∂Φ_z,1/∂ẑ·ĝ_z", "∂Φ_z,2/∂ẑ·ĝ_z"), reference="zero")
        ),
        details={
            "row_residuals": list(annihilation.row_residuals),
            "min_abs_psi_rate": float(np.min(np.abs(applied[:, 2]))),
            "symbolic_differences": differences,
        },
    )


# -- ζ ---------------------------------------------------------------------------------------------------


def context_zeta_findings(context: CheckContext) -> ZetaFindings:
    """ζ findings (cached per constants) for the context's parameters."""
    return zeta_findings(context.constants.c1, context.constants.c2, context.constants.c3)


def _derived_zeta_slope() -> sp.Expr:
    """−ĝ_z,1/ĝ_z,2 of the toolkit's ĝ_z: the slope dz2/dz1 ratio the second subsidiary system integrates."""
    first = forward_sweep().first
    return tidy(-first.quotient_input[0] / first.quotient_input[1])


def zeta_truth(context: CheckContext, *, printed: sp.Expr) -> Outcome:
    """ζ's printed integrand against M12/M11 of the true mass matrix; both closed forms against quadrature."""
    angles = context.states[:, 1]
    mass = context.model.mass_matrix(context.states[:, :2])
    truth = mass[:, 0, 1] / mass[:, 0, 0]
    printed_values = evaluate(printed.subs(z2, x2), context.x_values(), context.samples)
    comparison = compare(printed_values, truth)
    status, _ = symbolic_status([printed - _derived_zeta_slope()], numeric_holds=comparison.holds)
    findings = context_zeta_findings(context)
    tolerance = ATOL
    period_error = abs(findings.period_increment - findings.period_increment_quadrature)

    def corrected() -> tuple[sp.Expr, float]:
        slope = _derived_zeta_slope()
        slope_values = evaluate(slope.subs(z2, x2), context.x_values(), context.samples)
        return slope, compare(slope_values, truth).max_residual

    readings = (
        Reading.within(
            "the continuous-branch closed form against scipy quadrature on "
            f"[−{2 * findings.periods + 1}π, {2 * findings.periods + 1}π]",
            findings.continuous_vs_quadrature, tolerance,
        ),
        Reading.within(
            "the principal-branch closed form (2 arctan(r tan(z/2))) against quadrature on (−π, π)",
            findings.principal_vs_quadrature_in_principal_interval, tolerance,
        ),
        Reading.within(
            "the principal-branch closed form against quadrature on the whole interval",
            findings.principal_vs_quadrature_whole_interval, tolerance,
            note="offset by n (Δ − π) on ((2n−1)π, (2n+1)π)",
        ),
        Reading.within(
            "ζ(z + 2π) − ζ(z) of the continuous closed form equals the quadrature over one period",
            period_error, tolerance,
        ),
    )
    return outcome_of(
        comparison,
        symbolic=status, readings=readings, corrected=corrected,
        note=(
            ("ζ' = M12/M11" if comparison.holds else "ζ' ≠ M12/M11")
            + f"; ζ(z + 2π) − ζ(z) = {findings.period_increment:.12g}; "
            f"principal form jumps by {findings.jump_size_formula:.6g} at z = (2n+1)π"
        ),
        details={
            "findings": findings.as_dict(),
            "sampled_angles_range": [float(np.min(angles)), float(np.max(angles))],
        },
    )


def zeta_singularity_truth(context: CheckContext) -> Outcome:
    """The claim of Section III-B that ζ is undefined at the equilibria with x2 = π."""
    findings = context_zeta_findings(context)
    claim_holds = not findings.singularity_is_artefact
    readings = (
        Reading(
            premise="ζ read as the principal closed form 2 arctan(r tan(z/2)): undefined at z = (2n+1)π",
            verdict=verdict_of(findings.jumps_only_at_odd_multiples_of_pi and len(findings.jumps) > 0),
            max_residual=max((abs(jump.size) for jump in findings.jumps), default=0.0),
            note="measure: the size of its jump there",
        ),
    )
    continuous = zeta_expression(z2, c1, c2, c3, branch="continuous")
    corrected = Corrected(continuous, findings.continuous_vs_quadrature)
    return Outcome(
        holds=claim_holds, max_residual=findings.continuous_mismatch_at_pi, symbolic="not applicable",
        readings=readings, corrected=None if claim_holds else corrected, note=findings.statement(),
        details={
            "integrand_min": findings.integrand_min,
            "integrand_max": findings.integrand_max,
            "integrand_at_pi": findings.integrand_at_pi,
            "denominator_min": findings.denominator_min,
            "jump_size": findings.jump_size_formula,
            "jump_locations": [jump.location for jump in findings.jumps],
        },
    )


# -- the table -------------------------------------------------------------------------------------------

SUBSIDIARY_SECOND = EquationSpec(
    id="subsidiary_second", title="the Lagrange subsidiary system for ĝ_z",
    source="the system after eq. (8), Section III-A",
    transcriptions={
        "printed": section3a.SUBSIDIARY_SECOND_AS_PRINTED,
        "preceding": section3a.EQ8_GHAT_AS_PRINTED,
    },
    truth=subsidiary_second_truth, measure="max sin∠(printed direction, true ĝ_z) (parallel: 0)",
    premise="direction (1, d2/a2, 0) read off the printed members; true ĝ_z from the dynamics at "
        "ẑ = Φ(x)[:3]",
    corrected_premise="the toolkit's ĝ_z",
)

PHI_Z = EquationSpec(
    id="phi_z", title="the second diffeomorphism Φ_z(ẑ)", source="Φ_z and Φ_z⁻¹ after eq. (8), Section III-A",
    transcriptions={
        "printed": section3a.PHI_Z_AS_PRINTED,
        "printed_inverse": section3a.PHI_Z_INVERSE_AS_PRINTED,
        "preceding": section3a.EQ8_GHAT_AS_PRINTED,
    },
    truth=phi_z_truth,
    latex=lambda *, printed, printed_inverse, **_: (
        rf"\Phi_z = {display_latex(printed)},\quad \Phi_z^{{-1}} = {display_latex(printed_inverse)}"
    ),
    measure="max |∂Φ_z,i/∂ẑ · ĝ_z|, i = 1, 2, with the true ĝ_z (holds when within tolerance, rank 3 and "
        "∂ψ/∂ẑ · ĝ_z ≠ 0)",
    premise="true ĝ_z from the dynamics at ẑ = Φ(x)[:3] of the printed Φ",
    corrected_premise="the toolkit's second reduction",
)

ZETA = EquationSpec(
    id="zeta", title="ζ(z2), its integrand, closed forms and period increment",
    source="ζ after Φ_z, Section III-A", transcriptions={"printed": section3a.ZETA_INTEGRAND_AS_PRINTED},
    truth=zeta_truth,
    latex=lambda *, printed: r"\zeta'(z_2) = " + display_latex(printed),
    measure="max |printed integrand − M12(q)/M11(q)| of the physical mass matrix at the sampled x2",
    premise="ζ' compared with M12/M11 of the physical mass matrix, the ratio |dz1/dz2| along the true ĝ_z "
        "(its sign is examined by subsidiary_second and phi_z)",
    corrected_premise="ζ' = −ĝ_z,1/ĝ_z,2 of the toolkit's ĝ_z",
)

ZETA_SINGULARITY = EquationSpec(
    id="zeta_singularity", title="ζ is undefined at the equilibria with x2 = π",
    source="end of Section III-B", claim=section3a.ZETA_SINGULARITY_CLAIM, truth=zeta_singularity_truth,
    # The offset quoted is qtoolkit.method.zeta.CONTINUITY_OFFSET.
    measure="|ζ(π⁺) − ζ(π⁻)| of ζ as the integral (continuous branch, one-sided values at π ± 1e-6 "
        "corrected to first order); the claim would need it, or the integrand, to be unbounded",
    premise="ζ is the integral ∫_0^z ζ' (the printed definition), evaluated by its continuous closed form",
    corrected_premise="ζ on all of ℝ (continuous branch)",
)

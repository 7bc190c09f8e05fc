r"""The first reduction of Section III-A checked: Φ (4) and the quotient dynamics (6)–(8).

Each check compares the printed form with the chain rule along the physical dynamics at ẑ = Φ(x)
of the printed Φ, and reads it also relative to the printed equations before it, which shows where
an error is inherited (:mod:`qtoolkit.checks.context`).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from qtoolkit.checks.comparison import (
    ATOL, RANK_TOLERANCE, compare, evaluate, evaluate_rows, row_note, symbolic_status
)
from qtoolkit.checks.context import X, Z_HAT, CheckContext, printed_phi_inverse
from qtoolkit.checks.display import display_latex, display_string
from qtoolkit.checks.equation_results import Reading
from qtoolkit.checks.equation_spec import Corrected, EquationSpec, Outcome, outcome_of
from qtoolkit.core.notation import Z, u, x3, x4, z4
from qtoolkit.method.sweep import forward_sweep, tidy, undamped_lumped_fields
from qtoolkit.paper import section2, section3a

__all__ = ["EQ4", "EQ6", "EQ6_AFFINE_IN_Z4", "EQ7", "EQ8", "Z4_STEPS"]

#: The steps of z4 = x3 (up, then down) [rad/s] over which the slopes of the true quotient rates are
#: compared; unequal, so that a quadratic term in z4 cannot give equal slopes.
Z4_STEPS = (1.0, 1.7)


def _phi_equals_toolkit(printed_phi: sp.Matrix) -> bool:
    return all(tidy(entry) == 0 for entry in printed_phi - forward_sweep().first.phi)


# -- eq. (4) -----------------------------------------------------------------------------------------


def eq4_truth(context: CheckContext, *, printed: sp.Matrix) -> Outcome:
    """Φ of eq. (4): its first three components annihilate g, ψ = Φ4 satisfies (2), rank ∂Φ/∂x = 4."""
    jacobian = printed.jacobian(sp.Matrix(X))
    true_g = context.model.g(context.states)
    annihilated = context.directional_along(list(printed[:3]), true_g)
    annihilation = compare(annihilated, np.zeros_like(annihilated))
    psi_rate = context.directional_along([printed[3]], true_g)[:, 0]
    jacobian_values = context.evaluate_in_x(list(jacobian)).reshape(context.samples, 4, 4)
    singular_values = np.linalg.svd(jacobian_values, compute_uv=False)
    smallest = singular_values[:, -1]
    rank_tolerance = RANK_TOLERANCE * singular_values[:, 0]
    ranks = np.sum(singular_values > rank_tolerance[:, None], axis=1)
    rank_ok = bool(np.all(ranks == section3a.EQ4_RANK_AS_PRINTED))
    condition2_ok = bool(np.min(np.abs(psi_rate)) > ATOL)
    holds = annihilation.holds and rank_ok and condition2_ok

    _, lumped_g = undamped_lumped_fields()
    status, differences = symbolic_status(list(jacobian[:3, :] * lumped_g), numeric_holds=annihilation.holds)

    printed_g = context.evaluate_in_x(list(section2.G_AS_PRINTED))
    printed_section2 = context.directional_along(list(printed[:3]), printed_g)
    relative = compare(printed_section2, np.zeros_like(printed_section2))
    toolkit_phi = forward_sweep().first.phi
    same_symbolically = _phi_equals_toolkit(printed)
    same = compare(context.evaluate_in_x(list(printed)), context.evaluate_in_x(list(toolkit_phi)))
    readings = (
        Reading.of(
            "relative to the printed Section II: the first three components annihilate the printed g = "
            "(0, 0, g3, g4)",
            relative,
            note=row_note(relative, names=("φ1", "φ2", "φ3"), reference="zero"),
        ),
        Reading.of(
            "the printed Φ equals the toolkit's Φ (recomputed from the Lagrange subsidiary system, ψ = x3)",
            same,
            symbolic="zero" if same_symbolically else ("nonzero" if not same.holds else "undecided"),
        ),
    )
    determinant = sp.factor(jacobian.det())
    note_parts = [
        "φ1..φ3 annihilate g"
        if annihilation.holds
        else row_note(annihilation, names=("φ1", "φ2", "φ3"), reference="zero"),
        f"rank {sorted(set(ranks.tolist()))} at the samples (det ∂Φ/∂x = {display_string(determinant)})",
        f"min |∂ψ/∂x g| = {np.min(np.abs(psi_rate)):.3g}",
    ]
    corrected = None
    if not holds:
        residual = float(np.max(np.abs(context.directional_along(list(toolkit_phi[:3]), true_g))))
        corrected = Corrected(toolkit_phi, residual)
    return Outcome(
        holds=holds, max_residual=annihilation.max_residual, symbolic=status, readings=readings,
        corrected=corrected, note="; ".join(note_parts),
        details={
            "annihilation_residual": annihilation.max_residual,
            "rank_at_samples": sorted(set(ranks.tolist())),
            "min_singular_value": float(np.min(smallest)),
            "max_singular_value": float(np.max(singular_values[:, 0])),
            "jacobian_determinant": display_string(determinant),
            "min_abs_psi_rate_along_g": float(np.min(np.abs(psi_rate))),
            "symbolic_differences": differences,
        },
    )


# -- eq. (6) and its affinity in z4 ----------------------------------------------------------------------


def eq6_truth(context: CheckContext, *, printed: sp.Matrix) -> Outcome:
    """The three quotient equations (6) against the chain rule along the true dynamics."""
    phi = section3a.EQ4_PHI_AS_PRINTED
    truth = context.rates_along_dynamics(list(phi[:3]))
    z = context.printed_z
    printed_values = context.evaluate_with(list(printed), Z, z)
    comparison = compare(printed_values, truth)
    derived = forward_sweep().first.f_z[:3, 0]
    if _phi_equals_toolkit(phi):
        status, differences = symbolic_status(list(printed - derived), numeric_holds=comparison.holds)
    else:
        status, differences = "not applicable", []

    xdot_section2 = (
        context.evaluate_in_x(list(section2.F_AS_PRINTED))
        + context.evaluate_in_x(list(section2.G_AS_PRINTED)) * context.inputs[:, None]
    )
    relative_truth = context.directional_along(list(phi[:3]), xdot_section2)
    relative = compare(printed_values, relative_truth)
    reading = Reading.of(
        "relative to the printed Section II: (6) re-derived as (∂Φ/∂x)(f + g u) from the printed f, g and "
        "the printed Φ",
        relative,
        note=row_note(relative, names=("ż1", "ż2", "ż3"), reference="the re-derived rates"),
    )
    return outcome_of(
        comparison,
        symbolic=status, readings=(reading,),
        corrected=lambda: (derived, compare(context.evaluate_with(list(derived), Z, z), truth).max_residual),
        note=row_note(comparison, names=("ż1", "ż2", "ż3")),
        details={
            "row_residuals": list(comparison.row_residuals),
            "failing_rows": comparison.failing_rows(),
            "rows_equal_to_minus_truth": list(comparison.opposite_sign_rows),
            "symbolic_differences": differences,
        },
    )


def eq6_affine_truth(context: CheckContext, *, printed: sp.Matrix) -> Outcome:
    """The claim that the quotient dynamics (6) are affine in z4 (Property (ii)), on the true rates."""
    phi = section3a.EQ4_PHI_AS_PRINTED
    z = context.printed_z
    zeros = np.zeros(context.samples)
    up, down = Z4_STEPS
    representatives = (z[:, 3], z[:, 3] + up, z[:, 3] - down)
    rates = []
    for representative in representatives:
        shifted = z.copy()
        shifted[:, 3] = representative
        states = context.states_from_printed_z(shifted)
        rates.append(context.rates_along_dynamics(list(phi[:3]), states, zeros))
    slope_a = (rates[1] - rates[0]) / up
    slope_b = (rates[0] - rates[2]) / down
    comparison = compare(slope_a, slope_b)
    derived = forward_sweep().first.f_z[:3, 0]
    second = [sp.diff(entry, z4, 2) for entry in derived]
    status, differences = symbolic_status(second, numeric_holds=comparison.holds)
    printed_second = [tidy(sp.diff(entry, z4, 2)) for entry in printed]
    printed_affine = all(entry == 0 for entry in printed_second)
    drift, _ = undamped_lumped_fields()
    quadratic = [sp.Poly(sp.expand(entry), x3, x4).total_degree() for entry in drift[2:]]
    return outcome_of(
        comparison,
        symbolic=status,
        readings=(Reading.exact("the printed (6) itself: ∂²/∂z4² of each row", printed_affine),),
        note=(
            "the true quotient rates are affine in z4 although f3, f4 have degree "
            f"{max(quadratic)} in (x3, x4)"
            if comparison.holds
            else "the true quotient rates are not affine in z4"
        ),
        details={"symbolic_second_derivatives": differences, "degree_of_f3_f4_in_rates": quadratic},
    )


# -- eq. (7) ---------------------------------------------------------------------------------------------


def eq7_truth(context: CheckContext) -> Outcome:
    """ż4 = f_z4 + g_z4 u with f_z4, g_z4 the 4th rows of (5): the input enters only there.

    The printed (7) has no formula of its own (f_z4, g_z4 are defined by (5)). What is checked is
    that (5) built from the printed Φ puts the input in the 4th row alone, with g_z4 ≠ 0, and that
    this row is the true ż4.
    """
    phi = section3a.EQ4_PHI_AS_PRINTED
    inverse = printed_phi_inverse()
    f_lumped, g_lumped = undamped_lumped_fields()
    row4 = phi[3:4, :].jacobian(sp.Matrix(X))
    f_z4 = (row4 * f_lumped)[0].subs(inverse, simultaneous=True)
    g_z4 = (row4 * g_lumped)[0].subs(inverse, simultaneous=True)
    g_z_first = [
        (phi[i:i + 1, :].jacobian(sp.Matrix(X)) * g_lumped)[0].subs(inverse, simultaneous=True)
        for i in range(3)
    ]
    z = context.printed_z
    values = context.with_values(Z, z)
    g_z4_values = evaluate(g_z4, values, context.samples)
    model_rate = evaluate(f_z4, values, context.samples) + g_z4_values * context.inputs
    truth = context.rates_along_dynamics([phi[3]])[:, 0]
    rate = compare(model_rate, truth)
    first_rows = evaluate_rows(g_z_first, values, context.samples)
    input_only = compare(first_rows, np.zeros_like(first_rows))
    condition2 = bool(np.min(np.abs(g_z4_values)) > ATOL)
    holds = rate.holds and input_only.holds and condition2
    status, differences = symbolic_status(g_z_first, numeric_holds=input_only.holds)

    section2_rate = (row4 * section2.F_AS_PRINTED)[0] + (row4 * section2.G_AS_PRINTED)[0] * u
    relative = compare(context.evaluate_in_x([section2_rate])[:, 0], truth)
    toolkit_first = forward_sweep().first
    toolkit_rate = evaluate(toolkit_first.z4_drift, values, context.samples) + evaluate(
        toolkit_first.z4_input, values, context.samples
    ) * context.inputs
    toolkit = compare(toolkit_rate, truth)
    readings = (
        Reading.of("f_z4, g_z4 from the printed Section II f3, g3 (ψ = x3), against the true ẋ3", relative),
        Reading.of("f_z4, g_z4 of the toolkit's first reduction (sweep.py), against the true ż4", toolkit),
    )
    corrected = None
    if not holds:
        corrected = Corrected(
            sp.Eq(section3a.z4_rate_symbol, toolkit_first.z4_drift + toolkit_first.z4_input * u),
            toolkit.max_residual,
        )
    return Outcome(
        holds=holds, max_residual=max(rate.max_residual, input_only.max_residual), symbolic=status,
        readings=readings, corrected=corrected,
        note=(
            f"g_z = (0, 0, 0, g_z4) with min |g_z4| = {np.min(np.abs(g_z4_values)):.3g}; "
            + ("ż4 = f_z4 + g_z4 u along the dynamics" if rate.holds else "ż4 differs from f_z4 + g_z4 u")
        ),
        details={
            "g_z4": display_string(tidy(g_z4)),
            "min_abs_g_z4": float(np.min(np.abs(g_z4_values))),
            "first_rows_of_g_z_residual": input_only.max_residual,
            "rate_residual": rate.max_residual,
        },
    )


# -- eq. (8) ---------------------------------------------------------------------------------------------


def eq8_truth(
    context: CheckContext, *, drift: sp.Matrix, input_field: sp.Matrix, preceding: sp.Matrix
) -> Outcome:
    """f̂_z and ĝ_z of (8) against the affine split of the true quotient rates."""
    z_hat, true_drift, true_input = context.true_quotient_split
    printed_drift = context.evaluate_with(list(drift), Z_HAT, z_hat)
    printed_input = context.evaluate_with(list(input_field), Z_HAT, z_hat)
    comparison = compare(np.hstack([printed_drift, printed_input]), np.hstack([true_drift, true_input]))
    first = forward_sweep().first
    printed_both = sp.Matrix.hstack(drift, input_field)
    derived_both = sp.Matrix.hstack(first.quotient_drift, first.quotient_input)
    status, differences = symbolic_status(list(printed_both - derived_both), numeric_holds=comparison.holds)

    split_drift = preceding.subs(z4, 0)
    split_input = preceding.diff(z4)
    relative_values = context.evaluate_with([*split_drift, *split_input], Z_HAT, z_hat)
    relative = compare(np.hstack([printed_drift, printed_input]), relative_values)
    relative_status, _ = symbolic_status(
        list(printed_both - sp.Matrix.hstack(split_drift, split_input)), numeric_holds=relative.holds
    )
    names = ("f̂1", "f̂2", "f̂3", "ĝ1", "ĝ2", "ĝ3")
    reading = Reading.of(
        "relative to the printed (6): f̂ = (6) at z4 = 0, ĝ = ∂(6)/∂z4",
        relative,
        symbolic=relative_status,
        note=row_note(relative, names=names, reference="the split of the printed (6)"),
    )

    def corrected() -> tuple[sp.Matrix, float]:
        derived_values = context.evaluate_with([*first.quotient_drift, *first.quotient_input], Z_HAT, z_hat)
        return derived_both, compare(derived_values, np.hstack([true_drift, true_input])).max_residual

    return outcome_of(
        comparison,
        symbolic=status, readings=(reading,), corrected=corrected, note=row_note(comparison, names=names),
        details={
            "entry_residuals": dict(zip(names, comparison.row_residuals)),
            "failing_entries": [names[row - 1] for row in comparison.failing_rows()],
            "entries_equal_to_minus_truth": [names[row - 1] for row in comparison.opposite_sign_rows],
            "symbolic_differences": differences,
        },
    )


# -- the table -------------------------------------------------------------------------------------------

EQ4 = EquationSpec(
    id="eq4", title="the first diffeomorphism Φ(x)", source="eq. (4), Section III-A",
    transcriptions={"printed": section3a.EQ4_PHI_AS_PRINTED}, truth=eq4_truth,
    measure="max |∂φ_i/∂x · g(x)|, i = 1, 2, 3 (holds when ≤ tolerance, rank ∂Φ/∂x = 4 and ∂ψ/∂x · g ≠ 0 at "
        "every sample)",
    # The SVD tolerance quoted is RANK_TOLERANCE.
    premise="g(x) of the toolkit's physical model; rank by SVD with tolerance 1e-9·σ_max",
    corrected_premise="the toolkit's first reduction",
)

EQ6 = EquationSpec(
    id="eq6", title="the quotient dynamics (ż1, ż2, ż3)", source="eq. (6), Section III-A",
    transcriptions={"printed": section3a.EQ6_AS_PRINTED}, truth=eq6_truth,
    measure="max |printed − (∂Φ_{1..3}/∂x) ẋ| at random (x, u) (holds when within tolerance)",
    premise="z = Φ(x) of the printed eq. (4); ẋ from the toolkit's physical model",
    corrected_premise="z = Φ(x) of eq. (4) (the toolkit's Φ is the printed one)",
)

EQ6_AFFINE_IN_Z4 = EquationSpec(
    id="eq6_affine_in_z4", title="(6) is affine in z4 (Property (ii) of the first reduction)",
    source="text after eq. (7), Section III-A", claim=section3a.EQ6_AFFINE_CLAIM,
    transcriptions={"printed": section3a.EQ6_AS_PRINTED}, truth=eq6_affine_truth,
    measure="max |difference of the slopes of the true (ż1, ż2, ż3) in z4 over two intervals| (affine: 0)",
    # The steps quoted are Z4_STEPS.
    premise="true rates along the physical dynamics at fixed ẑ = Φ(x)[:3] of the printed Φ, z4 varied by +1 "
        "and −1.7",
)

EQ7 = EquationSpec(
    id="eq7", title="the representative's rate ż4 = f_z4 + g_z4 u",
    source="eq. (7), Section III-A (with f_z, g_z of eq. (5))", truth=eq7_truth,
    shown=lambda: section3a.EQ7_AS_PRINTED,
    latex=lambda: display_latex(section3a.EQ7_AS_PRINTED) + r"\quad\text{(" + section3a.EQ7_DEFINITION + ")}",
    measure="max of |f_z4 + g_z4 u − ż4| along the physical dynamics and |first three rows of g_z| "
        "(holds when both within tolerance and g_z4 ≠ 0)",
    premise="f_z, g_z of (5) computed from the printed Φ and the toolkit's lumped model, at z = Φ(x)",
    corrected_premise="the toolkit's first reduction",
)

EQ8 = EquationSpec(
    id="eq8", title="the quotient drift f̂_z and input field ĝ_z", source="eq. (8), Section III-A",
    transcriptions={
        "drift": section3a.EQ8_FHAT_AS_PRINTED,
        "input_field": section3a.EQ8_GHAT_AS_PRINTED,
        "preceding": section3a.EQ6_AS_PRINTED,
    },
    truth=eq8_truth, shown=lambda *, drift, input_field, **_: sp.Matrix.hstack(drift, input_field),
    latex=lambda *, drift, input_field, **_: (
        rf"\hat f_z = {display_latex(drift)},\quad \hat g_z = {display_latex(input_field)}"
    ),
    measure="max |printed − true| over the six entries (columns f̂_z, ĝ_z)",
    premise="ẑ = Φ(x)[:3] of the printed Φ; true split f̂ = R(ẑ, 0), ĝ = R(ẑ, 1) − R(ẑ, 0) of the true "
        "projected rates R",
    corrected_premise="ẑ of eq. (4); columns (f̂_z, ĝ_z)",
)

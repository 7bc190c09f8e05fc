r"""The second reduction of Section III-A checked: the reduced system (9)–(11) and y1, y2 in x.

(9)–(11) are read in every reading of the coordinates (:func:`qtoolkit.checks.context.coordinate_readings`);
the main premise is the toolkit's coordinates, the only reading in which y1 is an invariant of the
true ĝ_z, so that a reduced system in (y1, y2) with y3 as input exists at all. Each is also
re-derived from the printed (8) through the printed Φ_z (``relative``), with no dynamics involved.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import sympy as sp

from qtoolkit.checks.comparison import ATOL, RTOL, Comparison, compare, evaluate, row_note, symbolic_status
from qtoolkit.checks.context import X, Z_HAT, CheckContext, Coordinates, toolkit_w_inverse
from qtoolkit.checks.display import display_latex, display_string
from qtoolkit.checks.equation_results import Reading, verdict_of
from qtoolkit.checks.equation_spec import TOOLKIT_COORDINATES, EquationSpec, Outcome, outcome_of
from qtoolkit.core.notation import Y, x1, x2, y3, z4
from qtoolkit.method.sweep import forward_sweep
from qtoolkit.paper import section3a

__all__ = ["EQ9", "EQ9_10_NOT_AFFINE_IN_Y3", "EQ10", "EQ11", "Y1", "Y2", "Y3_STEPS", "reading_comparisons"]

#: The steps of y3 (up, then down) [rad] over which the slopes of the true reduced rates are
#: compared; unequal, so that a quadratic term in y3 cannot give equal slopes.
Y3_STEPS = (0.4, 0.7)


def _relative_second_reduction(
    drift: sp.Matrix, input_field: sp.Matrix, phi_z: sp.Matrix, phi_z_inverse: sp.Matrix
) -> sp.Matrix:
    """ẏ re-derived from printed (8) through printed Φ_z: (∂Φ_z/∂ẑ)(f̂ + ĝ z4) at ẑ = Φ_z⁻¹(y)."""
    rates = phi_z.jacobian(sp.Matrix(Z_HAT)) * (drift + input_field * z4)
    return rates.subs(dict(zip(Z_HAT, phi_z_inverse)), simultaneous=True)


def _w_at_samples(context: CheckContext, coordinates: Coordinates) -> np.ndarray:
    """w = (y1, y2, y3, z4) of a reading of the coordinates at the sampled x."""
    return np.hstack(
        [context.evaluate_in_x(list(coordinates.y_in_x)), context.evaluate_in_x([coordinates.z4_in_x])]
    )


def reading_comparisons(context: CheckContext, row: int, printed: sp.Expr) -> dict[str, Comparison]:
    """Per coordinate reading: the printed rate of y_{row+1} against the chain rule along the dynamics."""
    comparisons = {}
    for key, coordinates in context.coordinates.items():
        truth = context.rates_along_dynamics([coordinates.y_in_x[row]])
        comparisons[key] = compare(
            context.evaluate_with([printed], (*Y, z4), _w_at_samples(context, coordinates)), truth
        )
    return comparisons


def reduced_rate_truth(
    context: CheckContext,
    *,
    identifier: str,
    row: int,
    printed: sp.Expr,
    derived: sp.Expr,
    companion: tuple[str, int, sp.Expr] | None = None,
) -> Outcome:
    """ẏ_{row+1} of (9), (10) or (11) in every reading of the coordinates; main: the toolkit's.

    ``companion`` = (id, row, printed expression) of the other equation of the pair (9)–(10): the
    note then says under which readings both printed equations hold.
    """
    comparisons = reading_comparisons(context, row, printed)
    main = comparisons["toolkit"]
    status, differences = symbolic_status([printed - derived], numeric_holds=main.holds)
    readings = [
        Reading.of(
            context.coordinates[key].premise,
            comparisons[key],
            note=row_note(comparisons[key], names=(f"ẏ{row + 1}",)),
        )
        for key in ("printed_phi_z", "printed_q")
    ]
    relative_rates = _relative_second_reduction(
        section3a.EQ8_FHAT_AS_PRINTED,
        section3a.EQ8_GHAT_AS_PRINTED,
        section3a.PHI_Z_AS_PRINTED,
        section3a.PHI_Z_INVERSE_AS_PRINTED,
    )
    point = _w_at_samples(context, context.coordinates["printed_phi_z"])
    relative = compare(
        context.evaluate_with([printed], (*Y, z4), point),
        context.evaluate_with([relative_rates[row]], (*Y, z4), point),
    )
    relative_status, relative_differences = symbolic_status(
        [printed - relative_rates[row]], numeric_holds=relative.holds
    )
    readings.append(
        Reading.of(
            "relative to the printed (8) through the printed Φ_z, Φ_z⁻¹ (no dynamics involved)",
            relative,
            symbolic=relative_status,
        )
    )
    holding = [key for key, comparison in comparisons.items() if comparison.holds]
    note = (
        "holds in the toolkit's coordinates" if main.holds else row_note(main, names=(f"ẏ{row + 1}",))
    ) + "; readings where it holds: " + (", ".join(holding) if holding else "none")
    details: dict = {
        "reading_verdicts": {key: verdict_of(comparison.holds) for key, comparison in comparisons.items()},
        "symbolic_differences": differences,
        "relative_symbolic_difference": relative_differences,
    }
    if companion is not None:
        other_id, other_row, other_printed = companion
        other = reading_comparisons(context, other_row, other_printed)
        both = [key for key in comparisons if comparisons[key].holds and other[key].holds]
        details["readings_where_both_hold"] = both
        note += f"; readings where the printed {identifier} and {other_id} both hold: " + (
            ", ".join(both) if both else "none"
        )
    return outcome_of(
        main,
        symbolic=status, readings=readings,
        corrected=lambda: (derived, reading_comparisons(context, row, derived)["toolkit"].max_residual),
        note=note, details=details,
    )


def not_affine_in_y3_truth(context: CheckContext, *, printed: tuple[sp.Expr, sp.Expr]) -> Outcome:
    """The claim that (9)–(10) are not affine in y3, on the true reduced rates (toolkit's coordinates)."""
    coordinates = context.coordinates["toolkit"]
    y_values = context.evaluate_in_x(list(coordinates.y_in_x))
    inverse = toolkit_w_inverse()
    zeros = np.zeros(context.samples)
    up, down = Y3_STEPS
    rates = []
    for step in (0.0, up, -down):
        w = np.column_stack([y_values[:, 0], y_values[:, 1], y_values[:, 2] + step, context.states[:, 2]])
        states = context.evaluate_with([inverse[state] for state in X], (*Y, z4), w)
        rates.append(context.rates_along_dynamics(list(coordinates.y_in_x[:2]), states, zeros))
    departure = np.abs((rates[1] - rates[0]) / up - (rates[0] - rates[2]) / down)
    measure = float(np.max(departure))
    not_affine = bool(measure > ATOL + RTOL * float(np.max(np.abs(rates[0]))))
    derived = forward_sweep().second.reduced
    second_derivatives = [sp.diff(entry, y3, 2) for entry in derived]
    printed_second = [sp.diff(entry, y3, 2) for entry in printed]
    printed_values = np.stack(
        [evaluate(entry, context.with_values(Y, y_values), context.samples) for entry in printed_second],
        axis=-1,
    )
    printed_measure = float(np.max(np.abs(printed_values)))
    reading = Reading(
        "the printed (9)–(10): max |∂²/∂y3²| at the sampled y", verdict_of(printed_measure > ATOL),
        printed_measure,
    )
    return Outcome(
        holds=not_affine, max_residual=measure,
        symbolic="nonzero" if any(entry != 0 for entry in second_derivatives) and not_affine else "undecided",
        readings=(reading,), note=f"the true reduced rates are {'not ' if not_affine else ''}affine in y3",
        details={"second_derivatives_in_y3": [display_string(entry) for entry in second_derivatives]},
    )


# -- y1, y2 in the original variables ----------------------------------------------------------------------


def y1_truth(context: CheckContext, *, printed: sp.Expr) -> Outcome:
    """y1 as printed in the original variables against the toolkit's y1(x)."""
    derived = forward_sweep().second.y_in_x[0]
    printed_values = context.evaluate_in_x([printed])
    comparison = compare(printed_values, context.evaluate_in_x([derived]))
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    main = context.coordinates["printed_phi_z"]
    internal = compare(printed_values, context.evaluate_in_x([main.y_in_x[0]]))
    internal_status, internal_differences = symbolic_status(
        [printed - main.y_in_x[0]], numeric_holds=internal.holds
    )
    q_as_x = section3a.Y1_AS_PRINTED_IN_Q.subs({section3a.q1: x1, section3a.q2: x2}, simultaneous=True)
    as_x = compare(context.evaluate_in_x([q_as_x]), context.evaluate_in_x([derived]))
    upright_values = {**context.constant_values, **dict(zip(X, np.zeros(4)))}
    upright = evaluate(printed, upright_values, 1)[0]
    derived_upright = evaluate(derived, upright_values, 1)[0]
    readings = (
        Reading.of(
            "relative to the printed Φ_z∘Φ (y1 = z1 − ζ(z2) with z1 = x1)",
            internal,
            symbolic=internal_status,
            note=f"difference {internal_differences[0]}" if not internal.holds else "",
        ),
        Reading.of("q1 read as x1 (y1 = x1 − ζ(x2)), against the toolkit's y1", as_x),
        Reading.within(
            "y1 vanishes at the upright x = 0 (the target of y2d = −k1 y1)", abs(float(upright)), ATOL,
            note=f"the toolkit's y1(0) = {derived_upright:.3g}",
        ),
    )

    def corrected() -> tuple[sp.Expr, float]:
        # The toolkit's y1 is right if it reduces the dynamics: ẏ1 = F1(y2, y3) of the derived (9).
        reduction = reading_comparisons(context, 0, forward_sweep().second.reduced[0])
        return derived, reduction["toolkit"].max_residual

    return outcome_of(
        comparison,
        symbolic=status, readings=readings, corrected=corrected,
        note=(
            "equals the toolkit's y1"
            if comparison.holds
            else f"differs from the toolkit's y1 by {differences[0]}"
        ),
        details={"symbolic_difference": differences[0]},
    )


def y2_truth(context: CheckContext, *, printed: sp.Expr) -> Outcome:
    """y2 as printed against the generalised momentum ∂T/∂q̇1 of the physical model."""
    derived = forward_sweep().second.y_in_x[1]
    mass = context.model.mass_matrix(context.states[:, :2])
    momentum = np.einsum("nj,nj->n", mass[:, 0, :], context.states[:, 2:])
    printed_values = context.evaluate_in_x([printed])
    comparison = compare(printed_values, momentum)
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    toolkit = compare(printed_values, context.evaluate_in_x([derived]))
    return outcome_of(
        comparison,
        symbolic=status,
        readings=(Reading.of("against the toolkit's y2(x) (sweep.py)", toolkit, symbolic=status),),
        corrected=lambda: (derived, compare(context.evaluate_in_x([derived]), momentum).max_residual),
        note=(
            "y2 is the momentum conjugate to q1" if comparison.holds else row_note(comparison, names=("y2",))
        ),
        details={"symbolic_differences": differences},
    )


# -- the table -------------------------------------------------------------------------------------------


def _reduced_rate_spec(
    identifier: str, row: int, printed: sp.Expr, title: str, source: str,
    derived: Callable[[], sp.Expr], companion: tuple[str, int, sp.Expr] | None = None,
) -> EquationSpec:
    """(9), (10), (11): the same measure and premises, one row of ẏ each; ``derived()``: the toolkit's."""

    def truth(context: CheckContext, *, printed: sp.Expr) -> Outcome:
        return reduced_rate_truth(
            context, identifier=identifier, row=row, printed=printed, derived=derived(), companion=companion
        )

    rate = f"ẏ{row + 1}"
    return EquationSpec(
        id=identifier, title=title, source=source, transcriptions={"printed": printed}, truth=truth,
        measure=f"max |printed − {rate}| with {rate} by the chain rule along the physical dynamics",
        premise=TOOLKIT_COORDINATES + " (y1 an invariant of the true ĝ_z)",
        corrected_premise=TOOLKIT_COORDINATES,
    )


EQ9 = _reduced_rate_spec(
    "eq9", 0, section3a.EQ9_AS_PRINTED, "ẏ1 of the reduced system", "eq. (9), Section III-A",
    lambda: forward_sweep().second.reduced[0], companion=("eq10", 1, section3a.EQ10_AS_PRINTED),
)
EQ10 = _reduced_rate_spec(
    "eq10", 1, section3a.EQ10_AS_PRINTED, "ẏ2 of the reduced system", "eq. (10), Section III-A",
    lambda: forward_sweep().second.reduced[1], companion=("eq9", 0, section3a.EQ9_AS_PRINTED),
)
EQ11 = _reduced_rate_spec(
    "eq11", 2, section3a.EQ11_AS_PRINTED, "ẏ3, the rate of the representative y3", "eq. (11), Section III-A",
    lambda: forward_sweep().second.y3_drift + forward_sweep().second.y3_input * z4,
)

EQ9_10_NOT_AFFINE_IN_Y3 = EquationSpec(
    id="eq9_10_not_affine_in_y3",
    title="(9)–(10) are not affine in y3 (Property (ii) fails at the second step)",
    source="text after eq. (10), Section III-A", claim=section3a.EQ9_10_NOT_AFFINE_CLAIM,
    transcriptions={"printed": (section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED)},
    truth=not_affine_in_y3_truth,
    measure="max |difference of the slopes in y3 of the true (ẏ1, ẏ2)| — the claim holds when it is above "
        "tolerance",
    # The steps quoted are Y3_STEPS.
    premise="true rates along the dynamics in the toolkit's coordinates, y3 varied by +0.4 and −0.7 at fixed"
        " (y1, y2, z4)",
)

Y1 = EquationSpec(
    id="y1", title="y1 in the original variables", source="after eq. (11), Section III-A",
    transcriptions={"printed": section3a.Y1_AS_PRINTED}, truth=y1_truth,
    latex=lambda **_: r"y_1 = " + display_latex(section3a.Y1_AS_PRINTED_IN_Q) + r",\ q_1 = x_1 + \pi/2",
    measure="max |printed y1 − the toolkit's y1| at the sampled x",
    premise="q1 = x1 + π/2, q2 = x2 (the paper's definition of x); truth: the toolkit's y1 = Φ_z∘Φ "
        "recomputed",
    corrected_premise="the toolkit's coordinates (residual: ẏ1 of this y1 against the derived (9))",
)

Y2 = EquationSpec(
    id="y2", title="y2 in the original variables", source="after eq. (11), Section III-A",
    transcriptions={"printed": section3a.Y2_AS_PRINTED}, truth=y2_truth,
    latex=lambda **_: r"y_2 = " + display_latex(section3a.Y2_AS_PRINTED_IN_Q),
    measure="max |printed y2 − (M(q) q̇)_1| with M from the physical model",
    premise="q̇ = (x3, x4); y2 = z3 = the momentum conjugate to q1",
    corrected_premise="the toolkit's coordinates",
)

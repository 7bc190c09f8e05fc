r"""The backward sweep of Section III-B checked: the ė1 equation for y3d and the linearised y3d.

The ė1 equation is compared with ė1 = ẏ2 + k1 ẏ1 along the dynamics (y3 = y3d) in the toolkit's
coordinates and in the printed ones; the printed y3d with the toolkit's
(:attr:`qtoolkit.method.backward.BackwardSweep.y3d`) at random y, and with the y3d that the printed
premises give.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from qtoolkit.checks.comparison import compare, symbolic_status
from qtoolkit.checks.context import CheckContext
from qtoolkit.checks.display import display_latex, display_string
from qtoolkit.checks.equation_results import Reading
from qtoolkit.checks.equation_spec import TOOLKIT_COORDINATES, EquationSpec, Outcome, outcome_of
from qtoolkit.core.notation import Y, k1, k2, y1, y2, y3, y3d
from qtoolkit.method.backward import backward_sweep
from qtoolkit.method.sweep import forward_sweep
from qtoolkit.paper import section3a, section3b

__all__ = ["E1_RATE", "Y3D", "Y3D_SAMPLE_HALF_WIDTH", "Y3D_SEED_OFFSET", "linearised_y3d"]

#: y3d is compared at y uniform in (−w, w)³ with this w (y1, y3 in rad, y2 in kg·m²/s): near the
#: upright, where the linearisation is meant to hold.
Y3D_SAMPLE_HALF_WIDTH = 1.0
#: The y samples are drawn from ``default_rng(seed + Y3D_SEED_OFFSET)``, a stream other than the
#: states' (``default_rng(seed)``), so that they do not repeat the sampled angles.
Y3D_SEED_OFFSET = 1
_ORIGIN = {y1: 0, y2: 0, y3: 0}


def linearised_y3d(rate_y1: sp.Expr, rate_y2: sp.Expr) -> sp.Expr:
    """Solve the linearisation at y = 0 of ẏ2 + k1 ẏ1 + k2 (y2 + k1 y1) = 0 for y3 (the paper's step)."""
    return _solve_linearised_for_y3(rate_y2 + k1 * rate_y1 + k2 * (y2 + k1 * y1))


def _solve_linearised_for_y3(residual: sp.Expr) -> sp.Expr:
    """y3 from a1 y1 + a2 y2 + a3 y3 = 0, the linear part of ``residual`` at y = 0."""
    a1, a2, a3 = (sp.cancel(sp.diff(residual, state).subs(_ORIGIN)) for state in (y1, y2, y3))
    if a3 == 0:
        raise ArithmeticError("the linearised ė1 equation does not involve y3")
    return sp.cancel(-(a1 * y1 + a2 * y2) / a3)


def _e1_rate_along_dynamics(context: CheckContext, key: str) -> np.ndarray:
    """ė1 = ẏ2 + k1 ẏ1 along the dynamics at the samples, in the reading ``key`` of the coordinates."""
    reading = context.coordinates[key]
    rates = context.rates_along_dynamics(list(reading.y_in_x[:2]))
    return rates[:, 1] + context.gains[:, 0] * rates[:, 0]


def e1_rate_truth(
    context: CheckContext, *, printed: tuple[sp.Expr, sp.Expr], preceding: tuple[sp.Expr, sp.Expr]
) -> Outcome:
    """The printed ė1 equation (with y3 = y3d) against ė1 = ẏ2 + k1 ẏ1 along the dynamics."""
    left, right = printed
    right_in_y = right.subs(y3d, y3)
    coordinates = context.coordinates
    results = {}
    for key in ("toolkit", "printed_phi_z"):
        y_values = context.evaluate_in_x(list(coordinates[key].y_in_x))
        truth = _e1_rate_along_dynamics(context, key)
        printed_values = context.evaluate_with([right_in_y], Y, y_values)[:, 0]
        results[key] = (compare(printed_values, truth), y_values)
    comparison, y_values = results["toolkit"]
    derived = backward_sweep().e1_rate_equation
    status, differences = symbolic_status([right_in_y - derived], numeric_holds=comparison.holds)
    main_values = results["printed_phi_z"][1]
    rate1, rate2 = preceding
    combinations = {
        "ẏ2 + k1 ẏ1 (as printed in the text) with the printed (9), (10)": rate2 + k1 * rate1,
        "ẏ1 + k1 ẏ2 with the printed (9), (10)": rate1 + k1 * rate2,
    }
    readings = [
        Reading.of(
            coordinates["printed_phi_z"].premise + "; ė1 = ẏ2 + k1 ẏ1 along the dynamics",
            results["printed_phi_z"][0],
        )
    ]
    for label, combination in combinations.items():
        values = context.evaluate_with([right_in_y, combination], Y, main_values)
        relative = compare(values[:, 0], values[:, 1])
        relative_status, _ = symbolic_status([right_in_y - combination], numeric_holds=relative.holds)
        readings.append(
            Reading.of(
                f"relative: the printed right-hand side equals {label}", relative, symbolic=relative_status
            )
        )

    def corrected() -> tuple[sp.Eq, float]:
        derived_values = context.evaluate_with([derived], Y, y_values)[:, 0]
        residual = compare(derived_values, _e1_rate_along_dynamics(context, "toolkit")).max_residual
        return sp.Eq(left, derived.subs(y3, y3d)), residual

    return outcome_of(
        comparison,
        symbolic=status, readings=readings, corrected=corrected,
        note="equals ė1" if comparison.holds else "the printed right-hand side is not ė1 = ẏ2 + k1 ẏ1",
        details={"symbolic_differences": differences},
    )


def y3d_truth(context: CheckContext, *, printed: sp.Expr) -> Outcome:
    """The printed linearised y3d against the toolkit's, and against the printed premises."""
    derived = backward_sweep().y3d
    rng = np.random.default_rng(context.seed + Y3D_SEED_OFFSET)
    y_values = rng.uniform(-Y3D_SAMPLE_HALF_WIDTH, Y3D_SAMPLE_HALF_WIDTH, size=(context.samples, 3))
    printed_values = context.evaluate_with([printed], Y, y_values)[:, 0]
    comparison = compare(printed_values, context.evaluate_with([derived], Y, y_values)[:, 0])
    status, differences = symbolic_status([printed - derived], numeric_holds=comparison.holds)
    left, right = section3b.E1_RATE_EQUATION_AS_PRINTED
    alternatives = {
        "y3d from the linearised printed (9), (10) with ė1 = ẏ2 + k1 ẏ1 (printed premise y1 = x1 − ζ(x2))": (
            linearised_y3d(section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED)
        ),
        "y3d from the linearised printed ė1 equation": _solve_linearised_for_y3(right.subs(y3d, y3) - left),
    }
    readings = []
    for label, alternative in alternatives.items():
        values = context.evaluate_with([alternative], Y, y_values)[:, 0]
        relative = compare(printed_values, values)
        relative_status, _ = symbolic_status([printed - alternative], numeric_holds=relative.holds)
        readings.append(
            Reading.of(
                f"relative: the printed y3d equals the {label}",
                relative,
                symbolic=relative_status, note=f"that y3d = {display_string(alternative)}",
            )
        )

    def corrected() -> tuple[sp.Expr, float]:
        # The toolkit's y3d is right if it solves the linearised ė1 + k2 e1 = 0 of the derived (9), (10).
        reduced = forward_sweep().second.reduced
        residual = reduced[1] + k1 * reduced[0] + k2 * (y2 + k1 * y1)
        linear = sum(sp.cancel(sp.diff(residual, state).subs(_ORIGIN)) * state for state in (y1, y2, y3))
        at_y3d = context.evaluate_with([linear.subs(y3, derived)], Y, y_values)[:, 0]
        return derived, float(np.max(np.abs(at_y3d)))

    return outcome_of(
        comparison,
        symbolic=status, readings=readings, corrected=corrected,
        note="equals the toolkit's y3d" if comparison.holds else "differs from the toolkit's y3d",
        details={"symbolic_differences": differences},
    )


# -- the table -------------------------------------------------------------------------------------------

E1_RATE = EquationSpec(
    id="e1_rate", title="the equation for y3d: −k2 e1 = ė1 with y3 = y3d",
    source="Section III-B, before the linearised y3d",
    transcriptions={
        "printed": section3b.E1_RATE_EQUATION_AS_PRINTED,
        "preceding": (section3a.EQ9_AS_PRINTED, section3a.EQ10_AS_PRINTED),
    },
    truth=e1_rate_truth,
    shown=lambda *, printed, **_: sp.Eq(*printed),
    measure="max |printed right-hand side − ė1| (ė1 = ẏ2 + k1 ẏ1 along the dynamics, y3d = y3) at random x "
        "and k1",
    premise=TOOLKIT_COORDINATES + "; ė1 = ẏ2 + k1 ẏ1 as the text says", corrected_premise=TOOLKIT_COORDINATES,
)

Y3D = EquationSpec(
    id="y3d", title="the linearised y3d(y1, y2)", source="Section III-B, the printed y3d",
    transcriptions={"printed": section3b.Y3D_AS_PRINTED}, truth=y3d_truth,
    latex=lambda *, printed: r"y_{3d} = " + display_latex(printed),
    measure="max |printed y3d − the toolkit's y3d| at random (y1, y2) ∈ (−1, 1)² and gains",
    premise="the toolkit's y3d: the linearisation at 0 of ė1 = −k2 e1 from the derived (9), (10) "
        "(backward.py)",
    corrected_premise="the toolkit's backward sweep (residual: the linearised ė1 + k2 e1 at y3 = y3d)",
)

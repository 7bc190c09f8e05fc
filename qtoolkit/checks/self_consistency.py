r"""The toolkit's own recomputed sweep verified step by step against the dynamics, and ζ against quadrature.

Unlike the checks of the printed equations, every one of these must pass: a failure is a defect of
the toolkit (``qtoolkit equations`` then exits 1).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import sympy as sp

from qtoolkit.checks.comparison import ATOL, evaluate
from qtoolkit.checks.context import X, Z_HAT, CheckContext
from qtoolkit.checks.equation_results import EquationCheck, SelfCheck
from qtoolkit.checks.second_diffeomorphism_checks import context_zeta_findings
from qtoolkit.core.notation import Y, Z, Zeta, c1, c2, c3, u, z2, z4
from qtoolkit.method.sweep import forward_sweep, tidy
from qtoolkit.method.zeta import zeta_derivative

__all__ = ["CORRECTED_FORM_TOLERANCE", "JUMP_SIZE_TOLERANCE", "ZETA_GRID_POINTS", "self_consistency"]

#: A corrected form holds against the dynamics within ten times the checks' :data:`ATOL`: it is
#: compared after one more chain of substitutions than a printed form.
CORRECTED_FORM_TOLERANCE = ATOL * 10
#: The jumps of the principal branch of ζ found numerically agree with the closed form to this
#: [rad]: their sizes come from one-sided values extrapolated to first order from
#: ±:data:`qtoolkit.method.zeta.JUMP_LIMIT_OFFSET` (error ~ ε² |ζ''|), not from an exact limit.
JUMP_SIZE_TOLERANCE = 1e-8
#: Points of the grid on [−3π, 3π] where the derivative of the sympy function ζ is compared.
ZETA_GRID_POINTS = 601


def self_consistency(context: CheckContext, checks: Sequence[EquationCheck] = ()) -> tuple[SelfCheck, ...]:
    """Every step of the recomputed sweep against the physical dynamics, and ζ against quadrature.

    With ``checks``, also that no check is symbolically zero but numerically failing and that
    every corrected form holds.
    """
    sweep = forward_sweep()
    first, second = sweep.first, sweep.second
    results = []

    def add(name: str, description: str, residual: float, tolerance: float = ATOL) -> None:
        passed = bool(np.isfinite(residual) and residual <= tolerance)
        results.append(SelfCheck(name, description, float(residual), tolerance, passed))

    true_g = context.model.g(context.states)
    add("phi_annihilates_g", "the first three components of the toolkit's Φ annihilate the physical g(x)",
        np.max(np.abs(context.directional_along(list(first.phi[:3]), true_g))))
    z = context.evaluate_in_x(list(first.phi))
    round_trip = context.evaluate_with([first.inverse[state] for state in X], Z, z)
    add("phi_inverse", "Φ⁻¹(Φ(x)) = x at the samples", np.max(np.abs(round_trip - context.states)))
    chain = context.rates_along_dynamics(list(first.phi))
    transformed = context.evaluate_with(list(first.f_z + first.g_z * u), Z, z)
    add("first_reduction_chain_rule", "ż by the chain rule along f + g u equals f_z + g_z u at z = Φ(x)",
        np.max(np.abs(chain - transformed) / (1.0 + np.abs(chain))))
    add("g_z_first_rows_zero", "the first three rows of the toolkit's g_z are symbolically 0",
        0.0 if all(tidy(entry) == 0 for entry in first.g_z[:3]) else float("inf"))
    add("first_reduction_affine", "the projected f_z minus f̂_z + ĝ_z z4 is symbolically 0",
        0.0 if all(entry == 0 for entry in first.affine_residual) else float("inf"))
    phi_z_rows = (second.phi_z.jacobian(sp.Matrix(Z_HAT)) * first.quotient_input)[:2, 0]
    add("phi_z_annihilates_ghat", "first two components of the toolkit's Φ_z annihilate its ĝ_z (symbolic)",
        0.0 if all(tidy(entry) == 0 for entry in phi_z_rows) else float("inf"))
    y_values = context.evaluate_in_x(list(second.y_in_x))
    w = np.hstack([y_values, z[:, 3:4]])
    y_chain = context.rates_along_dynamics(list(second.y_in_x))
    y_model = context.evaluate_with([*second.reduced, second.y3_drift + second.y3_input * z4], (*Y, z4), w)
    add("second_reduction_chain_rule", "ẏ by the chain rule along f + g u equals (9)–(11) as derived",
        np.max(np.abs(y_chain - y_model) / (1.0 + np.abs(y_chain))))
    composed = second.phi_z.subs(dict(zip(Z_HAT, first.phi[:3])), simultaneous=True)
    add("y_in_x_is_composition", "y(x) equals Φ_z(Φ(x)[:3])",
        np.max(np.abs(context.evaluate_in_x(list(composed)) - y_values)))
    z4_rate = context.evaluate_with([first.z4_drift + first.z4_input * u], Z, z)[:, 0]
    add("z4_row", "ż4 = f_z4 + g_z4 u equals the chain rule of z4 = ψ(x)",
        np.max(np.abs(z4_rate - chain[:, 3]) / (1.0 + np.abs(chain[:, 3]))))
    findings = context_zeta_findings(context)
    add("zeta_derivative", "d/dz of both closed forms (sympy) is the integrand", findings.derivative_error)
    zeta_grid = np.linspace(-3 * np.pi, 3 * np.pi, ZETA_GRID_POINTS)
    fdiff = evaluate(
        sp.diff(Zeta(z2, c1, c2, c3), z2), {**context.constant_values, z2: zeta_grid}, zeta_grid.size
    )
    add("zeta_fdiff", "the sympy function Zeta differentiates to the integrand",
        np.max(np.abs(fdiff - zeta_derivative(zeta_grid, *context.constants[:3]))))
    add("zeta_continuous_quadrature", "continuous branch equals quadrature on the whole interval",
        findings.continuous_vs_quadrature)
    add("zeta_principal_quadrature", "principal branch equals quadrature on (−π, π)",
        findings.principal_vs_quadrature_in_principal_interval)
    add("zeta_principal_offsets", "principal branch = quadrature − n (Δ − π) on every period",
        findings.principal_offset_error)
    add("zeta_period_increment", "ζ(z + 2π) − ζ(z) equals the quadrature over a period",
        max(
            abs(findings.period_increment - findings.period_increment_quadrature),
            findings.period_increment_closed_form_error,
        ))
    add("zeta_jump_locations", "the principal branch's jumps found numerically lie exactly at (2n+1)π",
        0.0 if findings.jumps_only_at_odd_multiples_of_pi else float("inf"))
    add("zeta_jump_size", "numerical jumps equal the closed-form and sympy one-sided limits",
        max([abs(jump.size - findings.jump_size_formula) for jump in findings.jumps]
            + [abs(findings.jump_size_symbolic - findings.jump_size_formula)]), tolerance=JUMP_SIZE_TOLERANCE)
    if checks:
        disagreeing = [check.id for check in checks if check.symbolic == "zero" and check.verdict == "fails"]
        add("symbolic_numeric_agreement", "no check is symbolically zero but numerically failing"
            + (f" (disagree: {disagreeing})" if disagreeing else ""),
            0.0 if not disagreeing else float("inf"))
        residuals = {
            check.id: check.corrected_residual for check in checks if check.corrected_residual is not None
        }
        wrong = [identifier for identifier, residual in residuals.items() if not residual <= CORRECTED_FORM_TOLERANCE]
        add("corrected_forms_hold", "every corrected form holds against the dynamics"
            + (f" (not: {wrong})" if wrong else ""),
            max(residuals.values(), default=0.0),
            tolerance=CORRECTED_FORM_TOLERANCE)
    return tuple(results)

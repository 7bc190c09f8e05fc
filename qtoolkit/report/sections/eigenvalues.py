"""The backward sweep's closed loop linearised at the upright: three methods, closed form, placement."""

from __future__ import annotations

import numpy as np
import sympy as sp

from qtoolkit.checks import eigenvalues as eigen
from qtoolkit.checks.linearization import place_gains, symbolic_linearization
from qtoolkit.paper.section4 import CLAIMED_EIGENVALUES, GAINS_AS_PRINTED
from qtoolkit.report.blocks import Anchor, Claim, Heading, Math, SectionOutput, Table, Text

__all__ = ["build"]

#: An eigenvalue whose imaginary part is below this is written as a real number: the exact
#: eigenvalues are real, and a double eigensolver leaves imaginary parts of rounding size.
REAL_DISPLAY_THRESHOLD = 5e-16


def _complex(value: complex) -> str:
    if abs(value.imag) < REAL_DISPLAY_THRESHOLD:
        return f"{value.real:.10f}"
    return f"{value.real:.8f} {'+' if value.imag >= 0 else '−'} {abs(value.imag):.2e} j"


def _method_table(comparison) -> Table:
    rows = tuple(
        (name, "; ".join(_complex(value) for value in method.eigenvalues), f"{method.jacobian_error:.1e}",
         f"{float(np.max(method.error)):.1e}", f"{float(np.max(method.uncertainty)):.1e}", method.note)
        for name, method in comparison.methods.items()
    )
    return Table(
        header=("method", "eigenvalues", "‖δA‖", "max error", "sensitivity at ‖δA‖", "note"),
        rows=rows,
        widths=(1.4, 4.2, 0.8, 0.9, 1.1, 2.6),
        font_size=7,
    )


def build(context) -> SectionOutput:
    params = context.params
    linearization = symbolic_linearization()
    comparison = context.cached("eigen:paper", lambda: eigen.compare_eigenvalues(params, GAINS_AS_PRINTED))
    claim = eigen.paper_eigenvalue_claim(params)
    placed = place_gains(CLAIMED_EIGENVALUES, params)
    placed_exact = eigen.exact_eigenvalues(params, placed)
    placed_comparison = eigen.compare_eigenvalues(params, placed)
    blocks: list = [
        Heading("The controller linearised at the upright"),
        Anchor("eigenvalues"),
        Text(
            "The toolkit derives the backward sweep (y2d = −k1 y1, y3d from the linearised ė1 equation, z4d and u "
            "by Corollary 1, eq. (15)) symbolically from its own feedback form and linearises the closed loop at "
            "x = 0 three ways: the exact Jacobian (sympy, rational arithmetic, then exact eigenvalues), Drake's "
            "Linearize of the closed-loop diagram (AcrobotPlant + the controller as a LeafSystem, AutoDiffXd), and "
            "central finite differences of the closed-loop vector field."
        ),
        Heading("Closed form", level=2),
        Text("The characteristic polynomial factors symbolically, for every gain and parameter (undamped plant):"),
        Math(sp.latex(linearization.characteristic_polynomial).replace(r"\left(", "(").replace(r"\right)", ")"),
             label="det(sI − A)", font_size=10),
        Text(
            f"so {linearization.closed_form_text()}. Every eigenvalue is real and negative for positive gains: "
            "the local stability claimed in Section V holds for every set of positive gains."
        ),
        Heading("k = (10, 1, 1, 1), as printed", level=2),
        Anchor("eigenvalues-claim"),
        Table(
            header=("exact eigenvalue", "value", "algebraic multiplicity", "geometric multiplicity", "largest Jordan block"),
            rows=tuple(
                (item.exact, _complex(item.value), str(item.algebraic_multiplicity), str(item.geometric_multiplicity),
                 str(item.largest_jordan_block))
                for item in claim.computed
            ),
            widths=(1.6, 2.0, 1.3, 1.3, 1.3),
        ),
        _method_table(comparison),
        Text(
            "A repeated eigenvalue in a Jordan block of size m moves by about ‖δA‖^(1/m) under a perturbation δA "
            "of the matrix, so the three computed values near −1 scatter at ~1e-4 even though each Jacobian is "
            "accurate to ~1e-14; the table's sensitivity column gives that bound per method, and each method's "
            f"error stays within it ({'methods agree' if comparison.agree else 'METHODS DISAGREE'}). The means of "
            "each cluster: "
            + "; ".join(
                f"{name}: " + ", ".join(f"{re:.10f}" for re, _im in means)
                for name, means in comparison.cluster_means.items()
            )
            + "."
        ),
        Text(f"<b>Paper's claim:</b> {'holds' if claim.holds else 'fails'} — {claim.explanation} (The report's "
             "verdict on it is the derivation file's, judged by qtoolkit check's three methods in the section on the "
             "paper's claims as a derivation file; this closed form is the evidence that explains it.)"),
        Text("Candidate explanations, computed: " + "; ".join(claim.hypotheses.values()) + "."),
        Heading("Gains for requested eigenvalues", level=2),
        Anchor("eigenvalues-placement"),
        Text(
            "Placement inverts the closed form: eigenvalue i is set by k_i alone, so any four real negative "
            "eigenvalues are realisable and nothing else is (a complex or non-negative request is refused with the "
            f"reason). For all four at −1: k = ({', '.join(f'{k:.12g}' for k in placed)}), whose exact "
            f"eigenvalues are {', '.join(f'{item.exact} (×{item.algebraic_multiplicity})' for item in placed_exact)}."
        ),
        _method_table(placed_comparison),
    ]
    hanging = eigen.hanging_closed_loop(params, GAINS_AS_PRINTED)
    blocks += [
        Anchor("eigenvalues-hanging"),
        Text(
            f"At the open-loop stable equilibrium x = (π, 0, 0, 0) the law gives u = {hanging.torque:.6g} N·m and "
            f"the closed-loop rate ẋ = ({', '.join(f'{v:.4g}' for v in hanging.rate)}): it is "
            f"{'' if hanging.is_equilibrium else 'not '}an equilibrium of the closed loop."
        ),
    ]
    claims = [
        Claim(
            id="local_stability_all_positive_gains",
            statement="Section V: local stability is guaranteed for all sets of positive controller gains",
            verdict="holds" if linearization.negative_for_all_positive_gains() else "fails",
            reason=f"closed form {linearization.closed_form_text()}: negative for positive gains (undamped design model)",
            anchor="eigenvalues",
        ),
        Claim(
            id="hanging_not_closed_loop_equilibrium",
            statement="Section III-B: (π, 0, 0, 0) is no longer an equilibrium point of the closed-loop system",
            verdict="fails" if hanging.is_equilibrium else "holds",
            reason=f"u(π, 0, 0, 0) = {hanging.torque:.4g} N·m, |ẋ| = {np.linalg.norm(hanging.rate):.3g}",
            anchor="eigenvalues-hanging",
        ),
    ]
    return SectionOutput(blocks=blocks, claims=claims)

"""The backward sweep's closed loop linearised at the upright: three methods, closed form, placement."""

from __future__ import annotations

import numpy as np
import sympy as sp

from qtoolkit.checks import eigenvalues as eigen
from qtoolkit.checks.display import readable, report_latex
from qtoolkit.checks.linearization import place_gains, symbolic_linearization
from qtoolkit.paper.section4 import CLAIMED_EIGENVALUES, GAINS_AS_PRINTED
from qtoolkit.report.blocks import Anchor, Claim, Finding, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.sections.paper_claims import paper_file_check

__all__ = ["build"]

#: An eigenvalue whose imaginary part is below this is written as a real number: the exact
#: eigenvalues are real, and a double eigensolver leaves imaginary parts of rounding size.
REAL_DISPLAY_THRESHOLD = 5e-16


def _complex(value: complex) -> str:
    if abs(value.imag) < REAL_DISPLAY_THRESHOLD:
        return f"{value.real:.10f}"
    return f"{value.real:.8f} {'+' if value.imag >= 0 else '−'} {abs(value.imag):.2e} j"


#: The linearisation methods of :func:`qtoolkit.checks.eigenvalues.compare_eigenvalues`, in words.
_METHOD_NAMES = {"analytic": "exact Jacobian", "drake": "Drake Linearize", "finite_differences": "central differences"}


def _gains(gains) -> str:
    return "(" + ", ".join(f"{k:.12g}" for k in gains) + ")"


def _eigenvalue_lines(linearization) -> str:
    """The closed-loop eigenvalues of the closed form as one formula."""
    return r",\quad ".join(f"\\lambda_{index + 1} = {report_latex(value)}"
                           for index, value in enumerate(linearization.eigenvalues))


def _method_table(comparison) -> Table:
    rows = tuple(
        (_METHOD_NAMES.get(name, name), readable("; ".join(_complex(value) for value in method.eigenvalues)),
         f"{method.jacobian_error:.1e}", f"{float(np.max(method.error)):.1e}",
         f"{float(np.max(method.uncertainty)):.1e}", readable(method.note))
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
    file_claim = _file_eigenvalue_claim(context)
    file_verdict = file_claim.verdict if file_claim is not None else ("holds" if claim.holds else "fails")
    blocks: list = [
        Heading("The controller linearised at the upright"),
        Anchor("eigenvalues"),
        Text(readable(
            "The toolkit derives the backward sweep (y2d = −k1 y1, y3d from the linearised ė1 equation, z4d and u "
            "by Corollary 1, eq. (15)) symbolically from its own feedback form and linearises the closed loop at "
            "x = 0 three ways: the exact Jacobian (sympy, rational arithmetic, then exact eigenvalues), Drake's "
            "Linearize of the closed-loop diagram (AcrobotPlant + the controller as a Drake symbolic system, AutoDiffXd), and "
            "central finite differences of the closed-loop vector field."
        )),
        Heading("Closed form", level=2),
        Text("The characteristic polynomial factors symbolically, for every gain and parameter (undamped plant):"),
        Math(r"\det(sI - A) = " + report_latex(linearization.characteristic_polynomial), font_size=10),
        Text("so the eigenvalues are"),
        Math(_eigenvalue_lines(linearization), font_size=10),
        Text(
            "Every eigenvalue is real and negative for positive gains: the local stability claimed in Section V "
            "holds for every set of positive gains."
        ),
        Heading("k = (10, 1, 1, 1), as printed", level=2),
        Anchor("eigenvalues-claim"),
        Table(
            header=("exact eigenvalue", "value", "algebraic multiplicity", "geometric multiplicity", "largest Jordan block"),
            rows=tuple(
                (readable(item.exact), readable(_complex(item.value)), str(item.algebraic_multiplicity),
                 str(item.geometric_multiplicity), str(item.largest_jordan_block))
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
            + readable("; ".join(
                f"{_METHOD_NAMES.get(name, name)}: " + ", ".join(f"{re:.10f}" for re, _im in means)
                for name, means in comparison.cluster_means.items()
            ))
            + "."
        ),
        Text(f"<b>Paper's claim:</b> {file_verdict} — {readable(claim.explanation)} (The report's verdict on it is "
             "the derivation file's, judged by qtoolkit check's three methods in the section on the paper's claims as "
             "a derivation file; this closed form is the evidence that explains it.)"),
        Text("Candidate explanations, computed: " + readable("; ".join(claim.hypotheses.values())) + "."),
        Heading("Gains for requested eigenvalues", level=2),
        Anchor("eigenvalues-placement"),
        Text(
            "Placement inverts the closed form: eigenvalue i is set by k<sub>i</sub> alone, so any four real negative "
            "eigenvalues are realisable and nothing else is (a complex or non-negative request is refused with the "
            f"reason). For all four at −1: k = {_gains(placed)}, whose exact eigenvalues are "
            + readable(', '.join(f'{item.exact} (×{item.algebraic_multiplicity})' for item in placed_exact)) + "."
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
            anchor="eigenvalues", origin="paper",
        ),
        Claim(
            id="hanging_not_closed_loop_equilibrium",
            statement="Section III-B: (π, 0, 0, 0) is no longer an equilibrium point of the closed-loop system",
            verdict="fails" if hanging.is_equilibrium else "holds",
            reason=f"u(π, 0, 0, 0) = {hanging.torque:.4g} N·m, |ẋ| = {np.linalg.norm(hanging.rate):.3g}",
            anchor="eigenvalues-hanging", origin="paper",
        ),
    ]
    return SectionOutput(blocks=blocks, claims=claims,
                         findings=_findings(claim, file_claim, file_verdict, linearization, claims))


def _file_eigenvalue_claim(context):
    """The bundled paper file's eigenvalue claim as ``qtoolkit check`` judged it (the report's one verdict)."""
    return next((item for item in paper_file_check(context).claims if item.kind == "eigenvalues"), None)


def _findings(claim, file_claim, file_verdict, linearization, claims) -> list[Finding]:
    """The eigenvalue claim of Section IV, and Section V's local stability."""
    values = ", ".join(f"{item.exact} (×{item.algebraic_multiplicity})" if item.algebraic_multiplicity > 1
                       else item.exact for item in claim.computed)
    claimed = ", ".join(f"{value:g}" for value in claim.claimed)
    first = sp.sstr(linearization.eigenvalues[0])
    rest = ", ".join(sp.sstr(value) for value in linearization.eigenvalues[1:])
    if file_verdict == "fails":
        text = (f"Section IV: k = {_gains(claim.printed_gains)} gives the closed-loop eigenvalues {values}, not "
                f"{claimed} as claimed: the closed form is λ1 = {first} (and {rest}), so all four at −1 need "
                f"k = {_gains(claim.gains_for_claim)}.")
    else:
        text = (f"Section IV: k = {_gains(claim.printed_gains)} gives the claimed closed-loop eigenvalues {values} "
                f"(verdict: {file_verdict}).")
    findings = [Finding(text, anchor="eigenvalues-claim", rank=20,
                        claims=(file_claim.id,) if file_claim is not None else ())]
    stability = claims[0]
    findings.append(Finding(
        f"Section V's local stability for all positive gains {stability.verdict}: the closed-loop eigenvalues at the "
        f"upright are λ1 = {first}, {rest}, negative for every positive gain (on the undamped design model).",
        anchor="eigenvalues", rank=78, claims=(stability.id,)))
    return findings

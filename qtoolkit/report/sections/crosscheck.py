"""Section II of the paper against Pinocchio and Drake: the cross-check tables and the evidence.

The blocks are built here from :class:`qtoolkit.checks.crosscheck.CrosscheckResult` data; the
cross-check itself computes no text for the report.
"""

from __future__ import annotations

import sympy as sp

from qtoolkit.checks import crosscheck
from qtoolkit.report.blocks import Anchor, Claim, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS

__all__ = ["QUICK_SAMPLES", "REPORT_ROBOTS", "build", "crosscheck_claim"]

#: The robots of :data:`qtoolkit.robots.registry.ROBOTS` in the report's model-class table, in
#: its order: the two acrobots in the model class, then the double pendulums, in-class first.
REPORT_ROBOTS = ("bundled", "drake_acrobot", "double_pendulum_simple", "double_pendulum", "double_pendulum_continuous")
#: Sample states per robot in the quick report (the full report uses the cross-check's default).
QUICK_SAMPLES = 100
_TERM_STATEMENTS = {
    "c1": "c1 = m1 lc1² + m2 l1² + I1",
    "c2": "c2 = m1 lc2² + I2",
    "c3": "c3 = m2 l1 lc2",
    "c4": "c4 = m1 lc1 + m2 l1",
    "c5": "c5 = m2 lc2",
    "gamma": "γ(x2) = c1 c2 − c3² cos² x2",
    "f3": "f3 of eq. (1)",
    "f4": "f4 of eq. (1)",
    "g3": "g3 = −(c2 + c3 cos x2)/γ",
    "g4": "g4 = (c1 + c2 + 2 c3 cos x2)/γ",
}


def _latex(text: str) -> str:
    return sp.latex(sp.sympify(text))


def _format(value: float) -> str:
    return f"{value:.3e}"


def _evidence_blocks(term, result) -> list:
    evidence = term.evidence or {}
    blocks: list = [Heading(f"Printed {term.name}: where the error is", level=2)]
    if "printed_value" in evidence:
        derivatives = "; ".join(
            f"∂c/∂{parameter}: printed {values['printed']:.4g}, Pinocchio {values['pinocchio']:.4g}"
            for parameter, values in evidence["derivatives"].items()
        )
        blocks.append(
            Text(
                f"The printed formula gives {term.name} = {evidence['printed_value']:.6g}; Pinocchio's model of the "
                f"bundled URDF gives {evidence['identified_value']:.6g}. Perturbing one parameter at a time in "
                f"generated URDFs shows that the printed {term.name} depends on "
                f"{', '.join(evidence['printed_depends_on'])} while the model's depends on "
                f"{', '.join(evidence['model_depends_on'])} ({derivatives})."
            )
        )
    else:
        probes = (
            ("rates_zero", "with zero rates (positions only)"),
            ("angles_zero", "with zero angles (rates only)"),
            ("velocity_dependent_part", "in the velocity-dependent part"),
            ("gravity_off", "with gravity switched off"),
        )
        described = "; ".join(
            f"{label}: {_format(evidence[key]['max_abs_residual'])}" for key, label in probes if key in evidence
        )
        blocks.append(Text(f"Maximum residual printed − Pinocchio {described}."))
        fit = evidence.get("numerator_fit")
        if fit:
            rows = tuple(
                (row["printed_term"], f"{row['factor']:.6g}", row["recognised_as"] or "not a simple factor")
                for row in fit["terms"]
            )
            blocks.append(Table(
                header=("printed numerator term", "fitted factor", "recognised as"),
                rows=rows,
                caption=(
                    f"Least-squares factors by which each printed term of the numerator of {term.name} would "
                    f"have to be scaled to reproduce Pinocchio (misfit {fit['fit_residual']:.1e})."
                ),
                widths=(4, 1.5, 2),
                highlights=tuple((i, VERDICT_COLOURS["fails"]) for i, row in enumerate(fit["terms"])
                                 if not row["as_printed"]),
            ))
            repaired = crosscheck.repaired_printed_term(term.name, fit)
            if repaired is not None:
                status = "equals" if repaired["equals_derived"] else "does NOT equal"
                blocks.append(Text(
                    f"Corrected form (the printed {term.name} with the fitted factors applied; sympy confirms it "
                    f"{status} the toolkit's Lagrangian derivation):"
                ))
                numerator, denominator = sp.fraction(repaired["expression"])
                blocks.append(Math(f"{term.name[0]}_{term.name[1]} = N/({sp.latex(denominator)})",
                                   label=f"{term.name}, corrected", font_size=10))
                blocks.append(Math(f"N = {sp.latex(numerator)}", font_size=10))
    form = evidence.get("corrected_form", {})
    if form:
        blocks.append(Text("Printed − derived (the toolkit's Lagrangian, in the same lumped constants), simplified by sympy:"))
        blocks.append(Math(_latex(form["printed_minus_derived"]), font_size=10))
        if "printed_value" in evidence:
            blocks.append(Text("Corrected form (the toolkit's derivation):"))
            blocks.append(Math(f"{term.name} = " + _latex(form["derived"]), font_size=10))
    return blocks


def build(context) -> SectionOutput:
    """The section's blocks and its Section II claims, from a cross-check of every report robot."""
    samples = context.choose(full=crosscheck.DEFAULT_SAMPLES, quick=QUICK_SAMPLES)
    results = {
        robot: context.cached(
            f"crosscheck:{robot}", lambda robot=robot: crosscheck.run_crosscheck(robot=robot, samples=samples, seed=context.seed)
        )
        for robot in REPORT_ROBOTS
    }
    bundled = results["bundled"]
    blocks: list = [
        Heading("Section II: the model against Pinocchio and Drake"),
        Anchor("crosscheck"),
        Text(
            f"The paper's printed c1–c5, γ, f3, f4, g3 and g4 are compared with Pinocchio's model of the bundled "
            f"Table I URDF, and the toolkit's derived model (sympy Lagrangian) with Pinocchio, Drake's AcrobotPlant "
            f"and a Drake MultibodyPlant parsed from the same URDF, at {bundled.samples} seeded states "
            f"(seed {bundled.seed}). Sampling: {crosscheck.SAMPLING}. Verdict: {crosscheck.RELATIVE_ERROR_DEFINITION}; "
            f"agrees when the maximum relative error is at most {crosscheck.TOLERANCE:g}. "
            f"Premise: {crosscheck.PREMISE}."
        ),
        Heading("Model class of the URDFs", level=2),
        Table(
            header=("robot", "fits the paper's model class", "largest departure", "derived model vs references"),
            rows=tuple(
                (robot, "yes" if result.model_class.fits else "no",
                 _largest_departure(result.model_class.to_dict()),
                 "agrees" if result.derived_agrees else "disagrees")
                for robot, result in results.items()
            ),
            widths=(2.2, 1.6, 3.4, 1.8),
            caption="Each URDF loaded in Pinocchio: planar, revolute, centre of mass on the link axis?",
        ),
        Heading("Printed terms against Pinocchio (bundled URDF)", level=2),
        Anchor("crosscheck-printed"),
    ]
    printed = [term for term in bundled.terms if term.source == "printed"]
    blocks.append(Table(
        header=("term", "as printed", "max abs error", "max rel error", "verdict"),
        rows=tuple(
            (term.name, _TERM_STATEMENTS.get(term.name, ""), _format(term.max_abs_error),
             _format(term.max_rel_error), term.verdict)
            for term in printed
        ),
        widths=(0.8, 3.6, 1.3, 1.3, 1.1),
        highlights=tuple(
            (index, VERDICT_COLOURS["holds" if term.verdict == "agrees" else "fails"])
            for index, term in enumerate(printed)
        ),
    ))
    blocks.append(Heading("The derived model against three references (bundled URDF)", level=2))
    derived = [term for term in bundled.terms if term.source == "derived"]
    blocks.append(Table(
        header=("term", "reference", "max abs error", "max rel error", "verdict"),
        rows=tuple(
            (term.name, term.reference, _format(term.max_abs_error), _format(term.max_rel_error), term.verdict)
            for term in derived
        ),
        widths=(0.8, 2.2, 1.4, 1.4, 1.1),
    ))
    for term in bundled.printed_disagreements():
        blocks.append(Anchor(f"crosscheck-{term.name}"))
        blocks.extend(_evidence_blocks(term, bundled))
    drake = results["drake_acrobot"]
    coincidences = drake.printed_agreements_by_coincidence()
    if coincidences:
        names = ", ".join(term.name for term in coincidences)
        blocks.append(Text(
            f"On Drake's Acrobot.urdf the printed {names} agree in value only because of that model's "
            f"parameters (their parameter dependence differs, as above).",
            "note",
        ))
    claims = []
    for term in printed:
        evidence_anchor = f"crosscheck-{term.name}" if term.verdict == "disagrees" else "crosscheck-printed"
        if term.verdict == "agrees":
            reason = f"equals Pinocchio to {term.max_rel_error:.1e} (relative) at {bundled.samples} states"
        else:
            reason = _failure_reason(term)
        claims.append(
            crosscheck_claim(term.name, _TERM_STATEMENTS.get(term.name, term.name),
                             "holds" if term.verdict == "agrees" else "fails", reason, evidence_anchor)
        )
    return SectionOutput(blocks=blocks, claims=claims)


def crosscheck_claim(name: str, statement: str, verdict: str, reason: str, anchor: str) -> Claim:
    """The report's claim on one printed term or constant of Section II."""
    return Claim(id=f"sec2_{name}", statement=f"Section II: {statement}", verdict=verdict, reason=reason, anchor=anchor)


def _failure_reason(term) -> str:
    evidence = term.evidence or {}
    if "printed_value" in evidence:
        form = evidence["corrected_form"]
        return (f"printed {term.name} = {evidence['printed_value']:.4g} ≠ {evidence['identified_value']:.4g}; "
                f"printed − derived = {form['printed_minus_derived']}")
    fit = evidence.get("numerator_fit")
    if fit:
        changed = [f"{row['printed_term']} needs factor {row['recognised_as'] or format(row['factor'], '.4g')}"
                   for row in fit["terms"] if not row["as_printed"]]
        return f"max rel. error {term.max_rel_error:.2g}; " + "; ".join(changed)
    return f"max rel. error {term.max_rel_error:.2g}"


def _largest_departure(model_class: dict) -> str:
    departure = model_class.get("departure", {})
    numeric = {key: value for key, value in departure.items() if isinstance(value, (int, float))}
    if not numeric:
        return "none"
    key = max(numeric, key=lambda name: abs(numeric[name]))
    return f"{key} = {numeric[key]:.3g}" if numeric[key] else "none (all 0)"

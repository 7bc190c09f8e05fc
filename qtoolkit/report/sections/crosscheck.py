"""Section II of the paper against Pinocchio and Drake: the cross-check tables and the evidence.

The blocks are built here from :class:`qtoolkit.checks.crosscheck.CrosscheckResult` data; the
cross-check itself computes no text for the report.
"""

from __future__ import annotations

import sympy as sp

from qtoolkit.checks import crosscheck
from qtoolkit.checks.display import display_markup, parse_formula, readable, report_latex
from qtoolkit.paper import section2
from qtoolkit.report.blocks import Anchor, Claim, Finding, Heading, Math, SectionOutput, Table, Text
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


#: How the report names the robots of :data:`REPORT_ROBOTS`.
_ROBOT_NAMES = {
    "bundled": "Table I acrobot (bundled URDF)", "drake_acrobot": "Drake's Acrobot.urdf",
    "double_pendulum_simple": "example-robot-data double pendulum, simple",
    "double_pendulum": "example-robot-data double pendulum",
    "double_pendulum_continuous": "example-robot-data double pendulum, continuous joints",
}
#: The departures from the model class (:func:`qtoolkit.robots.identification.model_class_verdict`), in words.
_DEPARTURES = {
    "gravity_tilt_rad": ("tilt of the joint axis", "rad"),
    "link1_centre_angle_rad": ("link 1's centre of mass off its axis", "rad"),
    "link1_centre_offset_m": ("link 1's centre of mass off its axis", "m"),
    "lumped_structure_residual": ("misfit of c1–c5 to M, h, φ", "relative"),
}
#: The derived model's groups and the references, in words.
_DERIVED_TERMS = {"M": "M(q)", "h": "h(q, q̇): Coriolis and centrifugal terms", "phi": "φ(q) = ∂V/∂q",
                  "f": "f(x) of ẋ = f + g u", "g": "g(x) of ẋ = f + g u"}
_REFERENCES = {"pinocchio": "Pinocchio", "drake_acrobot_plant": "Drake AcrobotPlant",
               "drake_multibody": "Drake MultibodyPlant"}


def _latex(text: str) -> str:
    """A formula the cross-check gives as a one-line string, typeset (parsed, never evaluated)."""
    expression = parse_formula(text)
    return report_latex(expression) if expression is not None else r"\mathrm{(not\ shown)}"


def _format(value: float) -> str:
    return f"{value:.3e}"


def _evidence_blocks(term, result) -> list:
    evidence = term.evidence or {}
    blocks: list = [Heading(readable(f"Printed {term.name}: where the error is"), level=2)]
    if "printed_value" in evidence:
        derivatives = "; ".join(
            f"∂{term.name}/∂{parameter}: printed {values['printed']:.4g}, Pinocchio {values['pinocchio']:.4g}"
            for parameter, values in evidence["derivatives"].items()
        )
        blocks.append(
            Text(readable(
                f"The printed formula gives {term.name} = {evidence['printed_value']:.6g}; Pinocchio's model of the "
                f"bundled URDF gives {evidence['identified_value']:.6g}. Perturbing one parameter at a time in "
                f"generated URDFs shows that the printed {term.name} depends on "
                f"{', '.join(evidence['printed_depends_on'])} while the model's depends on "
                f"{', '.join(evidence['model_depends_on'])} ({derivatives})."
            ))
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
            printed_terms = _numerator_terms(term.name, fit)
            rows = tuple(
                (shown, f"{row['factor']:.6g}", row["recognised_as"] or "not a simple factor")
                for shown, row in zip(printed_terms, fit["terms"])
            )
            blocks.append(Table(
                header=("printed numerator term", "fitted factor", "recognised as"),
                rows=rows,
                caption=readable(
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
                blocks.append(Text(readable(
                    f"Corrected form (the printed {term.name} with the fitted factors applied; sympy confirms it "
                    f"{status} the toolkit's Lagrangian derivation):"
                )))
                numerator, denominator = sp.fraction(repaired["expression"])
                blocks.append(Math(f"{term.name[0]}_{term.name[1]} = N/({report_latex(denominator)})",
                                   label="corrected", font_size=10))
                blocks.append(Math(f"N = {report_latex(numerator)}", font_size=10))
    form = evidence.get("corrected_form", {})
    if form:
        blocks.append(Text("Printed − derived (the toolkit's Lagrangian, in the same lumped constants), simplified by sympy:"))
        blocks.append(Math(_latex(form["printed_minus_derived"]), font_size=10))
        if "printed_value" in evidence:
            blocks.append(Text("Corrected form (the toolkit's derivation):"))
            blocks.append(Math(f"{term.name[0]}_{term.name[1]} = " + _latex(form["derived"]), font_size=10))
    return blocks


def _numerator_terms(name: str, fit: dict) -> list[str]:
    """The printed numerator terms of f3 or f4, typeset, in the fit's order (the fit's rows carry
    them as strings; the transcription has them as expressions)."""
    terms = {"f3": section2.F3_NUMERATOR_TERMS_AS_PRINTED, "f4": section2.F4_NUMERATOR_TERMS_AS_PRINTED}.get(name)
    if terms is None or len(terms) != len(fit["terms"]):
        return [readable(row["printed_term"]) for row in fit["terms"]]
    return [display_markup(term) for term in terms]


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
        Text(readable(
            f"The paper's printed c1–c5, γ, f3, f4, g3 and g4 are compared with Pinocchio's model of the bundled "
            f"Table I URDF, and the toolkit's derived model (sympy Lagrangian) with Pinocchio, Drake's AcrobotPlant "
            f"and a Drake MultibodyPlant parsed from the same URDF, at {bundled.samples} seeded states "
            f"(seed {bundled.seed}). Sampling: angles x1, x2 uniform in [−π, π] rad, rates x3, x4 normal (mean 0, "
            f"standard deviation {crosscheck.RATE_STANDARD_DEVIATION:g} rad/s), in the paper's convention, from "
            f"numpy's seeded generator. The relative error of a value a against the reference b is "
            f"|a − b| / max(|b|, {crosscheck.RELATIVE_ERROR_FLOOR:g}·max |b|), elementwise, its maximum taken over "
            f"the samples and entries; a term agrees when it is at most {crosscheck.TOLERANCE:g}. "
            f"Premise: {crosscheck.PREMISE}."
        )),
        Heading("Model class of the URDFs", level=2),
        Table(
            header=("robot", "fits the paper's model class", "largest departure", "derived model vs references"),
            rows=tuple(
                (_ROBOT_NAMES.get(robot, robot), "yes" if result.model_class.fits else "no",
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
            (readable("γ" if term.name == "gamma" else term.name), readable(_TERM_STATEMENTS.get(term.name, "")),
             _format(term.max_abs_error), _format(term.max_rel_error), term.verdict)
            for term in printed
        ),
        widths=(0.8, 3.6, 1.3, 1.3, 1.1),
        highlights=tuple(
            (index, VERDICT_COLOURS["holds" if term.verdict == "agrees" else "fails"])
            for index, term in enumerate(printed)
        ),
    ))
    drake = results["drake_acrobot"]
    coincidences = drake.printed_agreements_by_coincidence()
    if coincidences:
        names = readable(", ".join(term.name for term in coincidences))
        blocks.append(Text(
            f"On Drake's Acrobot.urdf the printed {names} agree in value only because of that model's "
            f"parameters (their parameter dependence differs, as the evidence below shows).",
            "note",
        ))
    blocks.append(Heading("The derived model against three references (bundled URDF)", level=2))
    derived = [term for term in bundled.terms if term.source == "derived"]
    blocks.append(Table(
        header=("term", "reference", "max abs error", "max rel error", "verdict"),
        rows=tuple(
            (_DERIVED_TERMS.get(term.name, term.name), _REFERENCES.get(term.reference, term.reference),
             _format(term.max_abs_error), _format(term.max_rel_error), term.verdict)
            for term in derived
        ),
        widths=(2.4, 1.8, 1.2, 1.2, 0.9),
    ))
    for term in bundled.printed_disagreements():
        blocks.append(Anchor(f"crosscheck-{term.name}"))
        blocks.extend(_evidence_blocks(term, bundled))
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
    return SectionOutput(blocks=blocks, claims=claims, findings=_findings(bundled, printed, results))


def crosscheck_claim(name: str, statement: str, verdict: str, reason: str, anchor: str) -> Claim:
    """The report's claim on one printed term or constant of Section II (a claim of the paper)."""
    return Claim(id=f"sec2_{name}", statement=f"Section II: {statement}", verdict=verdict, reason=reason,
                 anchor=anchor, origin="paper")


def _findings(bundled, printed, results) -> list[Finding]:
    """Section II's printed errors, each located by computation (one finding), and how well the rest
    agrees (a finding of low rank, for the conclusions)."""
    wrong = [term for term in printed if term.verdict == "disagrees"]
    located = []
    for term in wrong:
        evidence = term.evidence or {}
        if "printed_value" in evidence:
            printed_only = [p for p in evidence["printed_depends_on"] if p not in evidence["model_depends_on"]]
            model_only = [p for p in evidence["model_depends_on"] if p not in evidence["printed_depends_on"]]
            located.append(
                f"the printed {_TERM_STATEMENTS.get(term.name, term.name)} depends on "
                f"{', '.join(printed_only) or 'the same parameters'} where the model's {term.name} depends on "
                f"{', '.join(model_only) or 'the same parameters'} ({evidence['printed_value']:.4g} instead of "
                f"{evidence['identified_value']:.4g} for Table I; printed − derived = "
                f"{evidence['corrected_form']['printed_minus_derived']})")
            continue
        fit = evidence.get("numerator_fit")
        changes = [f"its term {row['printed_term']} needs the factor {row['recognised_as']}"
                   for row in (fit or {}).get("terms", []) if not row["as_printed"] and row["recognised_as"]]
        located.append(f"the printed {term.name} of eq. (1) is wrong: "
                       + ("; ".join(changes) + " (a least-squares fit of Pinocchio's numerator onto the printed terms)"
                          if changes else f"its largest relative error is {term.max_rel_error:.2g}"))
    right = [term for term in printed if term.verdict == "agrees"]
    findings = []
    if wrong:
        worst = max((term.max_rel_error for term in right), default=0.0)
        text = ("Section II: " + "; ".join(located)
                + (f". The other {len(right)} printed constants and terms agree with Pinocchio to {worst:.0e}." if right
                   else "."))
        findings.append(Finding(text, anchor=f"crosscheck-{wrong[0].name}", rank=10,
                                claims=tuple(f"sec2_{term.name}" for term in wrong)))
    derived = [term for term in bundled.terms if term.source == "derived"]
    if derived:
        worst_derived = max(term.max_rel_error for term in derived)
        findings.append(Finding(
            f"The toolkit's own model of the Table I acrobot agrees with Pinocchio, Drake's AcrobotPlant and a "
            f"MultibodyPlant to {worst_derived:.0e} (relative) at {bundled.samples} states.",
            anchor="crosscheck-printed", rank=95))
    return findings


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
    label, unit = _DEPARTURES.get(key, (key.replace("_", " "), ""))
    return readable(f"{label}: {numeric[key]:.3g} {unit}".rstrip()) if numeric[key] else "none (all 0)"

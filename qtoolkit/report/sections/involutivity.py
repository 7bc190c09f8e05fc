"""Involutivity of the acrobot, pendubot and cart-pole distributions, by two engines."""

from __future__ import annotations

from qtoolkit.checks.display import readable
from qtoolkit.lie import involutivity
from qtoolkit.model.systems import SYSTEM_NAMES
from qtoolkit.report.blocks import Anchor, Claim, Finding, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.report.sections.paper_claims import paper_file_claim_id, paper_file_verdict

__all__ = ["build"]


def _relative(value) -> str:
    return "–" if value is None else f"{value:.1e}"


def _yes_no(value) -> str:
    return {True: "yes", False: "no", None: "–"}[value]


def build(context) -> SectionOutput:
    samples = context.choose(full=100, quick=10)
    studies = {
        system: context.cached(
            f"involutivity:{system}",
            lambda system=system: involutivity.run_study(
                system, samples=samples, seed=context.seed, general_parameters=not context.quick
            ),
        )
        for system in SYSTEM_NAMES
    }
    first = studies["acrobot"]
    blocks: list = [
        Heading("Involutivity: acrobot, pendubot and cart-pole"),
        Anchor("involutivity"),
        Text("The distributions and the Lie bracket:"),
        Math(r"\Delta_k = \mathrm{span}\{g,\ \mathrm{ad}_f\, g,\ \ldots,\ \mathrm{ad}_f^k\, g\},\qquad "
             r"[X, Y] = \frac{\partial Y}{\partial x} X - \frac{\partial X}{\partial x} Y", font_size=10),
        Text(
            "Two independent engines decide "
            "rank and involutivity: <b>symbolic</b> — exact arithmetic over the rational functions of tan(θ/2) "
            "and the velocities (no tolerance), on the toolkit's sympy models; <b>numeric</b> — at "
            f"{first.samples} seeded states (seed {first.seed}) from the URDFs loaded in Pinocchio (first-order terms "
            "from Pinocchio's analytic derivatives, higher orders from exact Taylor jets; no finite differences). "
            f"A singular value σ ≤ {first.rank_tolerance:g}·σ₁ counts as zero. Δ<sub>k</sub> is involutive when every "
            "bracket of two generators lies in Δ<sub>k</sub> (the augmented matrix has the same rank). Feedback "
            "linearizable: rank Δ<sub>3</sub> = 4 and Δ<sub>2</sub> involutive."
        ),
    ]
    for system, study in studies.items():
        rows = []
        for result in study.distributions:
            retained, _ = result.assessment.generator_gap
            augmented_retained, augmented_discarded = result.assessment.augmented_gap
            rows.append((
                readable(result.name), result.method, str(result.rank), _yes_no(result.involutive),
                f"{result.assessment.min_singular_value:.2e}", _relative(retained),
                f"{_relative(augmented_retained)} / {_relative(augmented_discarded)}",
            ))
        agreement = study.agreement
        agreement_text = (
            f" The engines' bracket values agree to {agreement.max_relative_difference:.1e} (relative)."
            if agreement is not None else ""
        )
        if study.general_parameters:
            general = readable("; ".join(
                f"{result.name} ({', '.join(result.parameters)} as symbols): rank {result.rank}, "
                f"{'involutive for every parameter value' if result.involutive else 'not involutive for generic values'}"
                + (f" — {'; '.join(result.span)}" if result.span else "")
                for result in study.general_parameters
            ))
        else:
            general = "computed in the full report only (it takes a few seconds of exact algebra per system)"
        by_method = ", ".join(f"{m}: {_yes_no(v)}" for m, v in study.feedback_linearizable_by_method.items())
        blocks += [
            Heading(study.title[:1].upper() + study.title[1:], level=2),
            Anchor(f"involutivity-{system}"),
            Table(
                header=("Δ", "method", "rank", "involutive", "min σ", "smallest kept σ/σ₁",
                        "with brackets: kept / dropped σ/σ₁"),
                rows=tuple(rows), widths=(0.6, 1.0, 0.6, 0.9, 1.1, 1.3, 2.2), font_size=7.5,
            ),
            Text(f"Feedback linearizable: {_yes_no(study.feedback_linearizable)} (by method: {by_method})."
                 + agreement_text),
            Text(f"With the parameters kept as symbols: {general}."),
        ]
    claims = []
    claim_rows, verdicts, summaries = [], [], []
    for system, study in studies.items():
        for verdict in study.claims:
            claim = verdict.claim
            found = ", ".join(f"{method}: {_yes_no(value)}" for method, value in verdict.found.items())
            premise = f" (premise: {claim.premise})" if claim.premise else ""
            subject = "the system" if claim.distribution is None else f"Δ{claim.distribution}"
            # One verdict per claim: where the bundled paper file states it, the report's claim (and the
            # verdict shown here) is the file's (section paper_claims); the evidence stays here.
            file_id = paper_file_claim_id(system=system, property=claim.property, distribution=claim.distribution,
                                          expected=claim.expected)
            shown = (paper_file_verdict(context, file_id) if file_id is not None
                     else "holds" if verdict.verdict == "holds" else "fails")
            claim_rows.append((claim.where, readable(claim.quote), readable(found), shown))
            verdicts.append(shown)
            summaries.append((system, subject, claim.property, claim.expected, file_id or claim.id))
            if file_id is not None:
                continue
            claims.append(Claim(
                id=claim.id, statement=f"{claim.where}: {claim.quote}", verdict=shown,
                reason=f"{claim.property} of {subject} found {found}{premise}",
                anchor=f"involutivity-{system}", origin="paper",
            ))
    blocks.append(Heading("The paper's statements", level=2))
    blocks.append(Table(
        header=("where", "the paper says", "found", "verdict"), rows=tuple(claim_rows),
        widths=(1.4, 4.6, 2.0, 1.2), font_size=7,
        highlights=tuple((i, VERDICT_COLOURS[verdict]) for i, verdict in enumerate(verdicts)),
        caption="The paper's statements on involutivity, with the verdict the summary gives.",
    ))
    return SectionOutput(blocks=blocks, claims=claims, findings=_findings(studies, summaries, verdicts))


def _findings(studies, summaries, verdicts) -> list[Finding]:
    """One finding: the involutivity statements, and whether both engines found the same."""
    if not summaries:
        return []
    by_system: dict[str, list[str]] = {}
    for (system, subject, prop, expected, _id), verdict in zip(summaries, verdicts):
        negation = "" if expected else "not "
        what = f"{subject} {negation}involutive" if prop == "involutive" else f"{negation}feedback linearizable"
        by_system.setdefault(system, []).append(what + ("" if verdict == "holds" else f" ({verdict})"))
    agree = all(study.self_consistent for study in studies.values())
    holding = sum(verdict == "holds" for verdict in verdicts)
    text = (f"Involutivity: {holding} of {len(verdicts)} statements of the paper hold ("
            + "; ".join(f"{system}: {', '.join(items)}" for system, items in by_system.items()) + ")"
            + (", by two independent engines that agree." if agree else "; the engines disagree somewhere."))
    return [Finding(text, anchor="involutivity", rank=26, claims=tuple(summary[-1] for summary in summaries))]

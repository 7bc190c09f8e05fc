"""Involutivity of the acrobot, pendubot and cart-pole distributions, by two engines."""

from __future__ import annotations

from qtoolkit.lie import involutivity
from qtoolkit.model.systems import SYSTEM_NAMES
from qtoolkit.report.blocks import Anchor, Claim, Heading, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.report.sections.paper_claims import stated_in_paper_file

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
        Text(
            "Δ_k = span{g, ad_f g, …, ad_f^k g} with [X, Y] = (∂Y/∂x)X − (∂X/∂x)Y. Two independent engines decide "
            "rank and involutivity: <b>symbolic</b> — exact arithmetic over the rational functions of tan(θ/2) "
            "and the velocities (no tolerance), on the toolkit's sympy models; <b>numeric</b> — at "
            f"{first.samples} seeded states (seed {first.seed}) from the URDFs loaded in Pinocchio (first-order terms "
            "from Pinocchio's analytic derivatives, higher orders from exact Taylor jets; no finite differences). "
            f"A singular value σ ≤ {first.rank_tolerance:g}·σ₁ counts as zero. Δ_k is involutive when every bracket "
            "of two generators lies in Δ_k (the augmented matrix has the same rank). Feedback linearizable: "
            "rank Δ3 = 4 and Δ2 involutive."
        ),
    ]
    for system, study in studies.items():
        rows = []
        for result in study.distributions:
            retained, _ = result.assessment.generator_gap
            augmented_retained, augmented_discarded = result.assessment.augmented_gap
            rows.append((
                result.name, result.method, str(result.rank), _yes_no(result.involutive),
                f"{result.assessment.min_singular_value:.2e}", _relative(retained),
                f"{_relative(augmented_retained)} / {_relative(augmented_discarded)}",
            ))
        agreement = study.agreement
        agreement_text = (
            f" The engines' bracket values agree to {agreement.max_relative_difference:.1e} (relative)."
            if agreement is not None else ""
        )
        if study.general_parameters:
            general = "; ".join(
                f"{result.name} ({', '.join(result.parameters)} as symbols): rank {result.rank}, "
                f"{'involutive for every parameter value' if result.involutive else 'not involutive for generic values'}"
                + (f" — {'; '.join(result.span)}" if result.span else "")
                for result in study.general_parameters
            )
        else:
            general = "computed in the full report only (it takes a few seconds of exact algebra per system)"
        by_method = ", ".join(f"{m}: {_yes_no(v)}" for m, v in study.feedback_linearizable_by_method.items())
        blocks += [
            Heading(study.title, level=2),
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
    claim_rows = []
    for system, study in studies.items():
        for verdict in study.claims:
            claim = verdict.claim
            found = ", ".join(f"{method}: {_yes_no(value)}" for method, value in verdict.found.items())
            claim_rows.append((claim.id, claim.where, claim.quote, found, verdict.verdict))
            premise = f" (premise: {claim.premise})" if claim.premise else ""
            subject = "the system" if claim.distribution is None else f"Δ{claim.distribution}"
            if stated_in_paper_file(system=system, property=claim.property, distribution=claim.distribution,
                                    expected=claim.expected):
                continue  # the report's claim is the derivation file's (section paper_claims); the evidence stays here
            claims.append(Claim(
                id=claim.id, statement=f"{claim.where}: {claim.quote}",
                verdict="holds" if verdict.verdict == "holds" else "fails",
                reason=f"{claim.property} of {subject} found {found}{premise}",
                anchor=f"involutivity-{system}",
            ))
    blocks.append(Heading("The paper's statements", level=2))
    blocks.append(Table(
        header=("claim", "where", "paper", "found", "verdict"), rows=tuple(claim_rows),
        widths=(2.2, 1.3, 4.2, 1.8, 0.9), font_size=7,
        highlights=tuple((i, VERDICT_COLOURS["holds" if row[-1] == "holds" else "fails"])
                         for i, row in enumerate(claim_rows)),
    ))
    return SectionOutput(blocks=blocks, claims=claims)

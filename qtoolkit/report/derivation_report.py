"""The validation report of any derivation file: ``qtoolkit check FILE --report OUT.pdf``.

Findings first — the located mistakes and each claim's verdict, with the page of its evidence —
then the equations of motion entry by entry (the printed expression, the correction and the
residual typeset, never as code), then each claim with its evidence and, for eigenvalue claims,
the eigenvalues in the complex plane. It is typeset by the paper's report renderer
(:class:`qtoolkit.report.render.PdfRenderer`), so both reports look alike (the renderer numbers the
figures). Formulas that the check gives in code form are typeset for reading
(:func:`qtoolkit.checks.display.readable`).
"""

from __future__ import annotations

import datetime as _datetime
import math

from qtoolkit.checks.display import readable
from qtoolkit.report.blocks import Anchor, Figure, Heading, Math, Table, Text

__all__ = ["derivation_report_pdf", "eigenvalue_figure"]

#: Verdicts that a reader must see, highlighted in the tables.
_BAD = {"disagrees", "fails"}


def _number(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def _escape(text: str) -> str:
    from xml.sax.saxutils import escape

    return escape(str(text))


def _front(result) -> list:
    from qtoolkit.report.front_matter import software_versions

    derivation, robot, references = result.derivation, result.robot, result.references
    versions = [(name, version) for name, version in software_versions()]
    versions += [(f"{name} (engine)", version) for name, version in references["versions"].items()
                 if name not in dict(software_versions())]
    return [
        Text("Validation report", "title"),
        Text(_escape(derivation["title"]), "subtitle"),
        Text(
            "This report checks a derivation file, entry by entry and claim by claim, against the robot it names: "
            "its equations of motion against three rigid-body engines (Pinocchio, a Drake MultibodyPlant, MuJoCo) "
            "and, for the robot kinds qtoolkit knows, its own symbolic Lagrangian; its claims on the robot itself. "
            "Every number was computed while this document was built (qtoolkit check)."
        ),
        Text(f"<b>Source:</b> {_escape(derivation['source'] or 'not given')}"),
        Text(f"<b>Robot:</b> {_escape(robot['source'])} {_escape(robot['value'])}; joints "
             f"{_escape(', '.join(robot['joints']))}; actuated {_escape(robot['actuated_joint'])}; "
             f"gravity {robot['gravity']:g} m/s²"),
        Text(f"<b>Date:</b> {_datetime.date.today().isoformat()} &nbsp; <b>Samples:</b> {result.samples} "
             f"&nbsp; <b>Seed:</b> {result.seed}"),
        Table(header=("software", "version"), rows=tuple(versions), caption="Software that computed this report.",
              widths=(1, 1), font_size=8),
    ]


def _summary(result, doa=None):
    def build(layout) -> list:
        pages = layout.pages
        blocks = [Heading("Findings")]
        summary = result.summary
        wrong = [term for term in result.terms if term.verdict == "disagrees"]
        blocks.append(Text(
            f"<b>Equations of motion.</b> {summary['agree']} of {summary['entries']} entries agree with the engines "
            f"(relative tolerance 1e-9); {summary['disagree']} disagree"
            + (f", and {summary['definitions_blamed']} definition(s) are wrong." if summary["definitions_blamed"] else ".")
        ))
        rows = []
        for term in wrong:
            if term.group == "definitions" or term.suggestion:
                rows.append((readable(term.name), term.group, readable(term.suggestion or "; ".join(term.located or [])),
                             str(pages.get(f"term-{term.name}", "—"))))
        if rows:
            blocks.append(Table(header=("where", "group", "finding", "page"), rows=tuple(rows),
                                caption="The mistakes located, each with the edit that makes it agree.",
                                widths=(1, 1, 6, 0.6), font_size=8))
        if result.claims:
            claim_rows = tuple((claim.id, claim.kind, claim.verdict, readable(claim.reason),
                                str(pages.get(f"claim-{claim.id}", "—"))) for claim in result.claims)
            highlights = tuple((index, "#fde2e2") for index, claim in enumerate(result.claims) if claim.verdict in _BAD)
            blocks.append(Table(header=("claim", "kind", "verdict", "reason", "page"), rows=claim_rows,
                                caption="Each claim of the file, judged on the robot.", widths=(1.4, 1.2, 1.1, 5, 0.6),
                                font_size=7.5, highlights=highlights))
        if doa is not None:
            agree, samples = doa.drake_agreement
            blocks.append(Text(
                f"<b>Domain of attraction</b> (page {pages.get('doa', '—')}). Claim {_escape(doa.claim_id)}'s target is "
                f"reached from {100 * doa.fraction:.1f} % of a {doa.status.shape[0]}×{doa.status.shape[1]} grid of "
                f"{_escape(doa.coordinates[0])} × {_escape(doa.coordinates[1])}; halving the step changes "
                f"{100 * doa.changed_fraction:.2f} % of the verdicts"
                + (" (chaotic: the fraction is not a property of the closed loop alone)" if doa.chaotic else "")
                + f"; Drake agrees at {agree} of {samples} sampled cells."))
        for note in result.notes:
            blocks.append(Text(_escape(note), "note"))
        return blocks

    return build


def _equations(result) -> list:
    blocks: list = [Heading("Equations of motion"), Text(
        "Each entry of the file, evaluated at the sampled states, against the reference engine; the engines agree "
        "with each other to "
        + _number(max(value for row in result.references["agreement"].values() for value in row.values()))
        + " (relative). Joint map: " + _escape("; ".join(result.coordinates["map"])) + "."
    )]
    rows = tuple((term.name, term.group, _number(term.max_abs_error), _number(term.max_rel_error),
                  term.verdict + ("*" if term.qualification else "")) for term in result.terms)
    highlights = tuple((index, "#fde2e2") for index, term in enumerate(result.terms) if term.verdict in _BAD)
    blocks.append(Table(header=("entry", "group", "max abs error", "max rel error", "verdict"), rows=rows,
                        caption="Every entry and definition (definitions are judged through the entries that use them).",
                        widths=(1.2, 1.2, 1, 1, 1), font_size=8, highlights=highlights))
    for term in result.terms:
        if term.verdict != "disagrees":
            continue
        blocks += [Anchor(f"term-{term.name}"), Heading(f"{readable(_escape(term.name))} ({term.group})", level=2)]
        if term.expression_math:
            blocks += [Text("As written:"), Math(term.expression_math)]
        if term.located:
            blocks.append(Text("<b>Located:</b> " + readable(_escape("; ".join(term.located)))))
        if term.suggestion_math:
            description = term.suggestion.split("? (", 1)[-1].rstrip(")") if term.suggestion else ""
            blocks += [Text(f"<b>Did you mean</b> ({readable(_escape(description))}):"), Math(term.suggestion_math)]
        if term.residual_math:
            blocks += [Text("Printed − corrected:" if term.suggestion else "Printed − truth:"), Math(term.residual_math)]
        if term.probes:
            probes = term.probes
            blocks.append(Text(
                f"Residual at position-only states {_number(probes['positions_only'])}, velocity-dependent part "
                f"{_number(probes['velocity_dependent'])}, input-dependent part {_number(probes['input_dependent'])}.",
                "small"))
    return blocks


def _has_eigenvalue_figure(claim) -> bool:
    return claim.kind == "eigenvalues" and bool(claim.evidence.get("computed"))


def eigenvalue_figure(claim, *, caption: str) -> Figure:
    """A claim's eigenvalues in the complex plane: claimed (×) and computed, each method its marker."""
    from matplotlib.figure import Figure as MatplotlibFigure

    figure = MatplotlibFigure(figsize=(5.0, 3.2))
    axes = figure.subplots()
    claimed = claim.evidence.get("claimed", [])
    axes.scatter([value[0] for value in claimed], [value[1] for value in claimed], marker="x", s=60, color="black",
                 label="claimed", zorder=3)
    styles = {"exact": ("o", "tab:blue", 70), "drake_linearize": ("s", "tab:orange", 40),
              "central_differences": ("^", "tab:green", 25)}
    for name, values in claim.evidence.get("computed", {}).items():
        marker, colour, size = styles.get(name, ("o", "tab:gray", 40))
        axes.scatter([value[0] for value in values], [value[1] for value in values], marker=marker,
                     facecolors="none", edgecolors=colour, s=size, label=name.replace("_", " "))
    axes.axvline(0.0, color="0.7", linewidth=0.8)
    axes.set_xlabel("Re λ [1/s]")
    axes.set_ylabel("Im λ [1/s]")
    axes.legend(fontsize=7)
    axes.grid(True, linewidth=0.3)
    figure.tight_layout()
    return Figure(figure, caption=caption, width=0.7)


def _complex_pairs(value) -> str | None:
    """"a ± bj" text for a list of [re, im] pairs, or None when ``value`` is not one."""
    if not (isinstance(value, (list, tuple)) and value and all(isinstance(item, (list, tuple)) and len(item) == 2
                                                              and all(isinstance(part, float) for part in item)
                                                              for item in value)):
        return None
    texts = []
    for real, imaginary in value:
        texts.append(f"{real:.6g}" if imaginary == 0.0 else f"{real:.6g} {'+' if imaginary > 0 else '−'} {abs(imaginary):.6g}j")
    return ", ".join(texts)


def _flatten(evidence: dict, prefix: str = "") -> list[tuple[str, str]]:
    rows = []
    for key, value in evidence.items():
        label = f"{prefix}{key}".replace("_", " ")
        if str(key).startswith("characteristic_polynomial"):
            continue  # typeset above the table
        if isinstance(value, dict):
            rows += _flatten(value, f"{label} / ")
        elif _complex_pairs(value) is not None:
            rows.append((label, _complex_pairs(value)))
        elif isinstance(value, (list, tuple)) and len(value) > 8:
            rows.append((label, f"{len(value)} values"))
        elif isinstance(value, (list, tuple)):
            rows.append((label, ", ".join(_number(item) if isinstance(item, float) else _escape(item) for item in value)))
        else:
            rows.append((label, _escape(_number(value) if isinstance(value, float) else value)))
    return rows


def _claims(result) -> list:
    blocks: list = [Heading("Claims"), Text(
        "Claims are judged on the robot — the engines, a Drake diagram of the closed loop cross-validated by scipy, "
        "and the exact symbolic model where there is one — not on the file's own equations."
    )]
    for claim in result.claims:
        blocks += [Anchor(f"claim-{claim.id}"), Heading(f"{_escape(claim.id)} ({claim.kind})", level=2),
                   Text(f"<b>{claim.verdict}</b>: {readable(_escape(claim.reason))}")]
        polynomial = (claim.evidence.get("exact") or {}).get("characteristic_polynomial_latex")
        if polynomial:
            blocks += [Text("The exact characteristic polynomial of the closed loop's Jacobian:"), Math(polynomial)]
        if _has_eigenvalue_figure(claim):
            blocks.append(eigenvalue_figure(claim, caption=f"Claim {_escape(claim.id)}: the claimed "
                                                           "eigenvalues (×) and those computed three ways."))
        rows = tuple(_flatten(claim.evidence))[:60]
        if rows:
            blocks.append(Table(header=("evidence", "value"), rows=rows, caption=f"The evidence of claim {_escape(claim.id)}.",
                                widths=(2, 3), font_size=7))
    return blocks


def _domain_of_attraction(doa) -> list:
    from qtoolkit.studies.batch.figures import derivation_doa_figure

    limit = "" if not math.isfinite(doa.torque_limit) else f" under |u| ≤ {doa.torque_limit:g}"
    return [
        Anchor("doa"), Heading("Domain of attraction"),
        Text(f"Every cell centre of the grid is run in batch (the toolkit's generated RK4 kernel, from the file's "
             f"controller expression and the robot's exact dynamics) from rest in the velocities of claim "
             f"{_escape(doa.claim_id)}'s start{limit}, and judged by the claim's criterion: "
             f"{_escape(doa.criterion())}. The kernel's closed-loop rates agree with Pinocchio's to "
             f"{doa.kernel_rate_difference:.1e} (relative) before any run."),
        Figure(derivation_doa_figure(doa), caption=(
            f"Where claim {_escape(doa.claim_id)} holds: each cell's verdict; the star is the target, "
            "the diamond the claim's start; circles are cells run again in the claim's Drake diagram "
            "(filled where Drake gives the same verdict)."), width=0.8),
        Table(header=("", "finding"), rows=tuple((_escape(what), _escape(finding)) for what, finding in doa.trust_rows()),
              caption="The map's fraction, its criterion, and how far it can be trusted.", widths=(1.3, 4), font_size=7.5),
    ]


def derivation_report_pdf(result, *, doa=None) -> tuple[bytes, int]:
    """The PDF of a :class:`qtoolkit.checks.derivation_check.CheckResult` (and, with ``doa``, its
    :class:`qtoolkit.studies.batch.derivation_doa.DerivationDoa` map): (bytes, pages)."""
    from qtoolkit.report.render import PdfRenderer

    renderer = PdfRenderer(footer=f"qtoolkit check — {result.derivation['title']}")
    sections = [("Equations of motion", _equations(result))]
    if result.claims:
        sections.append(("Claims", _claims(result)))
    if doa is not None:
        sections.append(("Domain of attraction", _domain_of_attraction(doa)))
    pdf, layout = renderer.render(front=_front(result), summary=_summary(result, doa), sections=sections)
    return pdf, layout.page_count

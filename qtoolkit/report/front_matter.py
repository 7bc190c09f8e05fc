"""The title page and the summary of claims."""

from __future__ import annotations

import platform
from importlib import metadata

from qtoolkit.core.params import TABLE1_ASSUMPTION, parameter_table_rows
from qtoolkit.report.blocks import Block, Claim, Heading, Table, Text

__all__ = [
    "PAPER_TITLE", "SUMMARY_REASON_LENGTH", "VERDICT_COLOURS", "short_reason", "software_versions",
    "summary_of_claims", "title_page"
]

PAPER_TITLE = "Quotient method for controlling the acrobot"

#: Colours of verdicts in tables.
VERDICT_COLOURS = {"holds": "#e3f4e3", "fails": "#fbe0e0", "holds with qualification": "#fff3d6"}


def software_versions() -> list[tuple[str, str]]:
    """(name, version) of the software that computed the report."""
    from qtoolkit import __version__

    rows = [("qtoolkit", __version__), ("Python", platform.python_version())]
    for label, distribution in (("Drake (pydrake)", "drake"), ("Pinocchio", "pin"), ("sympy", "sympy"),
                                ("numpy", "numpy"), ("scipy", "scipy"), ("matplotlib", "matplotlib"),
                                ("reportlab", "reportlab")):
        try:
            rows.append((label, metadata.version(distribution)))
        except metadata.PackageNotFoundError:
            rows.append((label, "not installed"))
    return rows


def title_page(context) -> list[Block]:
    """Title, scope, date, versions, seed and the parameters (with the lc = l/2 assumption)."""
    mode = "quick (fewer samples, shorter simulations)" if context.quick else "full"
    return [
        Text("Validation report", "title"),
        Text(f"{PAPER_TITLE}", "subtitle"),
        Text(
            "This report checks, claim by claim, the derivation, the controller and the simulations of the "
            "paper above. The paper's equations are transcribed as printed; the toolkit derives the acrobot's "
            "dynamics independently (a sympy Lagrangian, Pinocchio and Drake), recomputes the quotient method's "
            "forward and backward sweeps symbolically, tests the involutivity statements with two independent "
            "Lie-bracket engines, runs the controller in a Drake systems diagram (cross-validated against scipy), "
            "and compares it with Drake's energy-based swing-up. Every number and figure was computed while "
            "this document was built."
        ),
        Text(
            f"<b>Date:</b> {context.date.isoformat()} &nbsp;&nbsp; <b>Seed:</b> {context.seed} &nbsp;&nbsp; "
            f"<b>Mode:</b> {mode}"
        ),
        Table(header=("software", "version"), rows=tuple(software_versions()),
              caption="Software that computed this report.", widths=(1, 1), font_size=8),
        Table(
            header=("parameter (Table I)", "value", "unit"),
            rows=tuple((name, f"{value:g}", unit) for name, value, unit in parameter_table_rows(context.params)),
            caption="Parameters of the paper's Table I as used throughout. " + TABLE1_ASSUMPTION,
            widths=(2, 1, 1), font_size=8,
        ),
    ]


#: Longest reason printed in the summary table; the full reason is in the claim's section.
SUMMARY_REASON_LENGTH = 220


def short_reason(reason: str, limit: int = SUMMARY_REASON_LENGTH) -> str:
    """The reason cut at a clause boundary (``; ``) before ``limit`` characters, marked with "…"."""
    if len(reason) <= limit:
        return reason
    clauses = reason.split("; ")
    kept = clauses[0]
    for clause in clauses[1:]:
        if len(kept) + 2 + len(clause) > limit:
            break
        kept += "; " + clause
    if len(kept) > limit:
        kept = kept[: limit - 1].rsplit(" ", 1)[0]
    return kept + " … (see its page)"


def summary_of_claims(claims: tuple[Claim, ...], pages: dict[str, int]) -> list[Block]:
    """One table of every checkable claim with its verdict, reason and the page of its evidence."""
    rows = []
    highlights = []
    for index, claim in enumerate(claims):
        page = pages.get(claim.anchor)
        rows.append((claim.id, claim.statement, claim.verdict, short_reason(claim.reason), str(page) if page else "–"))
        highlights.append((index, VERDICT_COLOURS[claim.verdict]))
    counts = {verdict: sum(claim.verdict == verdict for claim in claims) for verdict in VERDICT_COLOURS}
    return [
        Heading("Summary of claims"),
        Text(
            f"{len(claims)} claims checked: {counts['holds']} hold, {counts['fails']} fail, "
            f"{counts['holds with qualification']} hold with a qualification. Each row names the claim as the "
            "paper makes it, the toolkit's verdict, the reason in one line, and the page where the evidence is."
        ),
        Table(
            header=("id", "claim (paper)", "verdict", "reason (computed)", "page"), rows=tuple(rows),
            widths=(1.5, 3.2, 1.25, 4.4, 0.6), font_size=7, highlights=tuple(highlights),
        ),
    ]

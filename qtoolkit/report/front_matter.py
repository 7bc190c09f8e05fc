"""The report's front and back matter: the title page, the findings, the summary of claims, the
conclusions and the reproducibility block.

All of it is computed from what the sections returned (their claims and findings) and from the
machine the report was built on; nothing here types a result.
"""

from __future__ import annotations

import platform
import re
import subprocess
from collections import Counter
from importlib import metadata
from pathlib import Path

from qtoolkit.checks.display import readable
from qtoolkit.core.machine import machine_description
from qtoolkit.core.params import TABLE1_ASSUMPTION, parameter_table_rows
from qtoolkit.core.verdicts import VERDICTS
from qtoolkit.report.blocks import Anchor, Block, Claim, Finding, Heading, Table, Text

__all__ = [
    "MAX_FINDINGS", "NOT_A_GIT_CHECKOUT", "PAPER_TITLE", "RANK_BAND", "SUMMARY_REASON_LENGTH", "TOPIC_RANKS_END",
    "VERDICT_COLOURS", "conclusions", "findings_page", "machine_description", "paper_section", "reproducibility", "selected_findings", "short_reason",
    "software_versions", "source_revision", "summary_of_claims", "title_page"
]

PAPER_TITLE = "Quotient method for controlling the acrobot"

#: Colours of verdicts in tables.
VERDICT_COLOURS = {"holds": "#e3f4e3", "fails": "#fbe0e0", "holds with qualification": "#fff3d6"}
#: The findings page shows at most this many findings, the best-ranked first.
MAX_FINDINGS = 10
#: What the reproducibility block says when qtoolkit does not run from a git checkout of its source.
NOT_A_GIT_CHECKOUT = "not a git checkout"
#: Longest a git query may take [s] before the source is reported as not a git checkout.
GIT_TIMEOUT = 10.0

#: (label, distribution) of the software whose versions the report prints.
_SOFTWARE = (
    ("Drake (pydrake)", "drake"), ("Pinocchio", "pin"), ("MuJoCo", "mujoco"), ("sympy", "sympy"),
    ("numpy", "numpy"), ("scipy", "scipy"), ("matplotlib", "matplotlib"), ("reportlab", "reportlab"),
    ("pypdf", "pypdf"), ("numba", "numba"), ("dask", "dask"),
)


# -- what computed the report ----------------------------------------------------------------------


def software_versions() -> list[tuple[str, str]]:
    """(name, version) of the software that computed the report."""
    from qtoolkit import __version__

    rows = [("qtoolkit", __version__), ("Python", platform.python_version())]
    for label, distribution in _SOFTWARE:
        try:
            rows.append((label, metadata.version(distribution)))
        except metadata.PackageNotFoundError:
            rows.append((label, "not installed"))
    return rows


def _git(folder: Path, *arguments: str) -> str | None:
    try:
        completed = subprocess.run(["git", "-C", str(folder), *arguments], capture_output=True, text=True,
                                   timeout=GIT_TIMEOUT, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return completed.stdout.strip() if completed.returncode == 0 else None


def source_revision() -> str:
    """The git commit qtoolkit's source is at, and whether the working tree differs from it; or
    :data:`NOT_A_GIT_CHECKOUT` (an installed copy, or a folder that git does not track)."""
    import qtoolkit

    package = Path(qtoolkit.__file__).resolve().parent
    top = _git(package, "rev-parse", "--show-toplevel")
    if top is None or _git(package, "ls-files", "--error-unmatch", str(package / "__init__.py")) is None:
        return NOT_A_GIT_CHECKOUT
    commit = _git(package, "rev-parse", "HEAD")
    if not commit:
        return NOT_A_GIT_CHECKOUT
    changed = _git(package, "status", "--porcelain", "--untracked-files=no")
    state = "working tree as committed" if changed == "" else "with uncommitted changes in the working tree"
    return f"commit {commit} ({state})"


# -- the title page ----------------------------------------------------------------------------------


def title_page(context, layout=None) -> list[Block]:
    """Title, scope, date, seed, mode, the source and where to find the reproducibility block, and the
    parameters (with the lc = l/2 assumption)."""
    from qtoolkit import __version__

    mode = "quick (fewer samples, shorter simulations)" if context.quick else "full"
    pages = layout.pages if layout is not None else {}
    page = pages.get("reproducibility")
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
            "this document was built. The findings come first (next page), then the summary of every claim."
        ),
        Text(
            f"<b>Date:</b> {context.date.isoformat()} &nbsp;&nbsp; <b>Seed:</b> {context.seed} &nbsp;&nbsp; "
            f"<b>Mode:</b> {mode} &nbsp;&nbsp; <b>qtoolkit</b> {__version__}"
            + (f" &nbsp;&nbsp; command line, source, software and machine: page {page}" if page else "")
        ),
        Table(
            header=("parameter (Table I)", "value", "unit"),
            rows=tuple((readable(name), f"{value:g}", unit) for name, value, unit in parameter_table_rows(context.params)),
            caption="Parameters of the paper's Table I as used throughout (lengths ℓ, inertias I). "
            + readable(TABLE1_ASSUMPTION),
            widths=(2, 1, 1), font_size=8,
        ),
    ]


# -- the findings ------------------------------------------------------------------------------------


#: Width of a band of ranks: one topic (10–19 Sections II/III, 20–29 eigenvalues and involutivity,
#: 30–39 simulations, 40–49 comparison, 50–59 domain of attraction, 60–69 robustness and gains).
RANK_BAND = 10
#: Ranks below this are in a topic's band; a finding ranked higher is a detail, chosen by rank only.
TOPIC_RANKS_END = 70


def selected_findings(findings: tuple[Finding, ...]) -> list[Finding]:
    """The findings page's findings, at most :data:`MAX_FINDINGS`, most important (lowest rank) first:
    the best of every band of ranks (:data:`RANK_BAND`), so that each topic is there, then the next
    best-ranked of any band. Equal ranks keep the sections' order."""
    order = sorted(range(len(findings)), key=lambda index: (findings[index].rank, index))
    chosen: list[int] = []
    bands: set[int] = set()
    for index in order:
        band = findings[index].rank // RANK_BAND
        if findings[index].rank < TOPIC_RANKS_END and band not in bands:
            bands.add(band)
            chosen.append(index)
    for index in order:
        if index not in chosen:
            chosen.append(index)
    kept = sorted(chosen[:MAX_FINDINGS], key=lambda index: (findings[index].rank, index))
    return [findings[index] for index in kept]


def findings_page(findings: tuple[Finding, ...], claims: tuple[Claim, ...], pages: dict[str, int]) -> list[Block]:
    """The page right after the title: the most important results in plain sentences, each with the
    verdicts of the claims it summarises and the page of its evidence."""
    verdicts = {claim.id: claim.verdict for claim in claims}
    shown = selected_findings(findings)
    paper = [claim for claim in claims if claim.origin == "paper"]
    counts = Counter(claim.verdict for claim in paper)
    blocks: list[Block] = [
        Heading("Findings", numbered=False),
        Text(
            f"The {len(shown)} most important of the {len(findings)} results this run computed, most important "
            f"first; each names the page of its evidence. Of the paper's {len(paper)} claims checked here, "
            f"{counts['holds']} hold, {counts['holds with qualification']} hold only with a qualification and "
            f"{counts['fails']} fail (the summary of claims, page {pages.get('summary', '–')})."
        ),
    ]
    for number, finding in enumerate(shown, start=1):
        judged = sorted({verdicts[claim] for claim in finding.claims if claim in verdicts},
                        key=VERDICTS.index)
        verdict = f" <i>Verdict: {', '.join(judged)}.</i>" if judged else ""
        page = pages.get(finding.anchor, "–")
        blocks.append(Text(f"<b>{number}.</b> {readable(finding.text)}{verdict} "
                           f"<font color='#555555'>(page {page})</font>", "finding"))
    return blocks


# -- the summary of claims ---------------------------------------------------------------------------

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


def _claims_table(claims: list[Claim], pages: dict[str, int], caption: str) -> Table:
    rows = tuple(
        (readable(claim.statement), claim.verdict, readable(short_reason(claim.reason)),
         str(pages.get(claim.anchor, "–")))
        for claim in claims
    )
    return Table(
        header=("claim", "verdict", "reason (computed)", "page"), rows=rows, caption=caption,
        widths=(4.2, 1.35, 5.0, 0.6), font_size=7,
        highlights=tuple((index, VERDICT_COLOURS[claim.verdict]) for index, claim in enumerate(claims)),
    )


def _counts(claims: list[Claim]) -> str:
    counts = Counter(claim.verdict for claim in claims)
    return (f"{counts['holds']} hold, {counts['fails']} fail, {counts['holds with qualification']} hold with a "
            "qualification")


def summary_of_claims(claims: tuple[Claim, ...], pages: dict[str, int]) -> list[Block]:
    """Two tables: the paper's claims, and the toolkit's own checks of what the paper does not claim;
    each row with its verdict, its reason and the page of its evidence."""
    paper = [claim for claim in claims if claim.origin == "paper"]
    toolkit = [claim for claim in claims if claim.origin == "toolkit"]
    blocks: list[Block] = [
        Heading("Summary of claims"),
        Anchor("summary"),
        Text(
            f"{len(claims)} claims checked. <b>The paper's claims</b> ({len(paper)}: {_counts(paper)}) are what "
            f"the paper prints or states; <b>the toolkit's own checks</b> ({len(toolkit)}: "
            f"{_counts(toolkit)}) test what the paper does not claim but a reader relies on. Each row gives the "
            "claim, the toolkit's verdict (the same verdict as on the claim's own page), the reason in one line, "
            "and the page where the evidence is."
        ),
        Heading("The paper's claims", level=2),
    ]
    blocks.append(_claims_table(paper, pages, "The paper's claims, in the order of the report's sections.")
                  if paper else Text("No claim of the paper was checked in this build."))
    blocks.append(Heading("The toolkit's own checks", level=2))
    blocks.append(_claims_table(toolkit, pages, "Checks of what the paper does not claim.")
                  if toolkit else Text("No check of the toolkit's own was made in this build."))
    return blocks


# -- conclusions and reproducibility -----------------------------------------------------------------

_PAPER_SECTION = re.compile(r"\b(abstract|Sec(?:tion|\.)\s+(?:IV|V|III|II|I)\b(?:-[AB])?)", re.IGNORECASE)


def paper_section(statement: str) -> str:
    """The part of the paper a claim's statement cites ("Section III-A", "Abstract"), or "elsewhere"."""
    match = _PAPER_SECTION.search(statement)
    if match is None:
        return "elsewhere"
    text = match.group(1)
    if text.lower() == "abstract":
        return "Abstract"
    return "Section " + text.split(None, 1)[1]


def conclusions(claims: tuple[Claim, ...], findings: tuple[Finding, ...], pages: dict[str, int]) -> list[Block]:
    """What the run concludes, from its claims and findings: the verdicts by part of the paper, the
    claims that fail, and the most important findings again."""
    paper = [claim for claim in claims if claim.origin == "paper"]
    toolkit = [claim for claim in claims if claim.origin == "toolkit"]
    parts: dict[str, list[Claim]] = {}
    for claim in paper:
        parts.setdefault(paper_section(claim.statement), []).append(claim)
    order = ["Abstract", "Section II", "Section III", "Section III-A", "Section III-B", "Section IV", "Section V",
             "elsewhere"]
    rows = []
    for part in sorted(parts, key=lambda name: order.index(name) if name in order else len(order)):
        members = parts[part]
        counts = Counter(claim.verdict for claim in members)
        failing = "; ".join(f"{readable(claim.statement.split(': ', 1)[-1])} (p. {pages.get(claim.anchor, '–')})"
                            for claim in members if claim.verdict == "fails")
        rows.append((part, str(len(members)), str(counts["holds"]), str(counts["holds with qualification"]),
                     str(counts["fails"]), failing or "–"))
    failing_toolkit = [claim for claim in toolkit if claim.verdict != "holds"]
    blocks: list[Block] = [
        Heading("Conclusions"),
        Anchor("conclusions"),
        Text(
            f"Of the paper's {len(paper)} claims checked here, {_counts(paper)}; the verdicts below are grouped by "
            "the part of the paper each claim cites, with the claims that fail and the page of their evidence."
        ),
        Table(header=("part of the paper", "claims", "hold", "with qualification", "fail", "failing claims"),
              rows=tuple(rows), widths=(1.5, 0.8, 0.7, 1.2, 0.6, 6.0), font_size=7,
              caption="The paper's claims by the part of the paper they cite."),
    ]
    if toolkit:
        blocks.append(Text(
            f"The toolkit's own {len(toolkit)} checks: {_counts(toolkit)}"
            + (": " + "; ".join(f"{readable(claim.statement)} — {claim.verdict} (p. {pages.get(claim.anchor, '–')})"
                                for claim in failing_toolkit) if failing_toolkit else "")
            + "."
        ))
    shown = selected_findings(findings)[:3]
    if shown:
        blocks.append(Text("In short: " + " ".join(
            f"({number}) {readable(finding.text)}" for number, finding in enumerate(shown, start=1))))
    return blocks


def reproducibility(context, command_line: str) -> list[Block]:
    """How to build this report again: the command, the source, the seed, the software and the machine."""
    mode = "quick" if context.quick else "full"
    rows = [("command line", command_line), ("source", source_revision()), ("seed", str(context.seed)),
            ("mode", mode), ("date", context.date.isoformat()), ("machine", machine_description())]
    return [
        Heading("Reproducibility", level=2),
        Anchor("reproducibility"),
        Text("The same command, source, seed and software give the same numbers; batch runs may differ in their "
             "last digits on a processor with other vector units."),
        Table(header=("run", "value"), rows=tuple(rows), widths=(1.2, 4.0), font_size=7.5,
              caption="The build: its command, source, seed and machine."),
        Table(header=("software", "version"), rows=tuple(software_versions()), widths=(1.2, 4.0), font_size=7.5,
              caption="The software that computed it."),
    ]

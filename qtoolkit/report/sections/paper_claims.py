"""The paper's claims as a derivation file states them, judged by ``qtoolkit check``'s machinery.

The bundled file ``quotient_paper_section2.toml`` carries the claims the format can state — the
four equilibria of Section II, the involutivity statements, the eigenvalue claim of Section IV
with ``builtin = "quotient"``, the three runs of Figs. 2–3 — and this section judges them exactly
as any user's file is judged (:func:`qtoolkit.checks.derivation_check.run_check`): on the robot,
never on the printed equations. The report's claims for these statements come from here; the
paper-specific sections keep what the format cannot say (the closed form of the eigenvalues,
the wrapped treatment, the runs on Drake's ``AcrobotPlant``) and, for the runs, add this
section's verdict to theirs (:func:`run_verdicts`). The quick report leaves the runs out.
"""

from __future__ import annotations

from functools import lru_cache

from qtoolkit.checks.display import readable
from qtoolkit.report.blocks import Anchor, Claim, Heading, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS

__all__ = [
    "PAPER_FILE", "QUICK_SAMPLES", "build", "paper_file_check", "paper_file_claim_id", "paper_file_verdict",
    "run_verdicts", "stated_in_paper_file"
]

#: The bundled derivation file of the paper (:func:`qtoolkit.derivations.document.load_bundled_derivation`).
PAPER_FILE = "quotient_paper_section2"
#: States of the quick report's model check (the full report uses the check's default).
QUICK_SAMPLES = 20


@lru_cache(maxsize=1)
def _file():
    from qtoolkit.derivations.document import load_bundled_derivation

    return load_bundled_derivation(PAPER_FILE)


def paper_file_check(context):
    """``qtoolkit check`` of the bundled file (cached per report); without its runs when quick."""
    from qtoolkit.checks.derivation_check import DEFAULT_SAMPLES, run_check
    from qtoolkit.derivations.claims import CLAIM_KINDS

    kinds = context.choose(full=None, quick=tuple(kind for kind in CLAIM_KINDS if kind != "reaches"))
    samples = context.choose(full=DEFAULT_SAMPLES, quick=QUICK_SAMPLES)
    return context.cached("paper_file_check", lambda: run_check(_file(), samples=samples, seed=context.seed,
                                                                claim_kinds=kinds))


def _stating_claim(system: str, property: str, distribution: int | None, expected: bool):
    from qtoolkit.derivations.claims import claims_of

    if system != "acrobot":
        return None
    for claim in claims_of(_file()):
        if property == "involutive" and claim.kind == "involutive":
            if claim.fields["order"] == distribution and claim.fields["holds"] == expected:
                return claim
        if property == "feedback_linearizable" and claim.kind == "feedback_linearizable":
            if claim.fields["holds"] == expected:
                return claim
    return None


def stated_in_paper_file(*, system: str, property: str, distribution: int | None, expected: bool) -> bool:
    """Whether the bundled (acrobot) file states this involutivity or feedback-linearizability claim."""
    return _stating_claim(system, property, distribution, expected) is not None


def paper_file_verdict(context, claim_id: str) -> str:
    """The verdict of the bundled file's claim ``claim_id`` (the one verdict the report shows for it)."""
    for result in paper_file_check(context).claims:
        if result.id == claim_id:
            return result.verdict
    raise KeyError(f"the bundled paper file has no judged claim {claim_id!r}")


def paper_file_claim_id(*, system: str, property: str, distribution: int | None, expected: bool) -> str | None:
    """The id of the bundled file's claim that states this property, if it does."""
    claim = _stating_claim(system, property, distribution, expected)
    return None if claim is None else claim.id


def run_verdicts(context) -> dict[tuple[float, ...], tuple[str, str]]:
    """{initial state (the file's x, the paper's): (claim id, verdict)} of the file's ``reaches``
    claims, as :func:`paper_file_check` judged them (empty in the quick report)."""
    from qtoolkit.derivations.claims import claims_of

    results = {result.id: result for result in paper_file_check(context).claims}
    return {tuple(claim.fields["from"]): (claim.id, results[claim.id].verdict)
            for claim in claims_of(_file()) if claim.kind == "reaches" and claim.id in results}


def _state(values) -> str:
    return "(" + ", ".join(f"{value:.4g}" for value in values) + ")"


def _what(claim) -> str:
    """The claim in words, from its fields (when the file gives no statement)."""
    fields = claim.fields
    if claim.kind == "equilibrium":
        return f"{_state(fields['state'])} is an equilibrium for u = {fields['u']:g}"
    if claim.kind == "eigenvalues":
        return f"the closed loop at {_state(fields['at'])} has eigenvalues " + ", ".join(f"{v:.4g}" for v in fields["values"])
    if claim.kind == "involutive":
        return f"Δ{fields['order']} is {'' if fields['holds'] else 'not '}involutive"
    if claim.kind == "feedback_linearizable":
        return f"the system is {'' if fields['holds'] else 'not '}feedback linearizable"
    return f"from {_state(fields['from'])} the closed loop reaches {_state(fields['to'])} within {fields['within']:g} s"


def build(context) -> SectionOutput:
    from qtoolkit.derivations.claims import claims_of
    from qtoolkit.report.derivation_report import eigenvalue_figure

    result = paper_file_check(context)
    claims = {claim.id: claim for claim in claims_of(_file())}
    summary = result.summary
    blocks: list = [
        Heading("The paper's claims, checked as a derivation file"),
        Anchor("paper-claims"),
        Text(
            f"The bundled file {PAPER_FILE}.toml transcribes Section II's model and the paper's claims that the "
            "derivation-file format can state. This section judges them with the machinery every user's file gets "
            "(qtoolkit check): on the robot — the bundled URDF's engines, a Drake diagram of the closed loop "
            "cross-validated by scipy, the exact symbolic model — never on the printed equations, of which "
            f"{summary['agree']} of {summary['entries']} entries agree with the engines here (Section II's "
            "cross-check has them term by term)."
            + context.choose(full="", quick=" The quick report leaves the file's runs out (they are 30-s runs)."),
        ),
    ]
    rows, highlights = [], []
    for index, item in enumerate(result.claims):
        statement = item.statement or _what(claims[item.id])
        rows.append((readable(statement), item.kind.replace("_", " "), item.verdict, readable(item.reason)))
        highlights.append((index, VERDICT_COLOURS.get(item.verdict, VERDICT_COLOURS["fails"])))
    blocks.append(Table(header=("the paper says", "kind", "verdict", "reason"), rows=tuple(rows),
                        widths=(3.4, 1.2, 1.1, 4.4), font_size=7, highlights=tuple(highlights),
                        caption="Each claim of the file, judged on the robot (the same verdicts as in the summary)."))
    for item in result.claims:
        if item.kind == "eigenvalues" and item.evidence.get("computed"):
            statement = readable(item.statement or _what(claims[item.id]))
            blocks.append(eigenvalue_figure(item, caption=(
                f"{statement}: the claimed eigenvalues (×) and those computed three ways (exact, Drake "
                "Linearize of the closed-loop diagram, central differences).")))
    report_claims = [
        Claim(id=item.id, statement=item.statement or _what(claims[item.id]), verdict=item.verdict, reason=item.reason,
              anchor="paper-claims", origin="paper")
        for item in result.claims if item.kind != "reaches"  # the runs' verdicts join the Section IV claims
    ]
    return SectionOutput(blocks=blocks, claims=report_claims)

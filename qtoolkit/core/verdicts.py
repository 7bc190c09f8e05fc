"""Verdicts on the paper's claims: the one vocabulary, and a checked claim as data.

A computation that judges a claim returns a :class:`ClaimCheck`; the report adds where its
evidence is (:class:`qtoolkit.report.blocks.Claim`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["VERDICTS", "ClaimCheck", "Verdict", "check_verdict"]

Verdict = Literal["holds", "fails", "holds with qualification"]
VERDICTS: tuple[Verdict, ...] = ("holds", "fails", "holds with qualification")


def check_verdict(verdict: str, claim_id: str) -> None:
    """Refuse a verdict outside :data:`VERDICTS` (a defect of the toolkit, not of the input)."""
    if verdict not in VERDICTS:
        raise ValueError(f"claim {claim_id}: verdict {verdict!r} is not one of {VERDICTS}")


@dataclass(frozen=True)
class ClaimCheck:
    """One claim of the paper with the toolkit's verdict and the computed evidence.

    Attributes
    ----------
    id : str
        Short key, e.g. ``"doa_enlarged_by_gains"``.
    statement : str
        The claim, quoted or paraphrased with its place in the paper.
    verdict : {"holds", "fails", "holds with qualification"}
    reason : str
        The computed evidence, with its numbers.
    """

    id: str
    statement: str
    verdict: Verdict
    reason: str

    def __post_init__(self) -> None:
        check_verdict(self.verdict, self.id)

    def as_dict(self) -> dict[str, str]:
        """JSON-ready."""
        return {"id": self.id, "statement": self.statement, "verdict": self.verdict, "reason": self.reason}

"""What a check of Section III returns: the verdict on one printed equation, its readings, the report.

These are data: the command prints them (:func:`qtoolkit.checks.equations.format_table`, JSON) and
the report typesets them (:mod:`qtoolkit.report.sections.sweep`).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Literal

from qtoolkit.checks.comparison import ATOL, RTOL, Comparison, SymbolicStatus
from qtoolkit.checks.display import display_string
from qtoolkit.core.jsonable import finite_or_none, json_ready
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.verdicts import Verdict

__all__ = ["EquationCheck", "EquationReport", "EquationVerdict", "Reading", "SelfCheck", "verdict_of"]

#: The verdict of a numeric test of one printed equation under one premise. Two-valued, unlike a
#: claim's :data:`qtoolkit.core.verdicts.Verdict`: a residual is within tolerance or it is not.
#: The report qualifies a claim when its main verdict holds and another reading fails.
EquationVerdict = Literal["holds", "fails"]


def verdict_of(holds: bool) -> EquationVerdict:
    """``"holds"`` or ``"fails"``."""
    return "holds" if holds else "fails"


@dataclass(frozen=True)
class Reading:
    """One reading of a printed equation: a premise, its verdict and the residual behind it."""

    premise: str
    verdict: EquationVerdict
    max_residual: float
    symbolic: SymbolicStatus = "not applicable"
    note: str = ""

    @classmethod
    def of(cls, premise: str, comparison: Comparison, *, symbolic: SymbolicStatus = "not applicable",
           note: str = "") -> Reading:
        """The reading whose verdict and residual are those of a numeric comparison."""
        return cls(premise, verdict_of(comparison.holds), comparison.max_residual, symbolic, note)

    @classmethod
    def within(cls, premise: str, residual: float, tolerance: float, *, note: str = "") -> Reading:
        """The reading that holds when a residual is at most ``tolerance``."""
        return cls(premise, verdict_of(residual <= tolerance), residual, note=note)

    @classmethod
    def exact(cls, premise: str, holds: bool) -> Reading:
        """A reading decided symbolically: residual 0 when it holds, ∞ when it does not."""
        return cls(premise, verdict_of(holds), 0.0 if holds else float("inf"), "zero" if holds else "nonzero")

    def as_dict(self) -> dict:
        return {**vars(self), "max_residual": finite_or_none(self.max_residual)}


@dataclass(frozen=True)
class EquationCheck:
    """The verdict on one printed equation or claim, ready to be typeset.

    Attributes
    ----------
    id, title, source : str
        Identifier (``eq6``, ``y1``, ...), a short title, and where it is printed.
    printed : sympy object
        The transcription as printed (ζ as :class:`qtoolkit.core.notation.Zeta`).
    printed_latex : str
        ``sympy.latex`` of it (ζ shown as ζ).
    verdict : {"holds", "fails"}
        Decided by the numeric residual under ``premise``. The verdict on the paper's claim, shown
        everywhere, is :attr:`claim_verdict` (qualified when another reading fails).
    max_residual : float
        The figure the verdict is decided by (see ``measure``).
    measure : str
        What ``max_residual`` measures, and when the verdict is ``holds``.
    premise : str
        The premise of the main verdict.
    symbolic : {"zero", "nonzero", "undecided", "not applicable"}
        The symbolic comparison with the toolkit's derivation, where one applies.
    readings : tuple of Reading
        The other readings (premise, verdict, residual).
    corrected, corrected_latex : sympy object or None, str or None
        The form the toolkit derived, when the printed one fails under the main premise or under
        the toolkit's own coordinates.
    corrected_residual : float or None
        The corrected form's residual against the dynamics (≈ 0 when it is right).
    corrected_premise : str or None
        The coordinates in which the corrected form holds.
    note : str
        One line: why the verdict is what it is.
    details : dict
        Further computed figures (JSON-ready), for the report.
    """

    id: str
    title: str
    source: str
    printed: object
    printed_latex: str
    verdict: EquationVerdict
    max_residual: float
    measure: str
    premise: str
    symbolic: SymbolicStatus
    readings: tuple[Reading, ...]
    corrected: object | None
    corrected_latex: str | None
    corrected_residual: float | None
    corrected_premise: str | None
    note: str
    details: dict = field(default_factory=dict)

    @property
    def failing_readings(self) -> tuple[str, ...]:
        """The premises of the other readings under which the printed equation fails."""
        return tuple(reading.premise for reading in self.readings if reading.verdict == "fails")

    @property
    def claim_verdict(self) -> Verdict:
        """The verdict on the paper's claim, the one every table and page shows: ``verdict``, except
        that an equation that holds under its main premise but fails under another reading holds
        *with qualification*."""
        if self.verdict == "holds" and self.failing_readings:
            return "holds with qualification"
        return self.verdict

    @property
    def claim_reason(self) -> str:
        """``note``, and for a qualified verdict the readings under which it fails."""
        if self.claim_verdict == "holds with qualification":
            return f"{self.note}; fails under: {'; '.join(self.failing_readings)}"
        return self.note

    @property
    def equation_number(self) -> str | None:
        """The printed equation's number when its place is one (``eq. (6), …`` → ``(6)``), else None."""
        match = re.match(r"eq\. (\(\d+\))", self.source)
        return match.group(1) if match else None

    @property
    def heading(self) -> str:
        """The check by its place and title, for headings and table rows: "Eq. (6): the quotient
        dynamics (ż1, ż2, ż3)", or the title alone when the check is not one numbered equation."""
        number = self.equation_number
        if number is not None:
            return f"Eq. {number}: {self.title}"
        if re.match(r"[a-z]{2,}\b", self.title):  # a word, not a symbol (ζ, y1) whose case means something
            return self.title[:1].upper() + self.title[1:]
        return self.title

    @property
    def short_name(self) -> str:
        """The check in a few words, for lists: "eq. (6)", or its title."""
        number = self.equation_number
        return f"eq. {number}" if number is not None else self.title

    def as_dict(self) -> dict:
        return {
            "id": self.id,
            "title": self.title,
            "source": self.source,
            "verdict": self.verdict,
            "claim_verdict": self.claim_verdict,
            "max_residual": finite_or_none(self.max_residual),
            "measure": self.measure,
            "premise": self.premise,
            "symbolic": self.symbolic,
            "printed": display_string(self.printed),
            "printed_latex": self.printed_latex,
            "readings": [reading.as_dict() for reading in self.readings],
            "corrected": None if self.corrected is None else display_string(self.corrected),
            "corrected_latex": self.corrected_latex,
            "corrected_residual": finite_or_none(self.corrected_residual),
            "corrected_premise": self.corrected_premise,
            "note": self.note,
            "details": json_ready(self.details, other=display_string),
        }


@dataclass(frozen=True)
class SelfCheck:
    """One self-consistency check of the toolkit's recomputed sweep."""

    name: str
    description: str
    max_residual: float
    tolerance: float
    passed: bool

    def as_dict(self) -> dict:
        return {**vars(self), "max_residual": finite_or_none(self.max_residual)}


@dataclass(frozen=True)
class EquationReport:
    """All checks of Section III, and the self-consistency of the toolkit's sweep."""

    checks: tuple[EquationCheck, ...]
    self_consistency: tuple[SelfCheck, ...]
    params: AcrobotParams
    samples: int
    seed: int

    @property
    def self_consistent(self) -> bool:
        """True when every self-consistency check of the recomputed sweep passed."""
        return all(check.passed for check in self.self_consistency)

    def check(self, identifier: str) -> EquationCheck:
        """The check with the given id."""
        for check in self.checks:
            if check.id == identifier:
                return check
        raise KeyError(identifier)

    def to_dict(self) -> dict:
        """JSON-ready content: ``{"equations": [...], "self_consistency": {...}, ...}``."""
        return {
            "params": self.params.as_dict(),
            "samples": self.samples,
            "seed": self.seed,
            "tolerance": {"rtol": RTOL, "atol": ATOL},
            "equations": [check.as_dict() for check in self.checks],
            "self_consistency": {
                "passed": self.self_consistent, "checks": [check.as_dict() for check in self.self_consistency]
            },
        }

    def to_json(self, *, indent: int | None = 2) -> str:
        """:meth:`to_dict` as a JSON string (non-finite numbers as null)."""
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False, allow_nan=False)

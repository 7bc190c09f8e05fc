"""A check of the paper as data: what is printed and where, and how its truth is obtained; one evaluator.

An :class:`EquationSpec` holds what is fixed about a check (its id, title and place in the paper,
the transcriptions it reads, what its residual measures, its premise) and names the function that
computes the rest at the samples of a :class:`~qtoolkit.checks.context.CheckContext` (an
:class:`Outcome`: verdict, residual, readings, corrected form). :func:`evaluate_spec` turns the two
into an :class:`~qtoolkit.checks.equation_results.EquationCheck`; adding a check is one entry.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from qtoolkit.checks.comparison import Comparison, SymbolicStatus
from qtoolkit.checks.context import CheckContext
from qtoolkit.checks.display import display_latex
from qtoolkit.checks.equation_results import EquationCheck, Reading, verdict_of

__all__ = ["TOOLKIT_COORDINATES", "Corrected", "EquationSpec", "Outcome", "evaluate_spec", "outcome_of"]

#: Stands, in a premise, for the premise of the toolkit's reading of the coordinates, which
#: spells out y(x) as derived (:func:`qtoolkit.checks.context.coordinate_readings`).
TOOLKIT_COORDINATES = "{toolkit coordinates}"


@dataclass(frozen=True)
class Corrected:
    """The form the toolkit derived in place of a printed one, and its residual against the dynamics."""

    expression: object
    residual: float | None


@dataclass(frozen=True)
class Outcome:
    """What a check computes at the samples.

    ``holds`` and ``max_residual`` decide the main verdict; ``corrected`` is given when the
    printed form fails under the main premise or under the toolkit's own coordinates.
    """

    holds: bool
    max_residual: float
    symbolic: SymbolicStatus
    note: str
    readings: tuple[Reading, ...] = ()
    corrected: Corrected | None = None
    details: dict = field(default_factory=dict)


def outcome_of(
    comparison: Comparison,
    *,
    symbolic: SymbolicStatus,
    note: str,
    readings: Sequence[Reading] = (),
    corrected: Callable[[], tuple[object, float | None]] | None = None,
    details: dict | None = None,
) -> Outcome:
    """The outcome of a check decided by one comparison.

    ``corrected()`` returns the corrected form and its residual; it is called only when the
    comparison fails.
    """
    return Outcome(
        holds=comparison.holds,
        max_residual=comparison.max_residual,
        symbolic=symbolic,
        note=note,
        readings=tuple(readings),
        corrected=None if comparison.holds or corrected is None else Corrected(*corrected()),
        details={} if details is None else details,
    )


def _the_printed(*, printed: object, **_: object) -> object:
    return printed


@dataclass(frozen=True)
class EquationSpec:
    """One printed equation or claim of the paper, and how it is checked.

    Attributes
    ----------
    id, title, source : str
        Identifier, short title, where it is printed.
    measure, premise : str
        What the residual measures (and when the verdict is ``holds``); the premise of the main
        verdict (:data:`TOOLKIT_COORDINATES` stands for the toolkit's coordinates).
    truth : callable
        ``truth(context, **transcriptions) -> Outcome``: the comparison with the truth.
    transcriptions : mapping
        Keyword → transcription as printed (:mod:`qtoolkit.paper`), passed to ``truth``; a caller
        may replace one (a test feeds the toolkit's own form in).
    corrected_premise : str or None
        Where the corrected form holds, when there is one.
    claim : str or None
        For a claim in words: its text, shown as printed.
    shown, latex : callable or None
        ``shown(**transcriptions)``: the object shown as printed (default: ``printed``);
        ``latex(**transcriptions)``: its LaTeX (default: :func:`display_latex` of it).
    """

    id: str
    title: str
    source: str
    measure: str
    premise: str
    truth: Callable[..., Outcome]
    transcriptions: Mapping[str, object] = field(default_factory=dict)
    corrected_premise: str | None = None
    claim: str | None = None
    shown: Callable[..., object] = _the_printed
    latex: Callable[..., str] | None = None

    def printed(self, transcriptions: Mapping[str, object]) -> tuple[object, str]:
        """The object shown as printed, and its LaTeX."""
        if self.claim is not None:
            return self.claim, r"\text{" + self.claim + "}"
        shown = self.shown(**transcriptions)
        latex = display_latex(shown) if self.latex is None else self.latex(**transcriptions)
        return shown, latex


def evaluate_spec(spec: EquationSpec, context: CheckContext, **replacements: object) -> EquationCheck:
    """Check ``spec`` at the samples of ``context``, with some transcriptions replaced if asked."""
    unknown = sorted(set(replacements) - set(spec.transcriptions))
    if unknown:
        raise TypeError(f"check {spec.id} reads no transcription {unknown}; it reads {sorted(spec.transcriptions)}")
    transcriptions = {**spec.transcriptions, **replacements}
    outcome = spec.truth(context, **transcriptions)
    printed, printed_latex = spec.printed(transcriptions)
    toolkit_premise = context.coordinates["toolkit"].premise
    corrected = outcome.corrected
    return EquationCheck(
        id=spec.id,
        title=spec.title,
        source=spec.source,
        printed=printed,
        printed_latex=printed_latex,
        verdict=verdict_of(outcome.holds),
        max_residual=outcome.max_residual,
        measure=spec.measure,
        premise=spec.premise.replace(TOOLKIT_COORDINATES, toolkit_premise),
        symbolic=outcome.symbolic,
        readings=outcome.readings,
        corrected=None if corrected is None else corrected.expression,
        corrected_latex=None if corrected is None else display_latex(corrected.expression),
        corrected_residual=None if corrected is None else corrected.residual,
        corrected_premise=(
            None if corrected is None else spec.corrected_premise.replace(TOOLKIT_COORDINATES, toolkit_premise)
        ),
        note=outcome.note,
        details=outcome.details,
    )

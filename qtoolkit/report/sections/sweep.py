"""Section III: every printed equation of the forward sweep (and y3d, ė1 of III-B), checked.

Each check is shown by its place and title (eq. (6): …), its printed and corrected forms as
formulas, and the verdict on the paper's claim that every page of the report shows
(:attr:`qtoolkit.checks.equation_results.EquationCheck.claim_verdict`).
"""

from __future__ import annotations

import re

import sympy as sp

from qtoolkit.checks.comparison import ATOL, RTOL
from qtoolkit.checks.context import coordinate_readings
from qtoolkit.checks.display import for_reading, long_formulas, mathtext_safe, readable, report_latex
from qtoolkit.checks.equations import run_equation_checks
from qtoolkit.report.blocks import Anchor, Claim, Finding, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS, short_reason

__all__ = ["INLINE_FORMULA_LIMIT", "ZETA_IDS", "build", "math_lines"]

#: Left-hand sides for the rows of printed vectors (mathtext has no matrix environment).
_ROW_NAMES = {
    "eq4": (r"\phi_1", r"\phi_2", r"\phi_3", r"\psi"),
    "eq6": (r"\dot z_1", r"\dot z_2", r"\dot z_3"),
    "eq8": ((r"\hat f_{z,1}", r"\hat g_{z,1}"), (r"\hat f_{z,2}", r"\hat g_{z,2}"), (r"\hat f_{z,3}", r"\hat g_{z,3}")),
    "phi_z": (r"y_1", r"y_2", r"y_3"),
}
#: Claims whose evidence is in the ζ section.
ZETA_IDS = ("zeta", "zeta_singularity")
#: A formula in a note longer than this [characters] is displayed below its table, not inline.
INLINE_FORMULA_LIMIT = 70
#: The label of the toolkit's coordinates, displayed once at the top of the section.
TOOLKIT_LABEL = "(T)"
#: How the readings of the coordinates (:func:`qtoolkit.checks.context.coordinate_readings`) are named in notes.
_READING_NAMES = {
    "toolkit": f"the toolkit's coordinates {TOOLKIT_LABEL}",
    "printed_phi_z": "Φ_z and Φ as printed",
    "printed_q": "y as printed in the original variables",
}


def math_lines(check_id: str, value, fallback: str | None, *, simplify: bool = False) -> list[str]:
    """Mathtext lines for a printed or corrected object: one line per vector row. ``simplify``
    rewrites each entry in its shortest form (:func:`~qtoolkit.checks.display.for_reading`), for
    the toolkit's corrected forms; a printed form is shown as printed."""
    shown = for_reading if simplify else (lambda expression: expression)
    if isinstance(value, sp.MatrixBase):
        names = _ROW_NAMES.get(check_id)
        lines = []
        for row in range(value.rows):
            entries = []
            for column in range(value.cols):
                if names is None:
                    name = f"[{row + 1}]" if value.cols == 1 else f"[{row + 1},{column + 1}]"
                else:
                    name = names[row] if value.cols == 1 else names[row][column]
                entries.append(f"{name} = {report_latex(shown(value[row, column]))}")
            lines.append(r",\quad ".join(entries))
        return lines
    if isinstance(value, str):
        return []
    if isinstance(value, sp.Equality):
        return [f"{report_latex(value.lhs)} = {report_latex(shown(value.rhs))}"]
    if fallback and not simplify:
        return [mathtext_safe(fallback)]
    if isinstance(value, sp.Expr):
        return [report_latex(shown(value))]
    return [report_latex(value)] if fallback is None else [mathtext_safe(fallback)]


def _math_blocks(lines: list[str], label: str) -> list[Math]:
    return [Math(line, label=label if index == 0 else "", font_size=10) for index, line in enumerate(lines)]


def _residual(value: float | None) -> str:
    return "–" if value is None else f"{value:.2e}"


class _Wording:
    """The section's prose from the checks' strings: the toolkit's coordinates by their label, the
    readings and the other checks by their names, long formulas displayed (each with its label)."""

    def __init__(self, report) -> None:
        readings = coordinate_readings()
        self.toolkit = readings["toolkit"]
        self.replacements = {self.toolkit.premise: _READING_NAMES["toolkit"]}
        # Names in lists ("readings where it holds: printed_phi_z, toolkit") and ids in prose
        # ("examined by subsidiary_second"); a plain word (toolkit) only as a list item.
        self.names = {key: _READING_NAMES.get(key, key.replace("_", " ")) for key in readings}
        self.names.update({check.id: check.short_name for check in report.checks if "_" in check.id})
        self.formulas: list[tuple[str, str]] = []

    def text(self, text: str) -> str:
        """The text with the names replaced and its mathematics typeset (markup)."""
        return readable(self.plain(text))

    def plain(self, text: str) -> str:
        """The text with the toolkit's coordinates, the readings and the checks by their names."""
        for premise, replacement in self.replacements.items():
            text = text.replace(premise, replacement)
        text = re.sub(r" \(\w+\.py\)", "", text)  # a module's file name says nothing to a reader
        for key in sorted(self.names, key=len, reverse=True):
            escaped = re.escape(key)
            pattern = rf"(?<![\w.]){escaped}(?![\w])" if "_" in key else rf"(?<=[:,] ){escaped}(?=[;,.]|$)"
            text = re.sub(pattern, self.names[key], text)
        return text

    def text_with_formulas(self, text: str) -> str:
        """:meth:`text`, with each long formula replaced by a label (R1, R2 …) kept for :meth:`displayed`."""
        pieces, last = [], 0
        for start, end, expression in long_formulas(text, INLINE_FORMULA_LIMIT):
            label = f"(R{len(self.formulas) + 1})"
            self.formulas.append((label, report_latex(for_reading(expression))))
            pieces.append(self.text(text[last:start]) + f"the formula {label} below")
            last = end
        pieces.append(self.text(text[last:]))
        return "".join(pieces)

    def displayed(self) -> list[Math]:
        """The long formulas collected since the last call, as labelled formulas."""
        blocks = [Math(latex, label=label, font_size=9) for label, latex in self.formulas]
        self.formulas = []
        return blocks

    def toolkit_coordinates(self) -> list[Math]:
        names = (r"y_1", r"y_2", r"y_3", r"z_4")
        values = (*self.toolkit.y_in_x, self.toolkit.z4_in_x)
        line = r",\quad ".join(f"{name} = {report_latex(for_reading(value))}" for name, value in zip(names, values))
        return [Math(line, label=TOOLKIT_LABEL, font_size=10)]


def build(context) -> SectionOutput:
    params = context.params
    samples = context.choose(full=200, quick=30)
    report = context.cached(
        "equations", lambda: run_equation_checks(samples=samples, seed=context.seed, params=params)
    )
    if not report.self_consistent:
        failed = [check for check in report.self_consistency if not check.passed]
        raise RuntimeError(f"the recomputed sweep failed {len(failed)} self-consistency checks")
    wording = _Wording(report)
    blocks: list = [
        Heading("Section III: the quotient method, equation by equation"),
        Anchor("sweep"),
        Text(
            f"Each printed equation of Section III-A (and the ė<sub>1</sub> equation and y<sub>3d</sub> of III-B) "
            f"is transcribed as printed and checked against the chain rule along the toolkit's model at "
            f"{report.samples} seeded states (seed {report.seed}, Table I parameters), and symbolically against "
            f"the toolkit's recomputed sweep where sympy can decide. A check holds when |printed − truth| ≤ "
            f"{ATOL:g} + {RTOL:g}·|truth| at every sample. Where printed equations are mutually inconsistent the "
            "verdict names its premise, and the other readings are listed; a check that holds under its main "
            "premise but fails under another reading holds <i>with qualification</i>, here and in the summary. "
            f"The toolkit's own sweep passed all {len(report.self_consistency)} self-consistency checks (each step "
            "verified against the dynamics). Its coordinates, which several premises refer to:"
        ),
        *wording.toolkit_coordinates(),
    ]
    blocks.append(
        Table(
            header=("equation", "verdict", "max residual", "reason (computed)"),
            rows=tuple(
                (wording.text(check.heading), check.claim_verdict, _residual(check.max_residual),
                 wording.text(short_reason(check.claim_reason)))
                for check in report.checks
            ),
            widths=(3.6, 1.2, 1.1, 5.2),
            font_size=7,
            highlights=tuple(
                (index, VERDICT_COLOURS[check.claim_verdict]) for index, check in enumerate(report.checks)
            ),
            caption="The verdict on each printed equation (the same in the summary); its page gives every reading.",
        )
    )
    claims = []
    for check in report.checks:
        anchor = "zeta-section" if check.id in ZETA_IDS else f"eq-{check.id}"
        blocks.extend(_check_blocks(check, wording))
        claims.append(
            Claim(id=check.id, statement=f"{check.source}: {check.title}", verdict=check.claim_verdict,
                  reason=wording.plain(check.claim_reason), anchor=anchor, origin="paper")
        )
    return SectionOutput(blocks=blocks, claims=claims, findings=_findings(report, wording))


def _findings(report, wording: _Wording) -> list[Finding]:
    """Section III's printed errors (which equations, computed), the qualified verdicts, and ζ."""
    findings = []
    failing = [check for check in report.checks if check.claim_verdict == "fails" and check.id not in ZETA_IDS]
    if failing:
        first, rest = failing[0], failing[1:]
        text = f"Section III: the first printed equation that fails is {first.short_name}: {first.note}."
        if rest:
            text += (f" {len(rest)} later printed steps fail too: "
                     + ", ".join(check.short_name for check in rest) + ".")
        findings.append(Finding(wording.plain(text), anchor=f"eq-{first.id}", rank=12,
                                claims=tuple(check.id for check in failing)))
    qualified = [check for check in report.checks if check.claim_verdict == "holds with qualification"]
    if qualified:
        text = ("Section III: " + ", ".join(check.short_name for check in qualified)
                + " hold only with a qualification: each holds under its main premise and fails under another "
                "reading of the printed equations"
                + "".join(f"; {check.short_name} holds because {check.note}" for check in qualified
                          if check.id == "y3d")
                + ".")
        findings.append(Finding(wording.plain(text), anchor="sweep", rank=75,
                                claims=tuple(check.id for check in qualified)))
    singular = next((check for check in report.checks if check.id == "zeta_singularity"), None)
    if singular is not None and singular.claim_verdict == "fails":
        reason = singular.note.split("; ")[0].split(": ")[0]
        findings.append(Finding(
            wording.plain(f"Section III-B's singularity of ζ at x2 = π fails: {reason[:1].lower()}{reason[1:]}."),
            anchor="zeta-section", rank=16, claims=(singular.id,)))
    return findings


def _check_blocks(check, wording: _Wording) -> list:
    blocks: list = [
        Anchor(f"eq-{check.id}"), Heading(wording.text(check.heading), level=2),
        Text(f"<i>{wording.text(check.source)}.</i> As printed:"),
    ]
    printed_lines = math_lines(check.id, check.printed, check.printed_latex)
    if printed_lines:
        blocks.extend(_math_blocks(printed_lines, "printed"))
    else:
        blocks.append(Text(f"“{wording.text(check.printed)}”"))
    blocks.append(
        Text(
            f"<b>Verdict: {check.claim_verdict}</b> (max residual {_residual(check.max_residual)}; "
            f"{wording.text(check.measure)}). Premise: {wording.text(check.premise)}. Symbolic comparison: "
            f"{check.symbolic}. {wording.text_with_formulas(check.note)}."
        )
    )
    blocks.extend(wording.displayed())
    if check.readings:
        rows = tuple(
            (wording.text(reading.premise), reading.verdict, _residual(reading.max_residual), reading.symbolic,
             wording.text_with_formulas(reading.note))
            for reading in check.readings
        )
        blocks.append(
            Table(
                header=("reading (premise)", "verdict", "max residual", "symbolic", "note"),
                rows=rows,
                widths=(4.0, 0.9, 1.1, 1.1, 3.0),
                font_size=7,
                highlights=tuple(
                    (index, VERDICT_COLOURS[reading.verdict]) for index, reading in enumerate(check.readings)
                ),
            )
        )
        blocks.extend(wording.displayed())
    if check.corrected is not None:
        blocks.append(
            Text(
                f"Corrected form derived by the toolkit ({wording.text(check.corrected_premise)}); its own residual "
                f"against the dynamics is {_residual(check.corrected_residual)}:"
            )
        )
        blocks.extend(_math_blocks(math_lines(check.id, check.corrected, check.corrected_latex, simplify=True),
                                   "corrected"))
    return blocks

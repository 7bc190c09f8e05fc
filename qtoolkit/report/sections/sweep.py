"""Section III: every printed equation of the forward sweep (and y3d, ė1 of III-B), checked."""

from __future__ import annotations

import sympy as sp

from qtoolkit.checks.comparison import ATOL, RTOL
from qtoolkit.checks.equations import run_equation_checks
from qtoolkit.report.blocks import Anchor, Claim, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS

__all__ = ["ZETA_IDS", "build", "math_lines"]

#: Left-hand sides for the rows of printed vectors (mathtext has no matrix environment).
_ROW_NAMES = {
    "eq4": (r"\phi_1", r"\phi_2", r"\phi_3", r"\psi"),
    "eq6": (r"\dot z_1", r"\dot z_2", r"\dot z_3"),
    "eq8": ((r"\hat f_{z,1}", r"\hat g_{z,1}"), (r"\hat f_{z,2}", r"\hat g_{z,2}"), (r"\hat f_{z,3}", r"\hat g_{z,3}")),
    "phi_z": (r"y_1", r"y_2", r"y_3"),
}
#: Claims whose evidence is in the ζ section.
ZETA_IDS = ("zeta", "zeta_singularity")


def _latex(expression) -> str:
    return sp.latex(expression, symbol_names={}).replace(r"\operatorname{Zeta}", r"\zeta")


def math_lines(check_id: str, value, fallback: str | None) -> list[str]:
    """Mathtext lines for a printed or corrected object: one line per vector row."""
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
                entries.append(f"{name} = {_latex(value[row, column])}")
            lines.append(r",\quad ".join(entries))
        return lines
    if isinstance(value, str):
        return []
    if fallback:
        return [fallback]
    return [_latex(value)]


def _safe(latex: str) -> str:
    """Rewrite sympy LaTeX that mathtext cannot parse."""
    replacements = {
        r"\operatorname{atan}": r"\arctan", r"\left(": "(", r"\right)": ")", r"\left[": "[", r"\right]": "]",
        r"\left|": "|", r"\right|": "|",
    }
    for old, new in replacements.items():
        latex = latex.replace(old, new)
    return latex


def _math_blocks(lines: list[str], label: str) -> list[Math]:
    return [Math(_safe(line), label=label if index == 0 else "", font_size=10) for index, line in enumerate(lines)]


def _residual(value: float | None) -> str:
    return "–" if value is None else f"{value:.2e}"


def build(context) -> SectionOutput:
    params = context.params
    samples = context.choose(full=200, quick=30)
    report = context.cached(
        "equations", lambda: run_equation_checks(samples=samples, seed=context.seed, params=params)
    )
    if not report.self_consistent:
        failed = [check for check in report.self_consistency if not check.passed]
        raise RuntimeError(f"the recomputed sweep failed {len(failed)} self-consistency checks")
    blocks: list = [
        Heading("Section III: the quotient method, equation by equation"),
        Anchor("sweep"),
        Text(
            f"Each printed equation of Section III-A (and the ė1 equation and y3d of III-B) is transcribed as "
            f"printed and checked against the chain rule along the toolkit's model at {report.samples} seeded "
            f"states (seed {report.seed}, Table I parameters), and symbolically against the toolkit's recomputed "
            f"sweep where sympy can decide. A check holds when |printed − truth| ≤ {ATOL:g} + "
            f"{RTOL:g}·|truth| at every sample. Where printed equations are mutually inconsistent the "
            "verdict names its premise, and the other readings are listed. The toolkit's own sweep passed all "
            f"{len(report.self_consistency)} self-consistency checks (each step verified against the dynamics)."
        ),
    ]
    blocks.append(
        Table(
            header=("id", "equation", "verdict", "max residual", "reason (computed)"),
            rows=tuple(
                (check.id, check.title, check.verdict, _residual(check.max_residual), check.note)
                for check in report.checks
            ),
            widths=(1.5, 2.6, 0.9, 1.1, 5.0),
            font_size=7,
            highlights=tuple(
                (index, VERDICT_COLOURS[check.verdict]) for index, check in enumerate(report.checks)
            ),
            caption="Verdicts under each check's main premise; the per-equation pages give every reading.",
        )
    )
    claims = []
    for check in report.checks:
        anchor = "zeta-section" if check.id in ZETA_IDS else f"eq-{check.id}"
        blocks.extend(_check_blocks(check))
        verdict, reason = check.verdict, check.note
        failing = [reading.premise for reading in check.readings if reading.verdict == "fails"]
        if verdict == "holds" and failing:
            # It holds under the main premise only: say under which readings it does not.
            verdict = "holds with qualification"
            reason = f"{reason}; fails under: {'; '.join(failing)}"
        claims.append(
            Claim(id=check.id, statement=f"{check.source}: {check.title}", verdict=verdict, reason=reason, anchor=anchor)
        )
    return SectionOutput(blocks=blocks, claims=claims)


def _check_blocks(check) -> list:
    blocks: list = [
        Anchor(f"eq-{check.id}"), Heading(f"{check.id}: {check.title}", level=2),
        Text(f"<i>{check.source}.</i> As printed:"),
    ]
    printed_lines = math_lines(check.id, check.printed, check.printed_latex)
    if printed_lines:
        blocks.extend(_math_blocks(printed_lines, "printed"))
    else:
        blocks.append(Text(f"“{check.printed}”"))
    blocks.append(
        Text(
            f"<b>Verdict: {check.verdict}</b> (max residual {_residual(check.max_residual)}; {check.measure}). "
            f"Premise: {check.premise}. Symbolic comparison: {check.symbolic}. {check.note}."
        )
    )
    if check.readings:
        blocks.append(
            Table(
                header=("reading (premise)", "verdict", "max residual", "symbolic", "note"),
                rows=tuple(
                    (reading.premise, reading.verdict, _residual(reading.max_residual), reading.symbolic, reading.note)
                    for reading in check.readings
                ),
                widths=(4.0, 0.9, 1.1, 1.1, 3.0),
                font_size=7,
                highlights=tuple(
                    (index, VERDICT_COLOURS[reading.verdict]) for index, reading in enumerate(check.readings)
                ),
            )
        )
    if check.corrected is not None:
        blocks.append(
            Text(
                f"Corrected form derived by the toolkit ({check.corrected_premise}); its own residual against the "
                f"dynamics is {_residual(check.corrected_residual)}:"
            )
        )
        blocks.extend(_math_blocks(math_lines(check.id, check.corrected, check.corrected_latex), "corrected"))
    return blocks


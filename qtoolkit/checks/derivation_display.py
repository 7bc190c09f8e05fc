"""The readable table of ``qtoolkit check``: what was checked against what, the entries, the findings."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from qtoolkit.checks.derivation_truth import SAMPLING
from qtoolkit.checks.derivation_values import RELATIVE_ERROR_DEFINITION, TOLERANCE
from qtoolkit.core.text_table import format_table

if TYPE_CHECKING:
    from qtoolkit.checks.derivation_check import CheckResult

__all__ = ["format_check_table"]

# -- the readable table --------------------------------------------------------------------------


def _number(value) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.3e}"


def format_check_table(result: CheckResult) -> str:
    """The readable report of a check: what was checked against what, the table, the findings."""
    derivation, robot, coordinates, references = result.derivation, result.robot, result.coordinates, result.references
    versions = references["versions"]
    lines = [
        f"qtoolkit check: {derivation['title']}" + (f" ({derivation['file']})" if derivation["file"] else ""),
        f"source: {derivation['source']}" if derivation["source"] else "source: (not given)",
        f"robot: {robot['source']} {robot['value']}" + (f" ({robot['urdf']})" if robot["urdf"] else "")
        + f"; joints {', '.join(robot['joints'])}; actuated {robot['actuated_joint']} ({robot['actuation']}); "
        f"gravity {robot['gravity']:g} m/s² ({robot['gravity_source']})",
        "joint map (" + ("identified" if coordinates["identified"] else "given") + "): "
        + "; ".join(coordinates["map"]) + f"; {coordinates['input_joint_torque']}",
        f"references: {', '.join(f'{name} {versions[name]}' for name in references['engines'])}; the engines agree "
        + ("to " + _number(max(value for row in references["agreement"].values() for value in row.values()))
           if references["engines_agree"] else "NOT: the toolkit is at fault (exit code 1)")
        + (f"; symbolic {references['symbolic']['kind']} model: {_number(references['symbolic']['max_rel_error'])}"
           if references["symbolic"] else ""),
        f"samples: {result.samples} (seed {result.seed}); {SAMPLING}",
        f"verdict: agrees when max relative error <= {TOLERANCE:g}; relative error = {RELATIVE_ERROR_DEFINITION}",
    ]
    lines += [f"note: {note}" for note in result.notes]
    lines.append("")
    width = max([len(term.name) for term in result.terms] + [5])
    header = f"{'entry':<{width}} {'group':<16} {'max abs err':>12} {'max rel err':>12}  verdict"
    lines += [header, "-" * len(header)]
    for term in result.terms:
        lines.append(f"{term.name:<{width}} {term.group:<16} {_number(term.max_abs_error):>12} "
                     f"{_number(term.max_rel_error):>12}  {term.verdict}{'*' if term.qualification else ''}")
    if any(term.qualification for term in result.terms):
        lines.append("* agrees within the URDF's departure from the model class (see the note above)")
    wrong = [term for term in result.terms if term.verdict == "disagrees"]
    lines.append("")
    if not wrong:
        lines.append("Every entry agrees.")
    for term in wrong:
        lines.append(f"* {term.name} ({term.group}) = {term.expression}")
        if term.located:
            lines.append(f"    located: {'; '.join(term.located)}")
        if term.suggestion:
            lines.append(f"    {term.suggestion}")
        if term.residual is not None:
            label = "printed - corrected" if term.suggestion and "missing" not in term.suggestion else "printed - truth"
            lines.append(f"    {label} = {term.residual}")
        if term.probes:
            probes = term.probes
            lines.append(f"    residual: positions only {_number(probes['positions_only'])}, velocity-dependent "
                         f"{_number(probes['velocity_dependent'])}, input-dependent {_number(probes['input_dependent'])}")
        if not (term.located or term.suggestion):
            lines.append("    not located: no single edit makes it agree")
    if result.claims:
        lines.append("")
        lines.append("Claims (judged on the robot: the engines, a Drake diagram, the exact model where there is one):")
        lines.append(format_table(("claim", "kind", "verdict", "reason"),
                                  [(claim.id, claim.kind, claim.verdict, claim.reason) for claim in result.claims]))
    summary = result.summary
    lines.append("")
    claims = (f" Claims: {summary['claims_hold']} hold, {summary['claims_fail']} fail, {summary['claims_qualified']} "
              "hold with qualification." if summary["claims"] else "")
    lines.append(f"{summary['agree']} of {summary['entries']} entries agree; {summary['disagree']} disagree "
                 f"({summary['definitions_blamed']} definition(s) blamed).{claims} Exit code {result.exit_code}.")
    return "\n".join(lines)

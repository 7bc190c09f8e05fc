"""Section IV rerun: the paper's three initial states, both angle treatments, Figs. 2–3 style."""

from __future__ import annotations

from qtoolkit.method.backward import ANGLE_TREATMENTS
from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED, OBSERVATIONS_AS_PRINTED, SIMULATION_DURATION
from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.report.sections.paper_claims import run_verdicts
from qtoolkit.sim.reference import REFERENCE_METHOD, REFERENCE_TOLERANCE
from qtoolkit.studies.comparison.plan import COMPARISON_INTEGRATOR
from qtoolkit.studies.paper_runs.crossings import SWITCHING_JUMP
from qtoolkit.studies.paper_runs.figures import treatment_figure
from qtoolkit.sim.simulation import DEFAULT_ACCURACY
from qtoolkit.studies.paper_runs.runs import reproduce_paper_simulations

__all__ = ["build", "simulations_for_report"]

#: Horizon [s] and requested accuracy [dimensionless, per step] of the quick report's runs:
#: enough to show the start of each swing-up and keep the check against solve_ivp meaningful.
_QUICK_DURATION = 2.5
_QUICK_ACCURACY = 1e-5
#: Initial states of the file's claims and of Section IV's runs are the same state when they
#: agree to this [rad, rad/s] (both are the printed numbers, π as a double).
_SAME_STATE = 1e-12


def simulations_for_report(context):
    """The six runs (cached per report): the paper's 30 s at the runs' default accuracy in full
    mode, shorter and looser when quick."""
    duration = context.choose(full=SIMULATION_DURATION, quick=_QUICK_DURATION)
    accuracy = context.choose(full=DEFAULT_ACCURACY, quick=_QUICK_ACCURACY)
    # COMPARISON_INTEGRATOR: far fewer steps than the default at the same requested accuracy.
    return context.cached("paper_simulations", lambda: reproduce_paper_simulations(
        params=context.params, duration=duration, accuracy=accuracy, integrator=COMPARISON_INTEGRATOR))


def _verdict(held: int, total: int) -> str:
    """All of ``total`` cases held: holds; some: holds with qualification; none: fails."""
    return "holds" if held == total else ("holds with qualification" if held else "fails")


def _run_rows(runs) -> tuple[tuple[str, ...], ...]:
    rows = []
    for run in runs:
        summary, check = run.summary, run.cross_validation
        final = "" if summary.converged else "(" + ", ".join(f"{v:.3g}" for v in summary.final_state_wrapped) + ")"
        peaks = (summary.peak_abs_x3, summary.peak_abs_x4, summary.peak_abs_u, summary.integral_u_squared)
        rows.append((
            run.label, "yes" if summary.converged else "no",
            "–" if summary.time_to_upright is None else f"{summary.time_to_upright:.2f}", final,
            *(f"{value:.3g}" for value in peaks), str(summary.wrap_crossings), f"{run.largest_jump:.3g}",
            f"{'agree' if check.agree else 'DISAGREE'} ({check.final_state_difference:.0e})",
        ))
    return tuple(rows)


def build(context) -> SectionOutput:
    simulations = simulations_for_report(context)
    first = simulations.runs[0]
    blocks: list = [
        Heading("Section IV: the paper's simulations, rerun"),
        Anchor("simulations"),
        Text(
            f"Table I parameters, k = {simulations.gains}, {simulations.duration:g} s from the paper's three initial "
            f"states, in both angle treatments: <b>unwrapped</b> (the law on the real line, continuous ζ) and "
            f"<b>wrapped</b> (x1, x2 wrapped to (−π, π] before the law, ζ by its principal closed form). Each run is "
            f"a Drake diagram (AcrobotPlant + the controller LeafSystem; {first.run.integrator}) cross-validated "
            f"against scipy solve_ivp ({REFERENCE_METHOD}, rtol = atol = {REFERENCE_TOLERANCE:g}). Criterion — "
            f"{first.summary.criterion}. "
            "Wrap crossings count passages of x1 or x2 through odd multiples of π, where the wrapped law is "
            "discontinuous; the jump is the difference of the law's one-sided limits there."
        ),
    ]
    header = ("initial state", "conv.", "t upright [s]", "final (wrapped)", "max|x3|", "max|x4|", "max|u| [N·m]",
              "∫u² dt", "wraps", "max jump [N·m]", "Drake vs scipy")
    for angles in ANGLE_TREATMENTS:
        runs = simulations.runs_for(angles)
        observations = simulations.observations[angles]
        highlights = tuple((index, VERDICT_COLOURS["holds" if run.summary.converged else "fails"])
                           for index, run in enumerate(runs))
        blocks += [
            Heading(f"Angles {angles}", level=2),
            Anchor(f"simulations-{angles}"),
            Figure(treatment_figure(simulations, angles),
                   caption=f"The three runs overlaid, {angles} angles, in the style of Figs. 2 and 3, with u(t).",
                   width=0.95),
            Table(header=header, rows=_run_rows(runs), font_size=6.5, highlights=highlights,
                  widths=(2.2, 0.6, 0.9, 1.6, 0.7, 0.7, 0.9, 0.9, 0.6, 0.9, 1.2)),
            Table(header=("observation", "criterion (computed)", "holds", "detail"),
                  rows=tuple((o.key, o.criterion, "yes" if o.holds else "no", o.detail) for o in observations),
                  widths=(1.2, 3.0, 0.6, 4.6), font_size=7,
                  caption=f"Section IV observations judged on the {angles} runs."),
        ]
    claims = []
    file_runs = run_verdicts(context)  # the derivation file's runs of the same states (full report only)
    for number, (label, x0) in enumerate(INITIAL_STATES_AS_PRINTED.items(), start=1):
        outcome = {run.angles: run for run in simulations.runs if run.label == label}
        converged = [angles for angles, run in outcome.items() if run.summary.converged]
        parts = []
        for angles, run in outcome.items():
            summary = run.summary
            if summary.converged:
                parts.append(f"{angles}: upright at {summary.time_to_upright:.1f} s, max|u| {summary.peak_abs_u:.3g} N·m")
            else:
                ended = ", ".join(f"{v:.2f}" for v in summary.final_state_wrapped)
                parts.append(f"{angles}: not upright after {simulations.duration:g} s, "
                             f"ends at ({ended}) mod 2π")
        for start, (file_claim, file_verdict) in file_runs.items():
            if len(start) == len(x0) and all(abs(a - b) <= _SAME_STATE for a, b in zip(start, x0)):
                parts.append(f"the derivation file's claim {file_claim} (unwrapped law, the URDF's MultibodyPlant, "
                             f"qtoolkit check): {file_verdict}")
        claims.append(Claim(
            id=f"simulation_{number}", verdict=_verdict(len(converged), len(outcome)),
            reason="; ".join(parts),
            statement=f"Section IV: the controller swings up / stabilizes from {label} x0 = "
            f"({', '.join(f'{v:.3g}' for v in x0)})",
            anchor="simulations",
        ))
    for key in OBSERVATIONS_AS_PRINTED:
        verdicts = {angles: next(o for o in simulations.observations[angles] if o.key == key) for angles in ANGLE_TREATMENTS}
        claims.append(Claim(
            id=key, statement=f"Section IV: {OBSERVATIONS_AS_PRINTED[key]}",
            verdict=_verdict(sum(o.holds for o in verdicts.values()), len(verdicts)),
            reason="; ".join(f"{angles}: {o.detail}" for angles, o in verdicts.items()), anchor="simulations",
        ))
    wrapped = simulations.runs_for("wrapped")
    largest_wrapped_jump = max((run.largest_jump for run in wrapped), default=0.0)
    largest_unwrapped_jump = max((run.largest_jump for run in simulations.runs_for("unwrapped")), default=0.0)
    crossings = sum(run.summary.wrap_crossings for run in wrapped)
    claims.append(Claim(
        id="no_switching", statement="Abstract: one smooth controller, it does not require switching",
        verdict="holds with qualification" if largest_wrapped_jump > SWITCHING_JUMP else "holds",
        reason=(
            f"the law on the real line (unwrapped) is continuous (largest one-sided difference "
            f"{largest_unwrapped_jump:.1e} N·m at a crossing); on the circle (wrapped, principal ζ) it jumps by up "
            f"to {largest_wrapped_jump:.3g} N·m at {crossings} crossings of ±π in the three runs"
        ),
        anchor="simulations-wrapped",
    ))
    return SectionOutput(blocks=blocks, claims=claims)

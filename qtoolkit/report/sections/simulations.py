"""Section IV rerun: the paper's three initial states in both angle treatments (Figs. 2–3 redrawn),
each run's outcome class, the swing-up frame by frame, phase portraits, runs behind a torque limit
and the wrapped law's jump at ±π."""

from __future__ import annotations

import math

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.method.backward import ANGLE_TREATMENTS
from qtoolkit.paper.section4 import INITIAL_STATES_AS_PRINTED, OBSERVATIONS_AS_PRINTED, SIMULATION_DURATION
from qtoolkit.report.blocks import Anchor, Claim, Figure, Finding, Heading, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.report.sections.paper_claims import run_verdicts
from qtoolkit.sim.metrics import UPRIGHT_BALL
from qtoolkit.sim.outcomes import OFFSET_RADIUS, REST_TOLERANCE
from qtoolkit.sim.reference import REFERENCE_METHOD, REFERENCE_TOLERANCE
from qtoolkit.sim.simulation import DEFAULT_ACCURACY
from qtoolkit.studies.comparison.plan import COMPARISON_INTEGRATOR
from qtoolkit.studies.comparison.text import integrator_words
from qtoolkit.studies.paper_runs.crossings import SWITCHING_JUMP
from qtoolkit.studies.paper_runs.figures import (
    crossing_figure, largest_jump_crossing, limited_runs_figure, phase_portrait_figure, series_limits, treatment_figure,
    zoom_window,
)
from qtoolkit.studies.paper_runs.filmstrip import filmstrip_figure
from qtoolkit.studies.paper_runs.observations import static_torque_scale
from qtoolkit.studies.paper_runs.runs import LIMITED_RUN_START, reproduce_limited_runs, reproduce_paper_simulations
from qtoolkit.studies.paper_runs.text import outcome_cell

__all__ = ["build", "limited_runs_for_report", "simulations_for_report"]

#: Horizon [s] and requested accuracy [dimensionless, per step] of the quick report's runs:
#: enough to show the start of each swing-up and keep the check against solve_ivp meaningful.
_QUICK_DURATION = 2.5
_QUICK_ACCURACY = 1e-5
#: Initial states of the file's claims and of Section IV's runs are the same state when they
#: agree to this [rad, rad/s] (both are the printed numbers, π as a double).
_SAME_STATE = 1e-12
#: Torque limits [N·m] of the limited runs from hanging: Drake's Spong controller's bound, and one
#: behind which the swing-up from hanging still succeeds (the comparison runs the same two).
_TORQUE_LIMITS = (20.0, 1000.0)
#: The paper's run drawn frame by frame: the first, from hanging.
_FILMSTRIP_RUN = "swing-up from hanging"


def simulations_for_report(context):
    """The six runs (cached per report): the paper's 30 s at the runs' default accuracy in full
    mode, shorter and looser when quick."""
    duration = context.choose(full=SIMULATION_DURATION, quick=_QUICK_DURATION)
    accuracy = context.choose(full=DEFAULT_ACCURACY, quick=_QUICK_ACCURACY)
    # COMPARISON_INTEGRATOR: far fewer steps than the default at the same requested accuracy.
    return context.cached("paper_simulations", lambda: reproduce_paper_simulations(
        params=context.params, duration=duration, accuracy=accuracy, integrator=COMPARISON_INTEGRATOR))


def limited_runs_for_report(context):
    """The unwrapped law from hanging behind each of :data:`_TORQUE_LIMITS` (cached per report),
    with the horizon, accuracy and integrator of :func:`simulations_for_report`."""
    duration = context.choose(full=SIMULATION_DURATION, quick=_QUICK_DURATION)
    accuracy = context.choose(full=DEFAULT_ACCURACY, quick=_QUICK_ACCURACY)
    return context.cached("paper_limited_runs", lambda: reproduce_limited_runs(
        limits=_TORQUE_LIMITS, params=context.params, duration=duration, accuracy=accuracy,
        integrator=COMPARISON_INTEGRATOR))


def _verdict(held: int, total: int) -> str:
    """All of ``total`` cases held: holds; some: holds with qualification; none: fails."""
    return "holds" if held == total else ("holds with qualification" if held else "fails")


def _state(values, digits: int = 3) -> str:
    return "(" + ", ".join(f"{value:.{digits}g}" for value in values) + ")"


_RUN_HEADER = ("initial state", "outcome", "t upright [s]", "final (wrapped)", "max|x3|", "max|x4|", "max|u| [N·m]",
               "∫u² dt", "wraps", "max jump [N·m]", "Drake vs scipy")
_RUN_WIDTHS = (2.0, 1.7, 0.8, 1.5, 0.7, 0.7, 0.9, 0.9, 0.6, 0.9, 1.2)


def _run_rows(runs) -> tuple[tuple[str, ...], ...]:
    rows = []
    for run in runs:
        summary, check = run.summary, run.cross_validation
        final = "" if summary.converged else _state(summary.final_state_wrapped)
        peaks = (summary.peak_abs_x3, summary.peak_abs_x4, summary.peak_abs_u, summary.integral_u_squared)
        rows.append((
            run.label, outcome_cell(summary),
            "–" if summary.time_to_upright is None else f"{summary.time_to_upright:.2f}", final,
            *(f"{value:.3g}" for value in peaks), str(summary.wrap_crossings), f"{run.largest_jump:.3g}",
            f"{'agree' if check.agree else 'DISAGREE'} ({check.final_state_difference:.0e})",
        ))
    return tuple(rows)


def _highlights(runs) -> tuple[tuple[int, str], ...]:
    return tuple((index, VERDICT_COLOURS["holds" if run.summary.converged else "fails"])
                 for index, run in enumerate(runs))


def _run_table(runs, caption: str) -> Table:
    return Table(header=_RUN_HEADER, rows=_run_rows(runs), font_size=6.5, highlights=_highlights(runs),
                 widths=_RUN_WIDTHS, caption=caption)


def _ending(run, duration: float) -> str:
    """How a run ends, as a verb phrase ("is upright from 12.7 s", "comes to rest at …"), for claims and findings."""
    summary = run.summary
    if summary.converged:
        return f"is upright from {summary.time_to_upright:.1f} s"
    outcome = summary.outcome
    if outcome.offset is not None:
        return (f"comes to rest at a {outcome.name.replace('_', ' ')}, ({outcome.offset[0]:.2f}, "
                f"{outcome.offset[1]:.2f}) mod 2π, held by {outcome.holding_torque:.3g} N·m")
    if outcome.name == "no_equilibrium":
        approach = outcome.approach
        if approach is not None and approach.decaying:
            return (f"is still moving after {duration:g} s but approaching the upright (entry ≈ "
                    f"{approach.estimated_entry_time:.3g} s)")
        return f"is still moving after {duration:g} s"
    return "diverges"


def _introduction(simulations) -> Text:
    first = simulations.runs[0]
    return Text(
        f"Table I parameters, k = {simulations.gains}, {simulations.duration:g} s from the paper's three initial "
        f"states, in both angle treatments: <b>unwrapped</b> (the law on the real line, continuous ζ) and "
        f"<b>wrapped</b> (x1, x2 wrapped to (−π, π] before the law, ζ by its principal closed form). Each run is "
        f"a Drake diagram (Drake's acrobot plant and the controller as a Drake system; "
        f"{integrator_words(first.run.integrator)}) cross-validated by an independent SciPy integration "
        f"({REFERENCE_METHOD}, relative and absolute tolerance {REFERENCE_TOLERANCE:g}). Criterion — "
        f"{first.summary.criterion}. The peaks and ∫u² dt are over every integrator step, not the 10 ms log. "
        f"Each run's <b>outcome</b> is one of: <i>upright</i> (the criterion holds); <i>offset equilibrium</i> or "
        f"<i>spurious equilibrium</i> (at rest — rates and accelerations below {REST_TOLERANCE:g} — within "
        f"{OFFSET_RADIUS:g} rad of the upright in (x1, x2) mod 2π, or farther), with the torque that holds it; "
        f"<i>still moving</i> at the end, with whether the closed loop's linearisation at the upright says it is "
        f"approaching it and when it would enter the ball; <i>diverged</i>. Wrap crossings count passages of x1 or "
        f"x2 through odd multiples of π, where the wrapped law is discontinuous; the jump is the difference of the "
        f"law's one-sided limits there."
    )


def _treatment_blocks(simulations, angles: str, limits: dict) -> list:
    runs = simulations.runs_for(angles)
    failed = [run for run in runs if not run.summary.converged]
    caption = (f"The {angles} law's three runs (Figs. 2 and 3 redrawn): angles modulo 2π with the upright band "
               f"|angle| ≤ {UPRIGHT_BALL:g} rad, rates (symmetric log), u over the first seconds, |u| over the run "
               f"(log); both treatments' figures share their y-scales.")
    if failed:
        caption += " Dashed, ending in ×: not upright at the end."
    return [
        Heading(f"Angles {angles}", level=2),
        Anchor(f"simulations-{angles}"),
        Figure(treatment_figure(simulations, angles, limits=limits), caption=caption, width=1.0),
        _run_table(runs, caption=f"The {angles} runs: outcome class and figures (red: not upright at the end)."),
    ]


def _observation_blocks(simulations) -> list:
    rows = []
    for index, key in enumerate(OBSERVATIONS_AS_PRINTED, start=1):
        for number, angles in enumerate(ANGLE_TREATMENTS):
            verdict = next(o for o in simulations.observations[angles] if o.key == key)
            rows.append((f"Observation {index}" if number == 0 else "", verdict.criterion if number == 0 else "", angles,
                         "yes" if verdict.holds else "no", verdict.detail))
    return [
        Heading("Section IV's observations", level=2),
        Anchor("simulations-observations"),
        Table(header=("observation", "criterion (computed)", "angles", "holds", "detail"), rows=tuple(rows),
              widths=(1.1, 2.7, 0.9, 0.5, 4.3), font_size=7,
              caption="Section IV's three observations judged on each treatment's runs."),
    ]


def _detail_blocks(simulations, limited) -> list:
    blocks: list = []
    filmed = next((run for run in simulations.runs_for("unwrapped") if run.label == _FILMSTRIP_RUN), None)
    if filmed is not None:
        swing_end = zoom_window(filmed.run.t, filmed.run.u)[1]
        blocks += [
            Heading("The swing-up from hanging, frame by frame", level=2),
            Anchor("simulations-filmstrip"),
            Figure(filmstrip_figure(filmed.run, simulations.params, entry=filmed.summary.time_to_upright,
                                    swing_end=swing_end),
                   caption=(f"The unwrapped law's swing-up from hanging, posed from the logged state (shoulder black, "
                            f"elbow red, l1 = {simulations.params.l1:g} m, l2 = {simulations.params.l2:g} m): top row "
                            f"over the first {swing_end:.3g} s, with the frame at the largest logged |u|; bottom row "
                            f"until it balances; grey: the tip's path since the previous frame."),
                   width=1.0),
        ]
    blocks += [
        Heading("Phase portraits", level=2),
        Anchor("simulations-phase"),
        Figure(phase_portrait_figure(simulations),
               caption=("Phase portraits: each link's angle modulo 2π against its rate (symmetric log), one row per "
                        "treatment, on one scale."), width=1.0),
    ]
    if limited:
        blocks += [
            Heading("Behind a torque limit", level=2),
            Anchor("simulations-limited"),
            Text(f"The unwrapped law from {LIMITED_RUN_START.removeprefix('swing-up from ')} with its torque saturated "
                 f"(Drake's Saturation block) at ±" + ", ±".join(f"{run.run.torque_limit:g}" for run in limited)
                 + " N·m, everything else as above."),
            Figure(limited_runs_figure(limited),
                   caption=("The torque-limited runs, one row each on shared axes: the angles modulo 2π with the "
                            "upright band, the rates, and the saturated torque against its limit (dotted)."),
                   width=1.0),
            _run_table(limited, caption="The torque-limited runs: outcome class and figures."),
        ]
    chosen = largest_jump_crossing(simulations.runs_for("wrapped"))
    if chosen is not None:
        crossing, run = chosen
        controllers = {angles: make_controller(ControllerChoice.quotient(angles, simulations.gains), simulations.params)
                       for angles in ANGLE_TREATMENTS}
        blocks += [
            Heading("The wrapped law's jump at ±π", level=2),
            Anchor("simulations-jump"),
            Figure(crossing_figure(crossing, controllers=controllers, run=run.run),
                   caption=(f"The wrapped run from {run.label.removeprefix('swing-up from ')}: {crossing.angle} passes "
                            f"{crossing.level / math.pi:+.0f}π at t = {crossing.time:.3f} s (event detection). Both "
                            f"laws through that state, {crossing.angle} moved across the level (left), and along the "
                            f"run (right): the wrapped law jumps by {crossing.jump:+.4g} N·m, the unwrapped does not."),
                   width=1.0),
        ]
    return blocks


def _run_claims(simulations, context) -> list[Claim]:
    claims = []
    file_runs = run_verdicts(context)  # the derivation file's runs of the same states (full report only)
    for number, (label, x0) in enumerate(INITIAL_STATES_AS_PRINTED.items(), start=1):
        outcome = {run.angles: run for run in simulations.runs if run.label == label}
        converged = [angles for angles, run in outcome.items() if run.summary.converged]
        parts = []
        for angles, run in outcome.items():
            ending = _ending(run, simulations.duration)
            if run.summary.converged:
                ending += f", max|u| {run.summary.peak_abs_u:.3g} N·m"
            parts.append(f"the {angles} law {ending}")
        for start, (file_claim, file_verdict) in file_runs.items():
            if len(start) == len(x0) and all(abs(a - b) <= _SAME_STATE for a, b in zip(start, x0)):
                parts.append(f"the derivation file's claim {file_claim} (unwrapped law, the URDF's MultibodyPlant, "
                             f"qtoolkit check): {file_verdict}")
        claims.append(Claim(
            id=f"simulation_{number}", verdict=_verdict(len(converged), len(outcome)),
            reason="; ".join(parts),
            statement=f"Section IV: the controller swings up / stabilizes from {label} x0 = {_state(x0)}",
            anchor="simulations", origin="paper",
        ))
    for key in OBSERVATIONS_AS_PRINTED:
        verdicts = {angles: next(o for o in simulations.observations[angles] if o.key == key) for angles in ANGLE_TREATMENTS}
        claims.append(Claim(
            id=key, statement=f"Section IV: {OBSERVATIONS_AS_PRINTED[key]}",
            verdict=_verdict(sum(o.holds for o in verdicts.values()), len(verdicts)),
            reason="; ".join(f"{angles}: {o.detail}" for angles, o in verdicts.items()),
            anchor="simulations-observations", origin="paper",
        ))
    return claims


def _switching(simulations) -> tuple[float, float, int]:
    wrapped = simulations.runs_for("wrapped")
    largest_wrapped = max((run.largest_jump for run in wrapped), default=0.0)
    largest_unwrapped = max((run.largest_jump for run in simulations.runs_for("unwrapped")), default=0.0)
    return largest_wrapped, largest_unwrapped, sum(run.summary.wrap_crossings for run in wrapped)


def _reaches(simulations) -> dict[str, list[str]]:
    """Angle treatment → the labels of the paper's states from which it reaches the upright."""
    return {angles: [run.label for run in simulations.runs_for(angles) if run.summary.converged]
            for angles in ANGLE_TREATMENTS}


def _smooth_and_all(simulations) -> list[str]:
    """The angle treatments whose law is continuous and reaches the upright from all three states."""
    largest_wrapped = _switching(simulations)[0]
    reaches = _reaches(simulations)
    return [angles for angles in ANGLE_TREATMENTS if len(reaches[angles]) == len(INITIAL_STATES_AS_PRINTED)
            and (angles == "unwrapped" or largest_wrapped <= SWITCHING_JUMP)]


def _toolkit_claims(simulations, limited) -> list[Claim]:
    largest_wrapped, largest_unwrapped, crossings = _switching(simulations)
    claims = [Claim(
        id="no_switching", statement="Abstract: one smooth controller, it does not require switching",
        verdict="holds with qualification" if largest_wrapped > SWITCHING_JUMP else "holds",
        reason=(
            f"the law on the real line (unwrapped) is continuous (largest one-sided difference "
            f"{largest_unwrapped:.1e} N·m at a crossing); on the circle (wrapped, principal ζ) it jumps by up "
            f"to {largest_wrapped:.3g} N·m at {crossings} crossings of ±π in the three runs"
        ),
        anchor="simulations-jump" if largest_wrapped > 0 else "simulations-wrapped", origin="paper",
    )]
    reaches = _reaches(simulations)
    total = len(INITIAL_STATES_AS_PRINTED)
    smooth_and_all = _smooth_and_all(simulations)
    claims.append(Claim(
        id="one_smooth_law_for_all_runs",
        statement="One angle treatment of the law is both continuous and reaches the upright from all three of "
                  "Section IV's initial states (the abstract's smooth controller and Section IV's runs together)",
        verdict="holds" if smooth_and_all else "fails",
        reason="; ".join(f"{angles}: upright from {len(reaches[angles])} of {total}"
                         + (", continuous" if angles == "unwrapped" or largest_wrapped <= SWITCHING_JUMP
                            else f", jumps by up to {largest_wrapped:.3g} N·m") for angles in ANGLE_TREATMENTS),
        anchor="simulations", origin="toolkit",
    ))
    runs = (*simulations.runs, *limited)
    agreeing = sum(run.cross_validation.agree for run in runs)
    claims.append(Claim(
        id="simulations_cross_validated",
        statement="Every Section IV run (and the torque-limited ones) agrees with an independent SciPy integration",
        verdict=_verdict(agreeing, len(runs)),
        reason=f"{agreeing} of {len(runs)} runs agree (same outcome, final states within the tolerance); "
               + "; ".join(f"{run.label} ({run.angles}): {run.cross_validation.explanation}" for run in runs
                           if not run.cross_validation.agree),
        anchor="simulations", origin="toolkit",
    ))
    return claims


def _findings(simulations) -> list[Finding]:
    findings = []
    hanging = [run for run in simulations.runs if run.label == _FILMSTRIP_RUN]
    if hanging:
        scale = static_torque_scale(simulations.params)
        parts = [f"the {run.angles} law peaks at |u| = {run.summary.peak_abs_u:.3g} N·m ({run.summary.peak_abs_u / scale:.0f} "
                 f"× g·c5) and {_ending(run, simulations.duration)}" for run in hanging]
        findings.append(Finding(
            text=(f"The swing-up from hanging needs torques far beyond the arm's scale: over every integrator step, "
                  f"{'; '.join(parts)} (g·c5 = {scale:.3g} N·m holds link 2 horizontal)."),
            anchor="simulations", rank=30, claims=("observation_3",)))
    reaches = _reaches(simulations)
    largest_wrapped, _, crossings = _switching(simulations)
    total = len(INITIAL_STATES_AS_PRINTED)

    def which(angles: str) -> str:
        runs = simulations.runs_for(angles)
        if len(reaches[angles]) == total:
            return f"achieves all {total} runs"
        missed = [run for run in runs if not run.summary.converged]
        return (f"achieves {len(reaches[angles])} of the {total} runs — " + "; ".join(
            f"in the {run.label} x0 = {_state(run.x0)} it {_ending(run, simulations.duration)}" for run in missed))

    findings.append(Finding(
        text=(f"“One smooth controller” and Section IV's runs "
              f"{'hold together' if _smooth_and_all(simulations) else 'do not hold together'}: the continuous (unwrapped) law "
              f"{which('unwrapped')}; the wrapped law {which('wrapped')}, but it jumps by up to "
              f"{largest_wrapped:.3g} N·m at {crossings} crossings of ±π."),
        anchor="simulations", rank=31, claims=("one_smooth_law_for_all_runs", "no_switching")))
    return findings


def build(context) -> SectionOutput:
    simulations = simulations_for_report(context)
    limited = limited_runs_for_report(context)
    limits = series_limits(simulations)
    blocks: list = [Heading("Section IV: the paper's simulations, rerun"), Anchor("simulations"),
                    _introduction(simulations)]
    for angles in ANGLE_TREATMENTS:
        blocks += _treatment_blocks(simulations, angles, limits)
    blocks += _observation_blocks(simulations)
    blocks += _detail_blocks(simulations, limited)
    claims = _run_claims(simulations, context) + _toolkit_claims(simulations, limited)
    return SectionOutput(blocks=blocks, claims=claims, findings=_findings(simulations))

"""Batch studies: domain of attraction, gains and saturation, robustness (qtoolkit.studies.batch).

The report chooses each study's size (quick or full, :meth:`ReportContext.choose`), runs it once
(:meth:`ReportContext.cached`), has its claims judged (:mod:`qtoolkit.studies.batch.claims`) and
typesets its tables (:mod:`qtoolkit.studies.batch.tables`) and figures
(:mod:`qtoolkit.studies.batch.figures`) with the words below. Every sentence that states a result
is built from the study's numbers; each section adds its most important results as findings.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from qtoolkit.checks.display import readable
from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.report.blocks import Anchor, Claim, Figure, Finding, Heading, SectionOutput, Table, Text
from qtoolkit.report.context import ReportContext

__all__ = [
    "DOA_GRID", "DOA_HALVING_CELLS", "GAINS_DOA_GRID", "GAINS_DOA_HALVING_CELLS", "build_domain_of_attraction",
    "build_gains", "build_robustness",
]

#: Grid of the domain-of-attraction maps, per mode (cells along each axis of the (x1, x2) box).
DOA_GRID = {"full": 60, "quick": 12}
#: Cells of each map checked at h/2: a 30 × 30 sub-lattice of the full map; every cell of the quick one.
DOA_HALVING_CELLS = {"full": 900, "quick": 144}
#: Grid of the chosen gain sets' maps and the cells of each checked at h/2, per mode.
GAINS_DOA_GRID = {"full": 30, "quick": 8}
GAINS_DOA_HALVING_CELLS = {"full": 225, "quick": 64}


def _mode(context: ReportContext, values: dict):
    return context.choose(full=values["full"], quick=values["quick"])


def _claims(claims: tuple[ClaimCheck, ...], anchor: str) -> list[Claim]:
    from qtoolkit.studies.batch.claims import claim_origin

    return [Claim(id=claim.id, statement=claim.statement, verdict=claim.verdict, reason=claim.reason, anchor=anchor,
                  origin=claim_origin(claim.id))
            for claim in claims]


def _table(header, rows, *, caption: str = "", font_size: float = 7.0, widths=None) -> Table:
    """A study table with its cells' mathematics typeset (:func:`qtoolkit.checks.display.readable`:
    k_i → k with subscript i, x1 → x with subscript 1); the studies' tables are plain text."""
    return Table(header=tuple(readable(str(cell)) for cell in header),
                 rows=tuple(tuple(readable(str(cell)) for cell in row) for row in rows),
                 caption=caption, font_size=font_size, widths=widths)


def _output(blocks: list, claims: tuple[ClaimCheck, ...], anchor: str, findings) -> SectionOutput:
    """The section's output; a finding names only the claims the section has."""
    ids = {claim.id for claim in claims}
    kept = [replace(finding, claims=tuple(claim for claim in finding.claims if claim in ids))
            for finding in findings if finding is not None]
    return SectionOutput(blocks=blocks, claims=_claims(claims, anchor), findings=kept)


def _opening(title: str, anchor: str, text: str) -> list:
    return [Heading(title), Anchor(anchor), Text(text)]


def _grid(size: int) -> str:
    return f"{size}×{size}"


def _classes_text() -> str:
    from qtoolkit.sim.outcomes import OFFSET_RADIUS, REST_TOLERANCE

    return (f"Every run is classified: <i>upright</i> (the criterion holds); <i>offset equilibrium</i> (at rest — "
            f"|x3|, |x4|, |ẋ3|, |ẋ4| ≤ {REST_TOLERANCE:g} — within {OFFSET_RADIUS:g} rad of the upright, angles "
            f"modulo 2π); <i>spurious equilibrium</i> (at rest farther away); <i>no equilibrium</i> (still moving at "
            f"the end); <i>diverged</i>. The accelerations are the kernel's own closed loop at the final state.")


# -- domain of attraction ---------------------------------------------------------------------------


def _doa_study(context: ReportContext):
    from qtoolkit.studies.batch.doa import run_doa_study

    return context.cached("study:doa", lambda: run_doa_study(grid=_mode(context, DOA_GRID),
                                                               halving_cells=_mode(context, DOA_HALVING_CELLS)))


def _grid_paragraph(study, context: ReportContext) -> str:
    """Why quick and full modes give different fractions, from the maps themselves."""
    grids = f"{_grid(DOA_GRID['quick'])} in quick mode, {_grid(DOA_GRID['full'])} in the full report"
    text = (f"A fraction is a share of grid cells, each standing for an equal part of the box; the cells near the "
            f"basin's boundary fall on one side or the other depending on where the grid puts them, so maps on "
            f"different grids give slightly different fractions of the same basin. This report's maps are "
            f"{_grid(study.maps[0].slice.sizes[0])} ({grids}); the gains section measures the chosen gain sets on "
            f"{_grid(GAINS_DOA_GRID['quick'])} (quick) or {_grid(GAINS_DOA_GRID['full'])} (full) grids. Every "
            f"fraction is therefore given with its grid.")
    sampled = [item for item in study.maps if item.halving is not None and item.halving.stride > 1
               and item.halving.reliable and item.fraction < 1]
    if sampled:
        item = sampled[0]
        text += (f" The {item.controller.long_label} map itself shows the size of the effect: read on its "
                 f"{item.halving.sample_text()} alone, it gives {100 * item.halving.fraction_coarse:.1f} % against "
                 f"{100 * item.fraction:.1f} % on the whole grid.")
    return text


def _spurious_finding(study) -> Finding | None:
    unwrapped = [item for item in study.maps if item.controller.name == "quotient" and item.controller.angles == "unwrapped"]
    if not unwrapped or not unwrapped[0].equilibria:
        return None
    item = unwrapped[0]
    poses = "; ".join(f"E{number} at (x1, x2) = ({e.state_wrapped[0]:.3g}, {e.state_wrapped[1]:.3g}) rad modulo 2π, held "
                      f"by u = {e.torque:.3g} N·m ({e.classification})"
                      for number, e in enumerate(item.equilibria, start=1))
    ended = int(np.sum(item.ended_at >= 0))
    wrapped = [other for other in study.maps if other.controller.name == "quotient" and other.controller.angles == "wrapped"]
    other = ""
    if wrapped:
        spurious = wrapped[0].outcomes.counts()["spurious_equilibrium"]
        other = (f"; from the same box the wrapped law swings up {100 * wrapped[0].fraction:.1f} %, "
                 f"{spurious} of its runs ending at rest elsewhere")
    return Finding(
        text=(f"The quotient law with k = (10, 1, 1, 1), unwrapped, has {len(item.equilibria)} closed-loop equilibria "
              f"besides the upright that attract runs from rest, which the paper does not mention: {poses}. They take "
              f"{ended} of the {item.result.size} cells of the (x1, x2) box at rest ({100 * ended / item.result.size:.1f} "
              f"%, {item.grid_text}){other}."),
        anchor="study-spurious", rank=50, claims=("doa_swing_up_without_switching",))


def _chaos_finding(study) -> Finding | None:
    chaotic = [item for item in study.maps if item.halving is not None and not item.halving.reliable]
    reproducible = [item for item in study.maps if item.halving is not None and item.halving.reliable]
    if not chaotic:
        return None
    parts = []
    for item in chaotic:
        halving = item.halving
        moved = ("" if halving.changed_by_perturbation is None else
                 f", and moving x1(0) by 1e-9 rad changes {100 * halving.changed_by_perturbation / halving.runs:.0f} %")
        parts.append(f"{item.controller.long_label}: halving the step changes {100 * halving.changed_fraction:.0f} % "
                     f"of its checked verdicts{moved} — {halving.verdict}, so its {100 * item.fraction:.1f} % upright "
                     f"at {item.result.settings.duration:g} s is no domain of attraction")
    if reproducible:
        worst = min(item.halving.agreement for item in reproducible)
        kept = "all" if worst == 1 else f"at least {100 * worst:.1f} %"
        parts.append(f"the other maps keep {kept} of their checked verdicts at h/2 (" + ", ".join(
                         f"{item.controller.angles or item.controller.name}: {100 * item.fraction:.1f} %"
                         for item in reproducible) + f" of the {reproducible[0].grid_text})")
    return Finding(text="A chaotic map is no domain of attraction: " + "; ".join(parts) + ".", anchor="study-step-check",
                   rank=52,
                   claims=("doa_step_justified",))


def build_domain_of_attraction(context: ReportContext) -> SectionOutput:
    """Maps over (x1, x2) at rest (12² quick, 60² full), each with its step check at h/2 (on all
    144 cells quick, a 30 × 30 sub-lattice full)."""
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import doa_claims
    from qtoolkit.studies.batch.doa import CHAOTIC_CHANGE, ordinal
    from qtoolkit.studies.batch.figures import doa_study_figures
    from qtoolkit.studies.paper_runs.filmstrip import poses_figure

    study = _doa_study(context)
    blocks: list = _opening("Domain of attraction", "study-doa", (
        "Thousands of closed-loop runs at once (numba-compiled RK4 generated from the toolkit's sympy law and "
        f"model, both cores). Success criterion: {readable(study.settings.criterion())}. Maps over (x1, x2) with zero "
        "velocities; for the unwrapped treatment the failed runs' end points are refined by root-finding on the "
        f"closed-loop vector field and classified. {_classes_text()} Each map is checked at h/2 on a sub-lattice "
        f"of its own cells: a map whose verdicts change at more than {100 * CHAOTIC_CHANGE:g} % of them depends on "
        "the integration, not only on the closed loop (its cells are then also run with x1(0) moved by 1e-9 rad, "
        "which tells chaos from a coarse step), and its fraction is not a domain of attraction."
    ))
    # Wall times would make two builds with the same seed differ: they stay out of the report.
    blocks.append(_table(tables.DOA_SUMMARY_HEADER[:-1], tables.doa_summary_rows(study, wall_time=False),
                         widths=(2.2, 0.9, 1.1, 1.4, 1.3, 1.0),
                         caption="The share of the box upright at the horizon, per controller, with its grid and its "
                                 "step check; the domain of attraction only where the check is good."))
    blocks.append(_table(tables.OUTCOME_HEADER, tables.outcome_rows(
        [(item.controller.long_label, item.outcomes) for item in study.maps]), widths=(2.2, 1, 1, 1, 1.6, 1),
        caption="How the runs of each map end (cells per outcome class)."))
    for number, (item, (name, figure)) in enumerate(zip(study.maps, doa_study_figures(study).items())):
        # The unwrapped map has a second panel (where the failed runs end): give it the full width.
        width = 1.0 if len(figure.axes) > 1 else 0.66
        blocks.append(Figure(figure, width=width, caption=(
            f"Outcome classes over the (x1, x2) box at rest, {item.controller.long_label}, {item.grid_text}; axes in "
            "radians" + (", with where the runs that end at rest elsewhere end" if len(figure.axes) > 1 else "")
            + ".")))
        if number == 0:  # after the first map, which it reads
            blocks.append(Text(_grid_paragraph(study, context)))
    equilibria = tables.equilibrium_rows(study)
    if equilibria:
        blocks.append(Heading("Spurious closed-loop equilibria", level=2))
        blocks.append(Anchor("study-spurious"))
        blocks.append(_table(tables.EQUILIBRIUM_HEADER, equilibria, font_size=6.5,
                             caption="Where the failed runs end: equilibria of the closed loop other than the upright."))
        for item in study.maps:
            if item.equilibria:
                blocks.append(Figure(poses_figure(
                    [equilibrium.state for equilibrium in item.equilibria], item.params,
                    [f"E{number}: u = {equilibrium.torque:.3g} N·m\n{equilibrium.runs} cells"
                     for number, equilibrium in enumerate(item.equilibria, start=1)]),
                    width=min(0.9, 0.25 * len(item.equilibria)),  # each pose at the same printed size
                    caption=f"The spurious equilibria of the {item.controller.long_label} law drawn as arm poses "
                            "(shoulder black, elbow red), each with the torque that holds it and the map cells "
                            "that end there."))
    blocks.append(Heading("Is the step small enough?", level=2))
    blocks.append(Anchor("study-step-check"))
    strides = sorted({h.stride for h in study.halving})
    blocks.append(_table(tables.HALVING_HEADER, tables.halving_rows(study), font_size=6.5,
                         widths=(2.2, 1.1, 1.0, 0.8, 0.8, 1.2, 1.0, 1.0),
                         caption="Each map's verdicts on its checked cells (" + " or ".join(
                             "every cell" if stride == 1 else f"every {ordinal(stride)} cell along each axis"
                             for stride in strides) + f") at h and h/2, and, where more than {100 * CHAOTIC_CHANGE:g} % "
                             "change, at h with x1(0) moved by 1e-9 rad."))
    return _output(blocks, doa_claims(study), "study-doa", (_spurious_finding(study), _chaos_finding(study)))


# -- gains and torque limits ------------------------------------------------------------------------


def _gain_finding(search) -> Finding | None:
    paper = next((c for c in search.chosen if c.name == "paper"), None)
    others = [c for c in search.chosen if c.name != "paper"]
    if paper is None or not others:
        return None
    widest = max(others, key=lambda c: c.doa_fraction)
    grid = f"{paper.doa_grid[0]}×{paper.doa_grid[1]} grid"
    if widest.doa_fraction > paper.doa_fraction:
        text = (f"The domain of attraction can be enlarged by the gains, as the paper says: on the {grid}, "
                f"k = ({', '.join(f'{k:.3g}' for k in widest.gains)}) swings up from {100 * widest.doa_fraction:.1f} % "
                f"of the (x1, x2) box at rest, k = (10, 1, 1, 1) from {100 * paper.doa_fraction:.1f} %.")
    else:
        text = (f"No tested gain set enlarges the domain of attraction of k = (10, 1, 1, 1) ({100 * paper.doa_fraction:.1f} "
                f"% of the (x1, x2) box at rest, {grid}); the widest of the others, '{widest.name}', reaches "
                f"{100 * widest.doa_fraction:.1f} % — a search over {len(search.gains)} sets, not a proof.")
    return Finding(text=text, anchor="study-gains", rank=65, claims=("doa_enlarged_by_gains",))


def _saturation_finding(saturation, paper_peak: float) -> Finding | None:
    smallest = saturation.smallest_limit()
    names = [name for name, _ in saturation.initial_states]
    hanging = next((s for s, name in enumerate(names) if "hanging" in name and "perturbed" not in name), None)
    quotient = [(c, controller) for c, controller in enumerate(saturation.controllers) if controller.name == "quotient"]
    if hanging is None or not quotient:
        return None
    parts = []
    for c, controller in quotient:
        value = smallest[c, hanging]
        parts.append(f"{controller.angles}: from {value:g} N·m" if math.isfinite(value) else f"{controller.angles}: no "
                     "tested limit suffices")
    peak = f", where unclipped it peaks at {paper_peak:.3g} N·m" if math.isfinite(paper_peak) else ""
    limits = ", ".join(f"{limit:g}" for limit in saturation.limits if math.isfinite(limit))
    return Finding(
        text=(f"Clipping the torque does not stop the quotient law's swing-up from hanging{peak}: every tested limit "
              f"at or above the smallest sufficient one swings up ({'; '.join(parts)}; limits tried {limits} N·m)."),
        anchor="study-saturation", rank=66, claims=("saturation_large_torques",))


def build_gains(context: ReportContext) -> SectionOutput:
    """The gain search (24 samples and 8² maps quick; 300 samples, every feasible set screened on 10²
    and 30² maps full, each chosen map checked at h/2) and the saturation study (three limits quick, all full)."""
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import tune_claims
    from qtoolkit.studies.batch.figures import tune_study_figures
    from qtoolkit.studies.batch.tune import DEFAULT_TORQUE_LIMITS, TuneStudy, run_gain_search, run_saturation_study

    def compute() -> TuneStudy:
        search = run_gain_search(samples=context.choose(full=300, quick=24), seed=context.seed,
                                 doa_grid=_mode(context, GAINS_DOA_GRID),
                                 doa_candidates=context.choose(full=300, quick=4),
                                 doa_screen_grid=context.choose(full=10, quick=6),
                                 doa_halving_cells=_mode(context, GAINS_DOA_HALVING_CELLS))
        saturation = run_saturation_study(limits=context.choose(full=DEFAULT_TORQUE_LIMITS, quick=(20.0, 1e3, np.inf)))
        return TuneStudy(search=search, saturation=saturation)

    study = context.cached("study:gains", compute)
    search, saturation = study.search, study.saturation
    figures = tune_study_figures(study)
    blocks: list = _opening("Gains and torque limits", "study-gains", (
        "A seeded search over k1…k4 for the trade-off between peak torque, peak velocity and time to upright, "
        "subject to swinging up from (π, 0, 0, 0) and to stable linearised eigenvalues; then the domain-of-"
        "attraction fraction of chosen sets against k = (10, 1, 1, 1), and the success from the paper's initial "
        "states against a torque limit for both controllers. The chosen sets' maps are "
        f"{_grid(search.doa_grid)} grids (the domain-of-attraction section's are {_grid(DOA_GRID['quick'])} quick, "
        f"{_grid(DOA_GRID['full'])} full: the fractions of one gain set differ between the two by the grid), each "
        "checked at h/2 on a sub-lattice of its cells."
    ))
    blocks += [
        _table(tables.QUANTITY_HEADER, tables.gain_search_rows(search), widths=(1, 3)),
        _table(tables.PARETO_HEADER, tables.pareto_rows(search), caption="The Pareto front.", font_size=6.5),
        _table(tables.CHOSEN_HEADER, tables.chosen_rows(search), font_size=6.5,
               widths=(0.9, 1.4, 0.9, 0.9, 0.9, 1.1, 1.0, 1.9),
               caption="Chosen gain sets, their domain-of-attraction fractions with the grid, and the share of checked "
                       "cells whose verdict is unchanged at h/2."),
    ]
    blocks.append(Figure(figures["pareto"], width=0.8, caption=(
        "The gain sets that swing up from (π, 0, 0, 0): peak |u| against peak velocity, coloured by the time to "
        "upright; the Pareto front circled, the chosen sets named.")))
    blocks.append(Figure(figures["doa_of_chosen_gains"], width=0.8, caption=(
        f"Domain of attraction at rest of each chosen set on the {_grid(search.doa_grid)} grid, with the share of its "
        "checked verdicts unchanged at h/2 (a hatched bar would mark a map that is not reproducible).")))
    blocks.append(Heading("Torque limits", level=2))
    blocks.append(Anchor("study-saturation"))
    blocks.append(_table(tables.SATURATION_COMPACT_HEADER, tables.saturation_compact_rows(saturation), font_size=7,
                         widths=(2.0, 1.8, 2.6, 1.0, 2.2),
                         caption="Swing-up under a torque limit (±U saturation); 'none' in the list means no limit; "
                                 "the last column gives the outcome class of each limit that fails."))
    blocks.append(Figure(figures["saturation"], width=0.95, caption=(
        "How each run of the saturation study ends, per torque limit, controller and initial state.")))
    paper = next((c for c in search.chosen if c.name == "paper"), None)
    return _output(blocks, tune_claims(study), "study-gains", (
        _gain_finding(search), _saturation_finding(saturation, paper.peak_torque if paper is not None else float("nan"))))


# -- robustness -------------------------------------------------------------------------------------


def _margin_finding(study) -> Finding | None:
    from qtoolkit.studies.batch.tables import level_text

    quotient = [c for c, controller in enumerate(study.controllers) if controller.name == "quotient"]
    if not quotient:
        return None
    c = quotient[0]
    margins = study.margins(c)
    ranges, nominal_only, failing = [], [], []
    for p, perturbation in enumerate(study.perturbations):
        if study.changes and not np.any(study.changes[p]):
            continue
        margin = margins[p]
        if margin is None:
            failing.append(perturbation.name)
        elif margin[0] == margin[1]:
            nominal_only.append(perturbation.name)
        else:
            unit = "" if perturbation.kind == "scale" else f" {perturbation.unit}"
            factor = "× " if perturbation.kind == "scale" else ""
            ranges.append(f"{perturbation.name} {factor}{level_text(margin[0])} … {level_text(margin[1])}{unit}")
    parts = []
    if ranges:
        parts.append("every run swings up for " + ", ".join(ranges))
    if nominal_only:
        parts.append("at none of the tested perturbed levels of " + ", ".join(nominal_only))
    if failing:
        parts.append("not even at the nominal level for " + ", ".join(failing))
    scores = ", ".join(f"{controller.long_label} {score:.2f}" for controller, score in zip(study.controllers, study.score()))
    return Finding(
        text=(f"Robustness margins, the {study.controllers[c].long_label} designed on Table I, from hanging "
              f"({study.repeats} runs per level): {'; '.join(parts)}. Robustness scores (mean success over the "
              f"perturbed levels): {scores}."),
        anchor="study-margins", rank=60, claims=("robustness_comparison", "local_stability_needs_exact_model"))


def _offset_finding(study) -> Finding | None:
    from qtoolkit.sim.outcomes import OFFSET_EQUILIBRIUM

    for c, controller in enumerate(study.controllers):
        if controller.name != "quotient":
            continue
        candidates = []
        for p, perturbation in enumerate(study.perturbations):
            if perturbation.kind != "scale":
                continue
            for l, level in enumerate(perturbation.levels):
                runs = study.level_runs(p, l)
                members = runs[study.outcomes[c].codes[runs] == OFFSET_EQUILIBRIUM]
                if len(members) == len(runs):
                    candidates.append((abs(level - 1.0), p, l, members))
        if candidates:
            _, p, l, members = min(candidates, key=lambda item: item[:3])
            outcomes = study.outcomes[c]
            offset = outcomes.deviations[members, :2].mean(axis=0)
            torque = float(np.mean(outcomes.final_torque[members]))
            perturbation = study.perturbations[p]
            return Finding(
                text=(f"The quotient law has no integral action: with {perturbation.name} × "
                      f"{perturbation.levels[l]:g} ({controller.long_label}) every run balances at an offset equilibrium "
                      f"(x1, x2) ≈ ({offset[0]:.3g}, {offset[1]:.3g}) rad, held by u ≈ {torque:.3g} N·m, instead of "
                      f"the upright — not a fall."),
                anchor="study-robustness-outcomes", rank=61)
    return None


def _slow_decay_finding(study) -> Finding | None:
    from qtoolkit.sim.outcomes import UPRIGHT

    for c, controller in enumerate(study.controllers):
        extension = study.outcomes[c].extension if study.outcomes else None
        if controller.name != "quotient" or extension is None or not len(extension.indices):
            continue
        best = None
        for p, perturbation in enumerate(study.perturbations):
            for l, level in enumerate(perturbation.levels):
                runs = study.level_runs(p, l)
                near = runs[study.outcomes[c].near_moving[runs]]
                if len(near) != len(runs):
                    continue
                positions = [extension.lookup(int(index)) for index in near]
                if any(position is None for position in positions):
                    continue
                if np.all(extension.outcomes.codes[positions] == UPRIGHT):
                    key = (perturbation.kind != "damping", p, l)  # damping first: the case
                    if best is None or key < best[0]:
                        best = (key, p, l, float(np.max(extension.time_to_upright[positions])))
        if best is not None:
            _, p, l, last = best
            perturbation = study.perturbations[p]
            level = perturbation.levels[l]
            what = (f"{perturbation.name} × {level:g}" if perturbation.kind == "scale"
                    else f"{perturbation.name} = {level:g} {perturbation.unit}")
            return Finding(
                text=(f"A slow decay, not a failure: with {what} every run of the {controller.long_label} is still "
                      f"approaching the upright at {study.settings.duration:g} s, and run over {extension.duration:g} s "
                      f"each reaches it, the last from t = {last:.3g} s."),
                anchor="study-robustness-outcomes", rank=62)
    return None


def build_robustness(context: ReportContext) -> SectionOutput:
    """Every perturbation at two levels with 2 repeats quick; at all levels with 8 repeats full."""
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import robustness_claims
    from qtoolkit.studies.batch.figures import robustness_figure
    from qtoolkit.studies.batch.outcomes import CLASS_LABELS, EXTENSION_FACTOR, EXTENSION_MAX_SHARE
    from qtoolkit.studies.batch.robustness import default_perturbations, run_robustness_study
    from qtoolkit.sim.outcomes import LINEAR_RADIUS

    study = context.cached("study:robustness", lambda: run_robustness_study(
        repeats=context.choose(full=8, quick=2), seed=context.seed, perturbations=default_perturbations(quick=context.quick)))
    longer = EXTENSION_FACTOR * study.settings.duration
    blocks: list = _opening("Robustness", "study-robustness", (
        "In the manner of the RealAIGym acrobot robustness benchmark: each controller is designed on the nominal "
        "Table I model and the plant is perturbed — each of m1, m2, l1, l2, lc1, lc2, I1, I2 scaled, unmodelled "
        "viscous damping, Gaussian measurement noise on positions and velocities, torque noise, a control delay "
        f"and a torque limit — with {study.repeats} seeded runs per level (seed {study.seed}) from the hanging "
        f"state. Criterion: {readable(study.settings.criterion())}. {_classes_text()} Runs still moving within "
        f"{LINEAR_RADIUS:g} of the upright at {study.settings.duration:g} s are run again over {longer:g} s (the "
        f"same runs continued; at most {100 * EXTENSION_MAX_SHARE:g} % of a controller's runs), so that a slow decay "
        f"is told from a failure to stabilise; the success rates stay those at {study.settings.duration:g} s."
    ))
    blocks += [
        _table(tables.robustness_compact_header(study), tables.robustness_compact_rows(study), font_size=6.5,
               widths=(1.5, 2.6, 2.1, 2.1, 2.1),
               caption="Success rate per perturbation level (each list in the order of the levels)."),
        _table(("controller", "score (mean success over levels that change the plant)"), tables.score_rows(study),
               widths=(1, 2)),
        Heading("Margins", level=2), Anchor("study-margins"),
        _table(tables.margin_header(study), tables.margin_rows(study), font_size=6.5, widths=(1.5, 2, 2, 2),
               caption="The levels around the nominal one at which every run meets the criterion (model parameters: "
                       "factors of the nominal value)."),
        Figure(robustness_figure(study), width=1.0, caption=(
            "Success rate against the perturbation level, one panel per perturbation, one line per controller.")),
        Heading("How the runs that miss the criterion end", level=2), Anchor("study-robustness-outcomes"),
    ]
    perturbed = []
    for c, controller in enumerate(study.controllers):
        mask = np.zeros(study.outcomes[c].size, bool)
        for p, perturbation in enumerate(study.perturbations):
            for l in range(len(perturbation.levels)):
                if study.changes[p][l]:
                    mask[study.level_runs(p, l)] = True
        perturbed.append((controller.long_label, study.outcomes[c], mask))
    rows = []
    for label, outcomes, mask in perturbed:
        counts = outcomes.counts(mask)
        cells = [str(value) for value in counts.values()]
        near = int(np.sum(outcomes.near_moving & mask))
        if near:
            cells[3] += f" ({near} near the upright)"
        rows.append((label, *cells))
    blocks.append(_table(("controller", *CLASS_LABELS), rows, widths=(2.2, 1, 1, 1, 1.6, 1),
                         caption="Runs of the perturbed levels per outcome class at the horizon."))
    notable = tables.notable_level_rows(study)
    if notable:
        blocks.append(_table(tables.NOTABLE_LEVEL_HEADER, notable, font_size=6.5, widths=(1.2, 0.7, 1.9, 0.8, 4.4),
                             caption=(f"The levels at which at least half of a controller's runs balance at an "
                                      f"offset equilibrium or are still moving near the upright at "
                                      f"{study.settings.duration:g} s, with what the runs over {longer:g} s show "
                                      f"(every level: qtoolkit robustness).")))
    return _output(blocks, robustness_claims(study), "study-robustness",
                   (_margin_finding(study), _offset_finding(study), _slow_decay_finding(study)))

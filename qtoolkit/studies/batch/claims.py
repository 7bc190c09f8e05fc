"""Verdicts on the paper's claims from the numbers of the batch studies.

Each function takes a finished study (:class:`~qtoolkit.studies.batch.doa.DoaStudy`,
:class:`~qtoolkit.studies.batch.tune.TuneStudy`,
:class:`~qtoolkit.studies.batch.robustness.RobustnessStudy`) and returns
:class:`qtoolkit.core.verdicts.ClaimCheck` s: the claim as the paper states it (or the toolkit's
reading of it, said so), the verdict the numbers give, and the numbers as the reason. The
studies compute; this module only judges. :data:`CLAIM_ORIGINS` says whose claim each is: the
paper's, or the toolkit's own check of something the paper does not claim.
"""

from __future__ import annotations

import numpy as np

from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.studies.batch.doa import CHAOTIC_CHANGE, SENSITIVITY_OFFSET, DoaMap, DoaStudy
from qtoolkit.studies.batch.robustness import RobustnessStudy
from qtoolkit.studies.batch.tables import level_text
from qtoolkit.studies.batch.tune import TuneStudy

__all__ = [
    "CLAIM_ORIGINS", "CORRELATION_MINIMUM_SETS", "GAIN_COMPARISON_SLACK", "STEP_HALVING_LIMIT", "claim_origin",
    "claim_records", "doa_claims", "fraction_text", "robustness_claims", "tune_claims"
]

#: The step is fine enough when halving it changes fewer than this fraction [-] of the verdicts
#: of the controllers whose verdicts are reproducible (not chaotic).
STEP_HALVING_LIMIT = 0.01
#: A sampled gain counts as "not larger than the paper's" up to this [-] (rounding of log-uniform
#: draws at the paper's value).
GAIN_COMPARISON_SLACK = 1e-12
#: The fewest feasible gain sets from which the rank correlation of peak velocity with the gains
#: (and so the velocity claim) is judged.
CORRELATION_MINIMUM_SETS = 3
#: Whose claim each verdict is: ``paper`` (stated in the paper, perhaps in the toolkit's reading,
#: which the statement says) or ``toolkit`` (the toolkit's own check; the paper claims nothing).
CLAIM_ORIGINS: dict[str, str] = {
    "doa_includes_hanging": "paper", "doa_swing_up_without_switching": "paper", "doa_step_justified": "toolkit",
    "doa_enlarged_by_gains": "paper", "smaller_gains_lower_velocities": "paper", "saturation_large_torques": "paper",
    "robustness_comparison": "toolkit", "local_stability_needs_exact_model": "paper",
}


def claim_origin(claim_id: str) -> str:
    """``paper`` or ``toolkit`` (:data:`CLAIM_ORIGINS`)."""
    return CLAIM_ORIGINS[claim_id]


def claim_records(claims: tuple[ClaimCheck, ...]) -> list[dict[str, str]]:
    """The claims as JSON-ready dictionaries, each with its ``origin``."""
    return [{**claim.as_dict(), "origin": claim_origin(claim.id)} for claim in claims]


def fraction_text(item: DoaMap) -> str:
    """A map's fraction with its grid and its step check, e.g. '93.7 % of a 60×60 grid (99.9 % of
    900 checked cells unchanged at h/2)'; a map with poor agreement says it is no domain of attraction."""
    text = f"{100 * item.fraction:.1f} % of a {item.grid_text}"
    halving = item.halving
    if halving is None:
        return text + " (step not checked)"
    check = f"{100 * halving.agreement:.1f} % of {halving.runs} checked cells unchanged at h/2"
    if halving.reliable:
        return f"{text} ({check})"
    return (f"{text} upright at the horizon, but only {check} — {halving.verdict}, not a domain of attraction "
            f"(poor agreement: more than {100 * CHAOTIC_CHANGE:g} % change)")


def doa_claims(study: DoaStudy) -> tuple[ClaimCheck, ...]:
    """Verdicts on the paper's domain-of-attraction statements, from the computed maps."""
    claims = []
    quotient = [(item, next(run for run in study.hanging if run.controller == item.controller))
                for item in study.maps if item.controller.name == "quotient"]
    if quotient:
        swung = [item for item, run in quotient if run.converged]
        treatments = "; ".join(
            f"{item.controller.angles}: the hanging state "
            + (f"swings up (time to upright {run.time_to_upright:.2f} s)" if run.converged else "does not swing up")
            for item, run in quotient
        )
        verdict = "holds" if len(swung) == len(quotient) else ("holds with qualification" if swung else "fails")
        claims.append(ClaimCheck(
            id="doa_includes_hanging",
            statement="the domain of attraction can be enlarged to include the lower equilibrium point, "
                      "allowing swing-up (abstract, Sec. V), for k = (10, 1, 1, 1)",
            verdict=verdict, reason=treatments,
        ))
        fractions = "; ".join(
            f"{item.controller.angles}: {fraction_text(item)} over {item.slice.describe()}"
            + (f", {len(item.equilibria)} spurious equilibria attract "
               f"{int(np.sum(item.ended_at >= 0))} runs" if item.equilibria else "")
            for item, _ in quotient
        )
        unwrapped = [item for item, _ in quotient if item.controller.angles == "unwrapped"]
        spurious = sum(len(item.equilibria) for item in unwrapped)
        claims.append(ClaimCheck(
            id="doa_swing_up_without_switching",
            statement="a single controller achieves both swing-up and balancing (Sec. V) — from the resting "
                      "states of the (x1, x2) box",
            verdict="holds with qualification" if any(item.fraction > 0 for item, _ in quotient) else "fails",
            reason=fractions + (f"; the unwrapped law has {spurious} stable closed-loop equilibria other than "
                                "the upright, which the paper does not mention" if spurious else ""),
        ))
    if study.halving:
        regular = [h for h in study.halving if h.reliable]
        chaotic = [h for h in study.halving if h.chaotic]
        coarse = [h for h in study.halving if not h.reliable and not h.chaotic]
        worst = max(regular, key=lambda h: h.changed_fraction) if regular else None
        parts = []
        if worst is not None:
            parts.append(f"largest change among reproducible controllers {100 * worst.changed_fraction:.2f} % "
                         f"({worst.changed} of {worst.sample_text()}, {worst.controller.long_label}, "
                         f"h = {worst.step:g} → {worst.step / 2:g} s)")
        for h in chaotic:
            parts.append(f"{h.controller.long_label}: {100 * h.changed_fraction:.1f} % change on halving and "
                         f"{h.changed_by_perturbation} of {h.runs} on moving x1(0) by {SENSITIVITY_OFFSET:g} rad "
                         f"at the same step — chaotic, no step makes its single-run verdicts reproducible; its "
                         f"fraction moves {100 * h.fraction_coarse:.1f} → {100 * h.fraction_fine:.1f} % on the "
                         f"checked cells")
        for h in coarse:
            parts.append(f"{h.controller.long_label}: {100 * h.changed_fraction:.1f} % change on halving, not "
                         f"explained by a {SENSITIVITY_OFFSET:g} rad perturbation — the step is too coarse")
        fine_enough = not coarse and (worst is None or worst.changed_fraction < STEP_HALVING_LIMIT)
        verdict = ("holds with qualification" if chaotic else "holds") if fine_enough else "fails"
        claims.append(ClaimCheck(
            id="doa_step_justified",
            statement="the fixed RK4 step is fine enough (toolkit check: halving it changes < 1 % of verdicts)",
            verdict=verdict, reason="; ".join(parts),
        ))
    return tuple(claims)


def _gains_text(gains) -> str:
    return "(" + ", ".join(f"{k:.3g}" for k in gains) + ")"


def tune_claims(study: TuneStudy) -> tuple[ClaimCheck, ...]:
    """Verdicts on Sec. V's gain claim, Sec. IV's observations 2 and 3, and the saturation finding."""
    from scipy.stats import spearmanr

    search, saturation = study.search, study.saturation
    claims = []
    paper = next(c for c in search.chosen if c.name == "paper")
    others = [c for c in search.chosen if c.name != "paper"]
    if others:
        widest = max(others, key=lambda c: c.doa_fraction)
        larger = widest.doa_fraction > paper.doa_fraction
        unchecked = [c.name for c in (paper, widest) if not c.doa_reliable]

        def checked(c) -> str:
            if c.doa_step_halving is None:
                return ""
            halving = c.doa_step_halving
            return (f" ({100 * halving['agreement']:.1f} % of {halving['runs']} checked cells unchanged at h/2"
                    + ("" if c.doa_reliable else f": {halving['verdict']}") + ")")

        claims.append(ClaimCheck(
            id="doa_enlarged_by_gains",
            statement="the domain of attraction can be enlarged by appropriate choice of these gains (Sec. V); "
                      "toolkit reading: some gain set swings up from more of the (x1, x2) box at rest than "
                      "k = (10, 1, 1, 1)",
            verdict=("holds with qualification" if unchecked else "holds") if larger else "fails",
            reason=f"{search.angles} treatment, {search.doa_grid}×{search.doa_grid} grid: k = (10, 1, 1, 1) swings up "
                   f"{100 * paper.doa_fraction:.1f} %{checked(paper)}; the best of the {len(others)} other chosen "
                   f"sets, '{widest.name}' k = {_gains_text(widest.gains)}, {100 * widest.doa_fraction:.1f} %"
                   f"{checked(widest)}"
                   + ("" if larger else f" — no tested set enlarges it ({int(search.feasible.sum())} feasible of "
                      f"{len(search.gains)} sampled; a search result, not a proof)")
                   + (f"; the map of {' and '.join(unchecked)} is not reproducible at h/2" if unchecked else ""),
        ))
    feasible = search.feasible
    if np.isfinite(paper.peak_velocity) and feasible.sum() >= CORRELATION_MINIMUM_SETS:
        paper_gains = np.asarray(GAINS_AS_PRINTED)
        smaller = feasible & np.all(search.gains <= paper_gains + GAIN_COMPARISON_SLACK, axis=1)
        smaller[0] = False
        best_any = np.flatnonzero(feasible)[np.nanargmin(search.peak_velocity[feasible])]
        correlations = [spearmanr(search.gains[feasible, i], search.peak_velocity[feasible]).statistic for i in range(4)]
        trend = ", ".join(f"k{i + 1} {value:+.2f}" for i, value in enumerate(correlations))
        parts = [f"k = (10, 1, 1, 1) peaks at {paper.peak_velocity:.3g} rad/s; the lowest peak among "
                 f"{int(feasible.sum())} feasible sets is {search.peak_velocity[best_any]:.3g} rad/s at k = "
                 f"{_gains_text(search.gains[best_any])}; rank correlation of the peak velocity with the gains: {trend}"]
        if smaller.any():
            best_small = np.flatnonzero(smaller)[np.nanargmin(search.peak_velocity[smaller])]
            parts.append(f"with every gain ≤ the paper's ({int(smaller.sum())} sets) the lowest peak is "
                         f"{search.peak_velocity[best_small]:.3g} rad/s")
            uniformly_smaller_helps = search.peak_velocity[best_small] < paper.peak_velocity
        else:
            parts.append("no feasible set has every gain ≤ the paper's")
            uniformly_smaller_helps = False
        lower_with_some_smaller = (search.peak_velocity[best_any] < paper.peak_velocity
                                   and np.any(search.gains[best_any] < paper_gains))
        verdict = "holds" if uniformly_smaller_helps else ("holds with qualification" if lower_with_some_smaller
                                                           else "fails")
        claims.append(ClaimCheck(
            id="smaller_gains_lower_velocities",
            statement="the angular velocities x3, x4 reach very large values, which calls for smaller controller "
                      "gains (Sec. IV, observation 2)",
            verdict=verdict, reason="; ".join(parts),
        ))
    smallest = saturation.smallest_limit()
    parts = []
    for c, controller in enumerate(saturation.controllers):
        parts.append(f"{controller.long_label}: " + ", ".join(f"{name} → {level_text(value)}" for (name, _), value
                                                              in zip(saturation.initial_states, smallest[c])))
    claims.append(ClaimCheck(
        id="saturation_large_torques",
        statement="sharp changes in angular velocities require large torques (Sec. IV, observation 3); input "
                  "saturation is left for future work (Sec. V)",
        verdict="holds with qualification",
        reason=(f"unsaturated, k = (10, 1, 1, 1) peaks at {paper.peak_torque:.3g} N·m from hanging, yet clipped "
                "the swing-up still succeeds; smallest torque limit from which every larger limit succeeds: "
                if np.isfinite(paper.peak_torque) else "smallest sufficient torque limits: ") + "; ".join(parts),
    ))
    return tuple(claims)


def _perturbed_endings(study: RobustnessStudy) -> str:
    """Per controller, how its runs of the perturbed levels that are not upright end (and what the longer runs show)."""
    from qtoolkit.sim.outcomes import UPRIGHT
    from qtoolkit.studies.batch.tables import class_counts_text

    if not study.outcomes:
        return ""
    parts = []
    for c, controller in enumerate(study.controllers):
        outcomes = study.outcomes[c]
        mask = np.zeros(outcomes.size, bool)
        for p, perturbation in enumerate(study.perturbations):
            for l in range(len(perturbation.levels)):
                if study.changes[p][l]:
                    mask[study.level_runs(p, l)] = True
        failed = mask & (outcomes.codes != UPRIGHT)
        if not failed.any():
            continue
        text = f"{controller.long_label}: {class_counts_text(outcomes.counts(failed))}"
        extension = outcomes.extension
        if extension is not None and len(extension.indices):
            rerun = np.isin(extension.indices, np.flatnonzero(failed))
            upright = int(np.sum(extension.outcomes.codes[rerun] == UPRIGHT))
            text += (f" ({int(rerun.sum())} still moving near the upright run over {extension.duration:g} s: "
                     f"{upright} reach it)")
        parts.append(text)
    return "; ".join(parts)


def robustness_claims(study: RobustnessStudy) -> tuple[ClaimCheck, ...]:
    """The toolkit's robustness findings (the paper makes no robustness claim, but Sec. V states that
    local stability holds for every positive gain set — on the nominal model)."""
    scores = study.score()
    labels = [controller.long_label for controller in study.controllers]
    leaders = [label for label, score in zip(labels, scores) if score == np.max(scores)]
    parts = [f"{label}: score {score:.3f}" for label, score in zip(labels, scores)]
    endings = _perturbed_endings(study)
    claims = [ClaimCheck(
        id="robustness_comparison",
        statement="toolkit finding (no claim in the paper): success of each controller, designed on the nominal "
                  "Table I model, under plant perturbations, noise, delay and a torque limit",
        verdict="holds with qualification",
        reason="; ".join(parts) + f" (mean success over the levels that change the closed loop — l2 does not enter "
               f"the dynamics —, {study.repeats} runs per level); most "
               f"robust: {' and '.join(leaders)}" + (" (tied)" if len(leaders) > 1 else "")
               + (f"; the perturbed runs that miss the criterion: {endings}" if endings else ""),
    )]
    unstable = []
    for perturbation, largest in zip(study.perturbations, study.upright_largest_real_part):
        # NaN (not a model scale) compares false: only the scaled plants can be found unstable.
        bad = [level for level, value in zip(perturbation.levels, largest) if value > 0]
        if bad:
            closest = min(bad, key=lambda level: abs(level - 1.0))
            unstable.append(f"{perturbation.name} × {closest:g} (max Re λ = "
                            f"{largest[perturbation.levels.index(closest)]:+.3g})")
    if unstable:
        claims.append(ClaimCheck(
            id="local_stability_needs_exact_model",
            statement="locally stabilizing behaviour is guaranteed for all positive controller gains (Sec. V) — "
                      "on the design model; toolkit check: with the plant perturbed",
            verdict="holds with qualification",
            reason="k = (10, 1, 1, 1): the upright of the closed loop linearised with the nominal law on a perturbed "
                   "plant becomes unstable for the smallest tested errors " + ", ".join(unstable)
                   + "; the law cancels the gravity constants c4, c5 exactly",
        ))
    return tuple(claims)

"""The batch studies' results as rows of text, for the command line and the report.

Every function takes a finished study (or one of its parts) and returns table rows (tuples of
strings) to go under the matching ``*_HEADER``; :func:`~qtoolkit.core.text_table.format_table` (re-exported) lays rows out as plain text.
The studies themselves only compute (:mod:`~qtoolkit.studies.batch.doa`,
:mod:`~qtoolkit.studies.batch.tune`, :mod:`~qtoolkit.studies.batch.robustness`).
"""

from __future__ import annotations

import numpy as np

from qtoolkit.core.text_table import format_table
from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.sim.outcomes import NO_EQUILIBRIUM, OFFSET_EQUILIBRIUM
from qtoolkit.studies.batch.doa import DoaMap, DoaStudy, StepHalving
from qtoolkit.studies.batch.outcomes import CLASS_LABELS, BatchOutcomes
from qtoolkit.studies.batch.robustness import RobustnessStudy
from qtoolkit.studies.batch.tune import GainSearch, SaturationStudy

__all__ = [
    "CHOSEN_HEADER", "CLAIM_HEADER", "CLASS_SHORT", "DOA_SUMMARY_HEADER", "EQUILIBRIUM_HEADER", "HALVING_HEADER",
    "MAP_EQUILIBRIUM_HEADER", "MARGIN_HEADER_FIRST", "NOTABLE_LEVEL_HEADER", "OUTCOME_HEADER", "PARETO_HEADER",
    "QUANTITY_HEADER", "ROBUSTNESS_OUTCOME_HEADER", "SATURATION_COMPACT_HEADER", "SCORE_HEADER", "chosen_rows",
    "claim_rows", "class_counts_text", "doa_summary_rows", "eigenvalue_text", "equilibrium_rows", "format_table",
    "gain_search_rows", "halving_rows", "level_text", "map_equilibrium_rows", "map_rows", "margin_header", "margin_rows",
    "notable_level_rows", "outcome_rows", "pareto_rows", "robustness_compact_header", "robustness_compact_rows",
    "robustness_header", "robustness_outcome_rows", "robustness_rows", "saturation_compact_rows",
    "saturation_header", "saturation_rows", "score_rows"
]

#: One word per outcome class, by code (for cells that hold many verdicts).
CLASS_SHORT: tuple[str, ...] = ("up", "offset", "spurious", "moving", "diverged")

QUANTITY_HEADER = ("quantity", "value")
CLAIM_HEADER = ("claim", "verdict", "reason")


def claim_rows(claims: tuple[ClaimCheck, ...]) -> list[tuple[str, ...]]:
    """One row per claim: id, verdict, reason (under :data:`CLAIM_HEADER`)."""
    return [(claim.id, claim.verdict, claim.reason) for claim in claims]


def level_text(level: float) -> str:
    """A perturbation level or a torque limit; ``none`` when infinite (no limit) or NaN (no sufficient limit)."""
    return "none" if not np.isfinite(level) else f"{level:g}"


def _gains_text(gains) -> str:
    return ", ".join(f"{k:.3g}" for k in gains)


def class_counts_text(counts: dict[str, int], labels: tuple[str, ...] = CLASS_LABELS) -> str:
    """The non-zero counts per class, e.g. '3372 upright, 228 spurious equilibrium' (``labels``: the
    classes' names, by code)."""
    return ", ".join(f"{count} {label}" for (name, count), label in zip(counts.items(), labels) if count) or "none"


def _percent(value: float) -> str:
    return f"{100 * value:.1f} %"


def _check_text(halving: StepHalving | None) -> str:
    if halving is None:
        return "not checked"
    return f"{_percent(halving.agreement)} of {halving.runs}"


def _domain_text(item: DoaMap) -> str:
    if item.halving is None:
        return "step not checked"
    return _percent(item.fraction) if item.halving.reliable else f"none: {item.halving.verdict}"


# -- domain of attraction ---------------------------------------------------------------------------


def map_rows(item: DoaMap) -> list[tuple[str, str]]:
    """(quantity, value) rows of one map (under :data:`QUANTITY_HEADER`)."""
    counts = item.result.counts()
    rows = [
        ("controller", item.controller.long_label),
        ("slice", item.slice.describe()),
        ("runs", f"{item.result.size} ({item.grid_text})"),
        ("fraction that swings up", f"{item.fraction:.4f} of the {item.grid_text}"),
    ]
    if item.halving is not None:
        halving = item.halving
        rows.append(("step check", f"at h/2 = {halving.step / 2:g} s, {_percent(halving.agreement)} of "
                                   f"{halving.sample_text()} keep their verdict: {halving.verdict}"
                     + (f" (x1(0) + 1e-9 rad changes {halving.changed_by_perturbation})"
                        if halving.changed_by_perturbation is not None else "")))
    rows += [
        ("domain of attraction", _domain_text(item)),
        ("outcome classes", class_counts_text(item.outcomes.counts())),
        ("not converged / diverged / non-finite",
         f"{counts['not_converged']} / {counts['diverged']} / {counts['non_finite']}"),
        ("failed runs ending at a spurious equilibrium", f"{int(np.sum(item.ended_at >= 0))}"),
        ("spurious equilibria found", f"{len(item.equilibria)}"),
    ]
    moving = item.outcomes.near_moving
    if moving.any():
        rows.append(("still moving near the upright", f"{int(moving.sum())}, of which "
                                                      f"{int(item.outcomes.approaching.sum())} approaching it "
                                                      f"(linearised at the upright)"))
    rows += [("criterion", item.criterion), ("wall time", f"{item.wall_seconds:.1f} s ({item.where})")]
    return rows


MAP_EQUILIBRIUM_HEADER = ("", "state x (paper, unwrapped)", "holding torque [N·m]", "classification", "runs")


def map_equilibrium_rows(item: DoaMap) -> list[tuple[str, ...]]:
    """One row per spurious equilibrium of one map (under :data:`MAP_EQUILIBRIUM_HEADER`)."""
    return [(f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state), f"{equilibrium.torque:.4g}",
             equilibrium.classification, str(equilibrium.runs))
            for number, equilibrium in enumerate(item.equilibria, start=1)]


DOA_SUMMARY_HEADER = ("controller", "grid", "upright at the horizon", "unchanged at h/2 (of cells checked)",
                      "domain of attraction", "spurious equilibria", "wall time")


def doa_summary_rows(study: DoaStudy, *, wall_time: bool = True) -> list[tuple[str, ...]]:
    """One row per map: controller, grid, fraction, step check, the fraction as a domain of
    attraction (none when the check is poor), spurious equilibria (and wall time)."""
    return [(item.controller.long_label, item.grid_text, _percent(item.fraction), _check_text(item.halving),
             _domain_text(item), f"{len(item.equilibria)}", *((f"{item.wall_seconds:.1f} s",) if wall_time else ()))
            for item in study.maps]


OUTCOME_HEADER = ("controller", *CLASS_LABELS)


def outcome_rows(labelled: list[tuple[str, BatchOutcomes]]) -> list[tuple[str, ...]]:
    """One row per (label, outcomes): the runs per class; moving runs with how many approach the upright."""
    rows = []
    for label, outcomes in labelled:
        counts = list(outcomes.counts().values())
        cells = [str(count) for count in counts]
        near, approaching = int(outcomes.near_moving.sum()), int(outcomes.approaching.sum())
        if near:
            cells[NO_EQUILIBRIUM] += f" ({near} near the upright, {approaching} approaching)"
        rows.append((label, *cells))
    return rows


EQUILIBRIUM_HEADER = ("controller", "equilibrium", "state x (unwrapped)", "(x1, x2) wrapped", "holding torque [N·m]",
                      "classification", "eigenvalues", "runs ending there")


def _number(value: float) -> str:
    return f"{value:.3g}".replace("-", "−")


def eigenvalue_text(eigenvalues) -> str:
    """Eigenvalues as a reader writes them: conjugate pairs as 'a ± bi', real ones alone, '−' for minus."""
    remaining = sorted((complex(value) for value in eigenvalues), key=lambda value: (value.real, -value.imag))
    parts = []
    while remaining:
        value = remaining.pop(0)
        if value.imag != 0:
            partner = min(range(len(remaining)), key=lambda i: abs(remaining[i] - value.conjugate()), default=None)
            if partner is not None and abs(remaining[partner] - value.conjugate()) <= 1e-9 * max(1.0, abs(value)):
                remaining.pop(partner)
                parts.append(f"{_number(value.real)} ± {_number(abs(value.imag))}i")
                continue
            parts.append(f"{_number(value.real)} {'+' if value.imag > 0 else '−'} {_number(abs(value.imag))}i")
        else:
            parts.append(_number(value.real))
    return ", ".join(parts)


def equilibrium_rows(study: DoaStudy) -> list[tuple[str, ...]]:
    """One row per spurious equilibrium of every map."""
    rows = []
    for item in study.maps:
        for number, equilibrium in enumerate(item.equilibria, start=1):
            eigen = eigenvalue_text(equilibrium.eigenvalues)
            rows.append((
                item.controller.long_label, f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state),
                ", ".join(f"{value:.4f}" for value in equilibrium.state_wrapped[:2]), f"{equilibrium.torque:.4g}",
                equilibrium.classification, eigen, f"{equilibrium.runs}",
            ))
    return rows


# The perturbation is doa.SENSITIVITY_OFFSET, written as the report writes it.
HALVING_HEADER = ("controller", "step", "cells checked", "verdicts changed", "agreement", "fraction at h / h/2",
                  "changed by x1(0) + 1e-9", "verdict")


def halving_rows(study: DoaStudy) -> list[tuple[str, ...]]:
    """One row per map's step check."""
    return [
        (h.controller.long_label, f"{h.step:g} → {h.step / 2:g} s", f"{h.runs} of {h.grid[0] * h.grid[1]}", f"{h.changed}",
         _percent(h.agreement), f"{h.fraction_coarse:.4f} / {h.fraction_fine:.4f}",
         "not needed" if h.changed_by_perturbation is None else f"{h.changed_by_perturbation}", h.verdict)
        for h in study.halving
    ]


# -- gains and torque limits ------------------------------------------------------------------------


def gain_search_rows(search: GainSearch) -> list[tuple[str, str]]:
    """(quantity, value) rows of the search (under :data:`QUANTITY_HEADER`)."""
    return [
        ("gain sets sampled", f"{len(search.gains)} (seed {search.seed}; k_i log-uniform over "
                              + ", ".join(f"[{a:g}, {b:g}]" for a, b in search.ranges) + ")"),
        ("linearised-stable", f"{int(search.stable.sum())}"),
        ("stable and swing up from (π, 0, 0, 0)", f"{int(search.feasible.sum())}"),
        ("on the Pareto front", f"{int(search.pareto.sum())}"),
        ("stable sets from (π, 0, 0, 0), per class", class_counts_text(search.outcome_counts())
         if search.outcomes is not None else "none simulated"),
        ("treatment", search.angles),
        ("criterion", search.criterion),
    ]


PARETO_HEADER = ("k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]", "note")


def pareto_rows(search: GainSearch) -> list[tuple[str, ...]]:
    """The front, sorted by peak torque: gains, the three objectives, and "paper" on the paper's gains
    when they are on it."""
    indices = np.flatnonzero(search.pareto)
    indices = indices[np.argsort(search.peak_torque[indices])]
    return [
        (_gains_text(search.gains[i]), f"{search.peak_torque[i]:.4g}", f"{search.peak_velocity[i]:.4g}",
         f"{search.time_to_upright[i]:.3f}", "paper" if i == 0 else "")
        for i in indices
    ]


CHOSEN_HEADER = ("set", "k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]",
                 "DoA fraction (grid)", "unchanged at h/2", "why")


def chosen_rows(search: GainSearch) -> list[tuple[str, ...]]:
    """One row per chosen gain set: its figures, its DoA fraction with its grid and step check."""
    rows = []
    for c in search.chosen:
        halving = c.doa_step_halving
        check = ("not checked" if halving is None else f"{_percent(halving['agreement'])} of {halving['runs']}"
                 + ("" if c.doa_reliable else f" ({halving['verdict']})"))
        rows.append((c.name, _gains_text(c.gains), f"{c.peak_torque:.4g}", f"{c.peak_velocity:.4g}",
                     f"{c.time_to_upright:.3f}", f"{_percent(c.doa_fraction)} ({c.doa_grid[0]}×{c.doa_grid[1]})",
                     check, c.reason))
    return rows


def saturation_header(saturation: SaturationStudy) -> tuple[str, ...]:
    return ("controller", "initial state", *(level_text(limit) for limit in saturation.limits), "smallest sufficient")


def _saturation_cell(saturation: SaturationStudy, c: int, s: int, l: int) -> str:
    if saturation.outcome_codes is None:
        return "yes" if saturation.success[c, s, l] else "no"
    return CLASS_SHORT[int(saturation.outcome_codes[c, s, l])]


def saturation_rows(saturation: SaturationStudy) -> list[tuple[str, ...]]:
    """One row per (controller, initial state): the class per limit (``up`` swings up; see
    :data:`CLASS_SHORT`), then the smallest sufficient limit."""
    smallest = saturation.smallest_limit()
    return [(controller.long_label, name, *(_saturation_cell(saturation, c, s, l) for l in range(len(saturation.limits))),
             level_text(smallest[c, s]))
            for c, controller in enumerate(saturation.controllers)
            for s, (name, _) in enumerate(saturation.initial_states)]


SATURATION_COMPACT_HEADER = ("controller", "initial state", "torque limits [N·m] that swing up", "smallest sufficient",
                             "the other limits end")


def saturation_compact_rows(saturation: SaturationStudy) -> list[tuple[str, ...]]:
    """One row per (controller, state) with the limits that succeed listed, and how the others end (for narrow pages)."""
    smallest = saturation.smallest_limit()
    order = np.argsort(saturation.limits)
    rows = []
    for c, controller in enumerate(saturation.controllers):
        for s, (name, _) in enumerate(saturation.initial_states):
            good = [level_text(saturation.limits[l]) for l in order if saturation.success[c, s, l]]
            failures: dict[str, list[str]] = {}
            for l in order:
                if not saturation.success[c, s, l]:
                    failures.setdefault(_saturation_cell(saturation, c, s, l), []).append(level_text(saturation.limits[l]))
            rows.append((controller.long_label, name, ", ".join(good) if good else "none", level_text(smallest[c, s]),
                         "; ".join(f"{word}: {', '.join(limits)}" for word, limits in failures.items()) or "–"))
    return rows


# -- robustness -------------------------------------------------------------------------------------


def robustness_header(study: RobustnessStudy) -> tuple[str, ...]:
    return ("perturbation", "level", *(controller.long_label for controller in study.controllers))


def robustness_rows(study: RobustnessStudy) -> list[tuple[str, ...]]:
    """One row per (perturbation, level): the success rate of each controller."""
    rows = []
    for p, perturbation in enumerate(study.perturbations):
        for l, level in enumerate(perturbation.levels):
            text = level_text(level)
            if study.changes and not study.changes[p][l] and level != perturbation.nominal:
                text += " (plant unchanged)"
            rows.append((perturbation.label(), text,
                         *(f"{study.success_rate[c][p][l]:.2f}" for c in range(len(study.controllers)))))
    return rows


def robustness_compact_header(study: RobustnessStudy) -> tuple[str, ...]:
    return ("perturbation", "levels", *(f"success: {controller.long_label}" for controller in study.controllers))


def robustness_compact_rows(study: RobustnessStudy) -> list[tuple[str, ...]]:
    """One row per perturbation: its levels, and each controller's success rates in the same order."""
    rows = []
    for p, perturbation in enumerate(study.perturbations):
        levels = " ".join(level_text(level) for level in perturbation.levels)
        if study.changes and not np.any(study.changes[p]):
            levels += " (plant unchanged)"
        rates = [" ".join(f"{rate:.2f}" for rate in study.success_rate[c][p]) for c in range(len(study.controllers))]
        rows.append((perturbation.label(), levels, *rates))
    return rows


SCORE_HEADER = ("controller", "score")


def score_rows(study: RobustnessStudy) -> list[tuple[str, str]]:
    """One row per controller: its robustness score."""
    return [(controller.long_label, f"{score:.3f}") for controller, score in zip(study.controllers, study.score())]


ROBUSTNESS_OUTCOME_HEADER = ("perturbation", "level", "controller", "success", "how the runs that are not upright end")


def robustness_outcome_rows(study: RobustnessStudy) -> list[tuple[str, ...]]:
    """One row per (perturbation, level, controller) with a run that is not upright at the horizon:
    its success rate and how the other runs end (:meth:`RobustnessStudy.level_note`)."""
    rows = []
    for p, perturbation in enumerate(study.perturbations):
        for l, level in enumerate(perturbation.levels):
            for c, controller in enumerate(study.controllers):
                note = study.level_note(c, p, l)
                if note:
                    rows.append((perturbation.label(), level_text(level), controller.long_label,
                                 f"{study.success_rate[c][p][l]:.2f}", note))
    return rows


NOTABLE_LEVEL_HEADER = ("perturbation", "level", "controller", "success at the horizon", "what the runs do")


def notable_level_rows(study: RobustnessStudy, *, share: float = 0.5) -> list[tuple[str, ...]]:
    """The levels where at least ``share`` of a controller's runs miss the criterion without failing
    to stabilise: they balance at an offset equilibrium, or are still moving near the upright (with
    what the longer runs show). (A chaotic swing-up that happens to pass near the upright at the
    horizon in one run of a level is not such a level; :func:`robustness_outcome_rows` lists every level.)"""
    rows = []
    for p, perturbation in enumerate(study.perturbations):
        for l, level in enumerate(perturbation.levels):
            for c, controller in enumerate(study.controllers):
                outcomes, runs = study.outcomes[c], study.level_runs(p, l)
                notable = (outcomes.codes[runs] == OFFSET_EQUILIBRIUM) | outcomes.near_moving[runs]
                if np.mean(notable) >= share:
                    rows.append((perturbation.label(), level_text(level), controller.long_label,
                                 f"{study.success_rate[c][p][l]:.2f}", study.level_note(c, p, l)))
    return rows


MARGIN_HEADER_FIRST = "perturbation"


def margin_header(study: RobustnessStudy) -> tuple[str, ...]:
    return (MARGIN_HEADER_FIRST, *(controller.long_label for controller in study.controllers))


def margin_rows(study: RobustnessStudy) -> list[tuple[str, ...]]:
    """One row per perturbation that changes the plant: each controller's margin (the levels
    around the nominal one at which every run meets the criterion), or why there is none."""
    margins = [study.margins(c) for c in range(len(study.controllers))]
    rows = []
    for p, perturbation in enumerate(study.perturbations):
        if study.changes and not np.any(study.changes[p]):
            continue
        cells = []
        for c in range(len(study.controllers)):
            margin = margins[c][p]
            if margin is None:
                cells.append("none (the nominal level fails)")
            elif margin[0] == margin[1]:
                cells.append(f"the nominal level only ({level_text(margin[0])})")
            else:
                cells.append(f"{level_text(margin[0])} … {level_text(margin[1])}")
        rows.append((perturbation.label(), *cells))
    return rows

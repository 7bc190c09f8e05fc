"""The batch studies' results as rows of text, for the command line and the report.

Every function takes a finished study (or one of its parts) and returns table rows (tuples of
strings) to go under the matching ``*_HEADER``; :func:`format_table` lays rows out as plain text.
The studies themselves only compute (:mod:`~qtoolkit.studies.batch.doa`,
:mod:`~qtoolkit.studies.batch.tune`, :mod:`~qtoolkit.studies.batch.robustness`).
"""

from __future__ import annotations

import numpy as np

from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.studies.batch.doa import DoaMap, DoaStudy
from qtoolkit.studies.batch.robustness import RobustnessStudy
from qtoolkit.studies.batch.tune import GainSearch, SaturationStudy

__all__ = [
    "CHOSEN_HEADER", "CLAIM_HEADER", "DOA_SUMMARY_HEADER", "EQUILIBRIUM_HEADER", "HALVING_HEADER",
    "MAP_EQUILIBRIUM_HEADER", "PARETO_HEADER", "QUANTITY_HEADER", "SATURATION_COMPACT_HEADER", "SCORE_HEADER",
    "chosen_rows", "claim_rows", "doa_summary_rows", "equilibrium_rows", "format_table", "gain_search_rows",
    "halving_rows", "level_text", "map_equilibrium_rows", "map_rows", "pareto_rows",
    "robustness_compact_header", "robustness_compact_rows", "robustness_header", "robustness_rows",
    "saturation_compact_rows", "saturation_header", "saturation_rows", "score_rows"
]

QUANTITY_HEADER = ("quantity", "value")
CLAIM_HEADER = ("claim", "verdict", "reason")


def format_table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    """A plain-text table with aligned columns."""
    table = [tuple(str(cell) for cell in header), *[tuple(str(cell) for cell in row) for row in rows]]
    widths = [max(len(row[column]) for row in table) for column in range(len(header))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in table]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def claim_rows(claims: tuple[ClaimCheck, ...]) -> list[tuple[str, ...]]:
    """One row per claim: id, verdict, reason (under :data:`CLAIM_HEADER`)."""
    return [(claim.id, claim.verdict, claim.reason) for claim in claims]


def level_text(level: float) -> str:
    """A perturbation level or a torque limit; ``none`` when infinite (no limit) or NaN (no sufficient limit)."""
    return "none" if not np.isfinite(level) else f"{level:g}"


def _gains_text(gains) -> str:
    return ", ".join(f"{k:.3g}" for k in gains)


# -- domain of attraction ---------------------------------------------------------------------------


def map_rows(item: DoaMap) -> list[tuple[str, str]]:
    """(quantity, value) rows of one map (under :data:`QUANTITY_HEADER`)."""
    counts = item.result.counts()
    return [
        ("controller", item.controller.long_label),
        ("slice", item.slice.describe()),
        ("runs", f"{item.result.size}"),
        ("fraction that swings up", f"{item.fraction:.4f}"),
        ("not converged / diverged / non-finite",
         f"{counts['not_converged']} / {counts['diverged']} / {counts['non_finite']}"),
        ("failed runs ending at a spurious equilibrium", f"{int(np.sum(item.ended_at >= 0))}"),
        ("spurious equilibria found", f"{len(item.equilibria)}"),
        ("criterion", item.criterion),
        ("wall time", f"{item.wall_seconds:.1f} s ({item.where})"),
    ]


MAP_EQUILIBRIUM_HEADER = ("", "x* (paper, unwrapped)", "u* [N·m]", "classification", "runs")


def map_equilibrium_rows(item: DoaMap) -> list[tuple[str, ...]]:
    """One row per spurious equilibrium of one map (under :data:`MAP_EQUILIBRIUM_HEADER`)."""
    return [(f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state), f"{equilibrium.torque:.4g}",
             equilibrium.classification, str(equilibrium.runs))
            for number, equilibrium in enumerate(item.equilibria, start=1)]


DOA_SUMMARY_HEADER = ("controller", "slice", "fraction that swings up", "failed runs", "spurious equilibria",
                      "wall time")


def doa_summary_rows(study: DoaStudy, *, wall_time: bool = True) -> list[tuple[str, ...]]:
    """One row per map: controller, fraction, failures, spurious equilibria (and wall time)."""
    return [(item.controller.long_label, item.slice.describe(), f"{item.fraction:.4f}", f"{item.failed_runs}",
             f"{len(item.equilibria)}", *((f"{item.wall_seconds:.1f} s",) if wall_time else ())) for item in study.maps]


EQUILIBRIUM_HEADER = ("controller", "equilibrium", "x* (unwrapped)", "(x1, x2) wrapped", "u* [N·m]",
                      "classification", "eigenvalues", "runs ending there")


def equilibrium_rows(study: DoaStudy) -> list[tuple[str, ...]]:
    """One row per spurious equilibrium of every map."""
    rows = []
    for item in study.maps:
        for number, equilibrium in enumerate(item.equilibria, start=1):
            eigen = ", ".join(f"{value.real:.3g}{value.imag:+.3g}j" for value in equilibrium.eigenvalues)
            rows.append((
                item.controller.long_label, f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state),
                ", ".join(f"{value:.4f}" for value in equilibrium.state_wrapped[:2]), f"{equilibrium.torque:.4g}",
                equilibrium.classification, eigen, f"{equilibrium.runs}",
            ))
    return rows


# The perturbation is doa.SENSITIVITY_OFFSET, written as the report writes it.
HALVING_HEADER = ("controller", "step", "runs", "verdicts changed", "changed fraction", "fraction at h / h/2",
                  "changed by x1(0) + 1e-9", "chaotic")


def halving_rows(study: DoaStudy) -> list[tuple[str, ...]]:
    """One row per step-halving check."""
    return [
        (h.controller.long_label, f"{h.step:g} → {h.step / 2:g} s", f"{h.runs}", f"{h.changed}",
         f"{100 * h.changed_fraction:.2f} %", f"{h.fraction_coarse:.4f} / {h.fraction_fine:.4f}",
         f"{h.changed_by_perturbation}", "yes" if h.chaotic else "no")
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
        ("treatment", search.angles),
        ("criterion", search.criterion),
    ]


PARETO_HEADER = ("k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]", "")


def pareto_rows(search: GainSearch) -> list[tuple[str, ...]]:
    """The front, sorted by peak torque: gains and the three objectives."""
    indices = np.flatnonzero(search.pareto)
    indices = indices[np.argsort(search.peak_torque[indices])]
    return [
        (_gains_text(search.gains[i]), f"{search.peak_torque[i]:.4g}", f"{search.peak_velocity[i]:.4g}",
         f"{search.time_to_upright[i]:.3f}", "paper" if i == 0 else "")
        for i in indices
    ]


CHOSEN_HEADER = ("set", "k1, k2, k3, k4", "peak |u| [N·m]", "peak velocity [rad/s]", "time to upright [s]",
                 "DoA fraction", "why")


def chosen_rows(search: GainSearch) -> list[tuple[str, ...]]:
    """One row per chosen gain set."""
    return [
        (c.name, _gains_text(c.gains), f"{c.peak_torque:.4g}", f"{c.peak_velocity:.4g}", f"{c.time_to_upright:.3f}",
         f"{c.doa_fraction:.4f}", c.reason)
        for c in search.chosen
    ]


def saturation_header(saturation: SaturationStudy) -> tuple[str, ...]:
    return ("controller", "initial state", *(level_text(limit) for limit in saturation.limits), "smallest sufficient")


def saturation_rows(saturation: SaturationStudy) -> list[tuple[str, ...]]:
    """One row per (controller, initial state): yes/no per limit, then the smallest sufficient limit."""
    smallest = saturation.smallest_limit()
    return [(controller.long_label, name, *("yes" if value else "no" for value in saturation.success[c, s]),
             level_text(smallest[c, s]))
            for c, controller in enumerate(saturation.controllers)
            for s, (name, _) in enumerate(saturation.initial_states)]


SATURATION_COMPACT_HEADER = ("controller", "initial state", "torque limits [N·m] that swing up", "smallest sufficient")


def saturation_compact_rows(saturation: SaturationStudy) -> list[tuple[str, ...]]:
    """One row per (controller, state) with the limits that succeed listed (for narrow pages)."""
    smallest = saturation.smallest_limit()
    order = np.argsort(saturation.limits)
    rows = []
    for c, controller in enumerate(saturation.controllers):
        for s, (name, _) in enumerate(saturation.initial_states):
            good = [level_text(limit) for limit, ok in zip(saturation.limits[order], saturation.success[c, s, order])
                    if ok]
            rows.append((controller.long_label, name, ", ".join(good) if good else "none", level_text(smallest[c, s])))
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

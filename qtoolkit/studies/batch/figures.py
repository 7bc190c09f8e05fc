"""The batch studies' figures (matplotlib ``Figure`` objects, drawn from finished studies).

Nothing here computes: each function draws data of :mod:`~qtoolkit.studies.batch.doa`,
:mod:`~qtoolkit.studies.batch.derivation_doa`,
:mod:`~qtoolkit.studies.batch.tune` or :mod:`~qtoolkit.studies.batch.robustness`. The figures
are made without pyplot (no global state), for files (``--out``) and for the report.
"""

from __future__ import annotations

import numpy as np

from qtoolkit.studies.batch.derivation_doa import DerivationDoa
from qtoolkit.studies.batch.doa import DoaMap, DoaStudy
from qtoolkit.studies.batch.robustness import RobustnessStudy
from qtoolkit.studies.batch.tune import GainSearch, SaturationStudy, TuneStudy

__all__ = [
    "OBJECTIVE_LABELS", "chosen_doa_figure", "derivation_doa_figure", "doa_map_figure", "doa_study_figures", "gain_search_figure",
    "robustness_figure", "saturation_figure", "tune_study_figures"
]

OBJECTIVE_LABELS = {"peak_torque": "peak |u| [N·m]", "peak_velocity": "peak max(|x3|, |x4|) [rad/s]",
                    "time_to_upright": "time to upright [s]"}
#: A robustness panel gets a logarithmic level axis when its positive levels span more than this ratio.
_LOGARITHMIC_SPAN = 50


def doa_map_figure(item: DoaMap):
    """The success map (and, when failures end at equilibria, where they end)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    colours = ("#2e7d32", "#ef6c00", "#9e9e9e", "#c62828", "#000000")
    names = ("swings up", "ends at a spurious equilibrium", "not upright at the end", "diverged", "non-finite")
    show_ends = len(item.equilibria) > 0
    figure = Figure(figsize=(10.0 if show_ends else 5.6, 4.6))
    axes = figure.subplots(1, 2 if show_ends else 1, squeeze=False)[0]
    (low_a, high_a), (low_b, high_b) = item.slice.ranges
    axes[0].imshow(item.category_grid().T, origin="lower", extent=(low_a, high_a, low_b, high_b), aspect="auto",
                   cmap=ListedColormap(colours), vmin=-0.5, vmax=4.5, interpolation="nearest")
    axes[0].set(xlabel=item.slice.label(0), ylabel=item.slice.label(1))
    axes[0].set_title(f"{item.controller.long_label}\nswings up: {100 * item.fraction:.1f} % of the box", fontsize=9)
    present = sorted(set(np.unique(item.category_grid()).tolist()))
    axes[0].legend(handles=[Patch(color=colours[i], label=names[i]) for i in present], fontsize=7,
                   loc="upper right", framealpha=0.85)
    if show_ends:
        ends = item.result.final_states[item.ended_at >= 0]
        axes[1].scatter(ends[:, 0], ends[:, 1], s=6, color="#ef6c00", alpha=0.4, label="end states of failed runs")
        for number, equilibrium in enumerate(item.equilibria, start=1):
            axes[1].plot(*equilibrium.state[:2], marker="x", color="black", markersize=8)
            axes[1].annotate(f"E{number} ({equilibrium.runs})", equilibrium.state[:2], textcoords="offset points",
                             xytext=(6, 4), fontsize=7)
        axes[1].set(xlabel="x1 at the end [rad] (unwrapped)", ylabel="x2 at the end [rad] (unwrapped)")
        axes[1].set_title("where the failed runs end (E: closed-loop equilibria, runs)", fontsize=9)
        axes[1].legend(fontsize=7, loc="best")
        axes[1].grid(True, linewidth=0.3)
    figure.tight_layout()
    return figure


def doa_study_figures(study: DoaStudy) -> dict[str, object]:
    """The success map of each controller, keyed by its kernel family."""
    return {item.controller.family: doa_map_figure(item) for item in study.maps}


def gain_search_figure(search: GainSearch):
    """Peak torque vs peak velocity, coloured by time to upright; the front and the chosen sets marked."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.6, 4.8))
    axes = figure.subplots()
    axes.set(xlabel=OBJECTIVE_LABELS["peak_torque"], ylabel=OBJECTIVE_LABELS["peak_velocity"])
    feasible = search.feasible
    if not feasible.any():
        axes.text(0.5, 0.5, f"none of the {len(search.gains)} gain sets swings up from (π, 0, 0, 0)",
                  ha="center", va="center", transform=axes.transAxes)
        return figure
    scatter = axes.scatter(search.peak_torque[feasible], search.peak_velocity[feasible],
                           c=search.time_to_upright[feasible], s=14, cmap="viridis", label="stable, swings up")
    axes.scatter(search.peak_torque[search.pareto], search.peak_velocity[search.pareto], s=46, facecolors="none",
                 edgecolors="#c62828", linewidths=1.0, label="Pareto front (3 objectives)")
    for chosen in search.chosen:
        axes.plot(chosen.peak_torque, chosen.peak_velocity, marker="*" if chosen.name == "paper" else "D",
                  color="black", markersize=9 if chosen.name == "paper" else 5)
        axes.annotate(chosen.name, (chosen.peak_torque, chosen.peak_velocity), textcoords="offset points",
                      xytext=(5, 4), fontsize=7)
    axes.set(xscale="log", yscale="log")
    axes.set_title(f"gain search from (π, 0, 0, 0), {search.angles} treatment", fontsize=9)
    figure.colorbar(scatter, ax=axes).set_label(OBJECTIVE_LABELS["time_to_upright"])
    axes.legend(fontsize=7, loc="upper left")
    axes.grid(True, which="both", linewidth=0.3)
    figure.tight_layout()
    return figure


def chosen_doa_figure(search: GainSearch):
    """Domain-of-attraction fraction of each chosen set."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.0, 3.2))
    axes = figure.subplots()
    names = [c.name for c in search.chosen]
    values = [100 * c.doa_fraction for c in search.chosen]
    colours = ["#616161" if name == "paper" else "#1f4e9c" for name in names]
    axes.bar(names, values, color=colours)
    for index, value in enumerate(values):
        axes.text(index, value, f"{value:.1f}", ha="center", va="bottom", fontsize=7)
    axes.set(ylabel=f"swings up [% of (x1, x2) box, {search.doa_grid}²]", ylim=(0, 105))
    axes.tick_params(axis="x", labelsize=7, rotation=15)
    axes.set_title(f"domain of attraction at rest, {search.angles} treatment", fontsize=9)
    figure.tight_layout()
    return figure


def saturation_figure(saturation: SaturationStudy):
    """Success (filled) or failure (open) per limit, one line per controller and initial state."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7.0, 3.8))
    axes = figure.subplots()
    bounded = saturation.limits[np.isfinite(saturation.limits)]
    # No limit is drawn as a column beyond the largest finite one.
    shown = np.where(np.isfinite(saturation.limits), saturation.limits, bounded.max() * 4 if len(bounded) else 1.0)
    labels = []
    row = 0
    for c, controller in enumerate(saturation.controllers):
        for s, (name, _) in enumerate(saturation.initial_states):
            ok = saturation.success[c, s]
            axes.scatter(shown[ok], np.full(ok.sum(), row), marker="o", color="#2e7d32", s=22)
            axes.scatter(shown[~ok], np.full((~ok).sum(), row), marker="o", facecolors="none",
                         edgecolors="#c62828", s=22)
            labels.append(f"{controller.long_label.split(' (')[0]} {controller.angles or ''} — {name}")
            row += 1
    axes.set_yticks(range(row), labels, fontsize=6)
    axes.set(xscale="log", xlabel="torque limit [N·m] (rightmost column: no limit)")
    axes.set_title("swing-up under a torque limit (filled: succeeds, open: fails)", fontsize=9)
    axes.grid(True, axis="x", which="both", linewidth=0.3)
    figure.tight_layout()
    return figure


def tune_study_figures(study: TuneStudy) -> dict[str, object]:
    """The gain search, the chosen sets' domains of attraction and the saturation study."""
    return {"pareto": gain_search_figure(study.search), "doa_of_chosen_gains": chosen_doa_figure(study.search),
            "saturation": saturation_figure(study.saturation)}


def robustness_figure(study: RobustnessStudy):
    """Success rate against level, one panel per perturbation, one line per controller."""
    from matplotlib.figure import Figure

    count, columns = len(study.perturbations), 4
    rows = int(np.ceil(count / columns))
    figure = Figure(figsize=(10.0, 2.3 * rows))
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    colours = ("#1f4e9c", "#6a1b9a", "#ef6c00", "#2e7d32", "#c62828")
    for p, perturbation in enumerate(study.perturbations):
        levels = np.asarray(perturbation.levels)
        finite = np.isfinite(levels)
        # No limit (inf) is drawn beyond the largest finite level.
        shown = np.where(finite, levels, np.nanmax(levels[finite]) * 3 if finite.any() else 1.0)
        order = np.argsort(shown)
        for c, controller in enumerate(study.controllers):
            axes[p].plot(shown[order], study.success_rate[c][p][order], marker="o", markersize=3,
                         color=colours[c % len(colours)], label=controller.long_label if p == 0 else None)
        positive = shown[shown > 0]
        if perturbation.kind == "torque_limit" or (
                perturbation.kind != "scale" and len(positive) and positive.max() / positive.min() > _LOGARITHMIC_SPAN):
            axes[p].set_xscale("symlog", linthresh=float(positive.min()) if len(positive) else 1.0)
        axes[p].set_ylim(-0.05, 1.05)
        axes[p].set_title(perturbation.label() + (" (rightmost: none)" if not finite.all() else ""), fontsize=8)
        axes[p].tick_params(labelsize=6)
        axes[p].grid(True, linewidth=0.3)
    for extra in axes[count:]:
        extra.set_visible(False)
    axes[0].set_ylabel("success rate", fontsize=7)
    figure.legend(loc="lower center", ncol=len(study.controllers), fontsize=7)
    figure.tight_layout(rect=(0, 0.05, 1, 1))
    return figure


def derivation_doa_figure(item: DerivationDoa):
    """The map of a derivation file's ``reaches`` claim: verdict per cell, the claim's start and
    target, and the cells run again in Drake (filled: Drake agrees; open: it does not)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from qtoolkit.studies.batch.simulator import STATUS_NAMES

    colours = ("#9e9e9e", "#2e7d32", "#c62828", "#000000")
    names = {"not_converged": "does not reach the target", "converged": "reaches the target and stays",
             "diverged": "diverges", "non_finite": "non-finite"}
    figure = Figure(figsize=(5.8, 4.8))
    axes = figure.subplots()
    (low_a, high_a), (low_b, high_b) = item.ranges()
    axes.imshow(item.status.T, origin="lower", extent=(low_a, high_a, low_b, high_b), aspect="auto",
                cmap=ListedColormap(colours), vmin=-0.5, vmax=3.5, interpolation="nearest")
    axes.plot(*item.target[:2], marker="*", color="white", markeredgecolor="black", markersize=13, linestyle="none",
              label="target")
    axes.plot(*item.start[:2], marker="D", color="#fdd835", markeredgecolor="black", markersize=7, linestyle="none",
              label="the claim's start")
    for agree in (True, False):
        cells = [sample["state"][:2] for sample in item.drake_samples if sample["agree"] == agree]
        if cells:
            points = np.array(cells)
            axes.scatter(points[:, 0], points[:, 1], marker="o", s=36, edgecolors="#1565c0",
                         facecolors="#1565c0" if agree else "none", linewidths=1.4,
                         label="run in Drake: " + ("same verdict" if agree else "other verdict"))
    units = ["rad" if angle else "length unit" for angle in item.angles]
    axes.set(xlabel=f"{item.coordinates[0]} [{units[0]}]", ylabel=f"{item.coordinates[1]} [{units[1]}]")
    axes.set_title(f"claim {item.claim_id}: reaches the target from {100 * item.fraction:.1f} % of the cells\n"
                   f"(halving the step changes {100 * item.changed_fraction:.2f} %"
                   + ("; chaotic" if item.chaotic else "") + ")", fontsize=9)
    present = sorted(set(np.unique(item.status).tolist()))
    handles = [Patch(color=colours[code], label=names[STATUS_NAMES[code]]) for code in present]
    marker_handles, _ = axes.get_legend_handles_labels()
    axes.legend(handles=handles + marker_handles, fontsize=7, loc="upper right", framealpha=0.85)
    figure.tight_layout()
    return figure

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
from qtoolkit.studies.batch.outcomes import CLASS_COLOURS, CLASS_LABELS, TARGET_CLASS_LABELS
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


def _class_legend(figure, counts: list[int] | None = None, *, extra_handles=(), columns: int | None = None,
                  font_size: float = 9, labels: tuple[str, ...] = CLASS_LABELS) -> None:
    """The five outcome classes (with their counts) as a legend below the axes, never over data."""
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=colour, edgecolor="#424242", linewidth=0.4,
                     label=label if counts is None else f"{label} ({counts[code]})")
               for code, (colour, label) in enumerate(zip(CLASS_COLOURS, labels))]
    handles += list(extra_handles)
    columns = columns or min(len(handles), 3)
    rows = -(-len(handles) // columns)
    # matplotlib fills a legend column by column: reorder so that it reads row by row.
    ordered = [handles[row * columns + column] for column in range(columns) for row in range(rows)
               if row * columns + column < len(handles)]
    figure.legend(handles=ordered, loc="lower center", ncol=columns, fontsize=font_size, frameon=False)


def _class_map(axes, codes, extent) -> None:
    from matplotlib.colors import ListedColormap

    axes.imshow(codes.T, origin="lower", extent=extent, aspect="auto", cmap=ListedColormap(CLASS_COLOURS),
                vmin=-0.5, vmax=len(CLASS_COLOURS) - 0.5, interpolation="nearest")


def _map_title(item: DoaMap) -> str:
    head = f"{item.controller.long_label}, {item.grid_text}"
    halving = item.halving
    if halving is None:
        return f"{head}\nupright at {item.result.settings.duration:g} s: {100 * item.fraction:.1f} % (step not checked)"
    check = f"{100 * halving.agreement:.1f} % unchanged at h/2"
    if halving.reliable:
        return f"{head}\nswings up from {100 * item.fraction:.1f} % of the box ({check})"
    return (f"{head}\n{halving.verdict.upper()}: only {check};\n{100 * item.fraction:.1f} % upright at "
            f"{item.result.settings.duration:g} s, no domain of attraction")


def doa_map_figure(item: DoaMap):
    """The map coloured by outcome class (and, when failures end at equilibria, where they end)."""
    from matplotlib.figure import Figure

    show_ends = len(item.equilibria) > 0
    # Sized for the report (two panels at the text width, 6.7 in, one at two thirds of it): 9-pt text
    # prints at ≥ 8 pt, ≥ 6.4 pt when the renderer shrinks a figure (at most to 80 %) to fit a page.
    figure = Figure(figsize=(7.4 if show_ends else 5.0, 4.1 if show_ends else 5.0))
    axes = figure.subplots(1, 2 if show_ends else 1, squeeze=False)[0]
    (low_a, high_a), (low_b, high_b) = item.slice.ranges
    _class_map(axes[0], item.outcome_grid(), (low_a, high_a, low_b, high_b))
    axes[0].set_xlabel(item.slice.label(0), fontsize=9)
    axes[0].set_ylabel(item.slice.label(1), fontsize=9)
    axes[0].set_title(_map_title(item), fontsize=9)
    if show_ends:
        ends = item.result.final_states[item.ended_at >= 0]
        axes[1].scatter(ends[:, 0], ends[:, 1], s=6, color=CLASS_COLOURS[2], alpha=0.4)
        middle = float(np.mean([equilibrium.state[0] for equilibrium in item.equilibria]))
        for number, equilibrium in enumerate(item.equilibria, start=1):
            axes[1].plot(*equilibrium.state[:2], marker="x", color="black", markersize=8)
            right = equilibrium.state[0] > middle  # labels point inwards, never past the frame
            axes[1].annotate(f"E{number} ({equilibrium.runs})", equilibrium.state[:2], textcoords="offset points",
                             xytext=(-6 if right else 6, 4), ha="right" if right else "left", fontsize=8)
        axes[1].set_xlabel("x1 at the end [rad] (unwrapped)", fontsize=9)
        axes[1].set_ylabel("x2 at the end [rad] (unwrapped)", fontsize=9)
        axes[1].set_title("where the runs that end at rest elsewhere end\n(×: closed-loop equilibria, runs)",
                          fontsize=9)
        axes[1].grid(True, linewidth=0.3)
        axes[1].margins(0.15)
    for panel in axes:
        panel.tick_params(labelsize=9)
    counts = list(item.outcomes.counts().values())
    _class_legend(figure, counts, columns=3 if show_ends else 2)
    figure.tight_layout(rect=(0, 0.13 if show_ends else 0.17, 1, 1))
    return figure


def doa_study_figures(study: DoaStudy) -> dict[str, object]:
    """The success map of each controller, keyed by its kernel family."""
    return {item.controller.family: doa_map_figure(item) for item in study.maps}


def gain_search_figure(search: GainSearch):
    """Peak torque vs peak velocity, coloured by time to upright; the front and the chosen sets marked."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.6, 4.6))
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
    for number, chosen in enumerate(search.chosen):
        axes.plot(chosen.peak_torque, chosen.peak_velocity, marker="*" if chosen.name == "paper" else "D",
                  color="black", markersize=9 if chosen.name == "paper" else 5)
        # Alternately above and below the marker: chosen sets can lie close together.
        axes.annotate(chosen.name, (chosen.peak_torque, chosen.peak_velocity), textcoords="offset points",
                      xytext=(5, 4 if number % 2 == 0 else -12), fontsize=9)
    axes.set(xscale="log", yscale="log")
    axes.set_title(f"gain search from (π, 0, 0, 0), {search.angles} treatment", fontsize=9)
    figure.colorbar(scatter, ax=axes).set_label(OBJECTIVE_LABELS["time_to_upright"])
    handles, labels = axes.get_legend_handles_labels()
    figure.legend(handles, labels, fontsize=9, loc="lower center", ncol=2, frameon=False)  # below the axes, off the data
    axes.grid(True, which="both", linewidth=0.3)
    figure.tight_layout(rect=(0, 0.07, 1, 1))
    return figure


def chosen_doa_figure(search: GainSearch):
    """Domain-of-attraction fraction of each chosen set, with its step check (hatched: not reproducible at h/2)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 3.4))
    axes = figure.subplots()
    names = [c.name for c in search.chosen]
    values = [100 * c.doa_fraction for c in search.chosen]
    colours = ["#616161" if name == "paper" else "#1f4e9c" for name in names]
    bars = axes.bar(names, values, color=colours)
    for index, (chosen, bar) in enumerate(zip(search.chosen, bars)):
        halving = chosen.doa_step_halving
        label = f"{values[index]:.1f}"
        if halving is not None:
            label += f"\n({100 * halving['agreement']:.0f} %)"
        if not chosen.doa_reliable:
            bar.set_hatch("//")
            bar.set_facecolor("white")
            bar.set_edgecolor(colours[index])
        axes.text(index, values[index] + 1, label, ha="center", va="bottom", fontsize=8)
    axes.set(ylabel=f"swings up [% of the {search.doa_grid}×{search.doa_grid} grid]", ylim=(0, 125))
    axes.set_yticks(range(0, 101, 20))
    axes.tick_params(axis="x", labelsize=8, rotation=15)
    axes.set_title(f"domain of attraction at rest, {search.angles} treatment (in brackets: verdicts unchanged "
                   f"at h/2)", fontsize=9)
    figure.tight_layout()
    return figure


def saturation_figure(saturation: SaturationStudy):
    """How each run ends per limit (the outcome classes' colours), one line per controller and initial state."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7.4, 4.6))
    axes = figure.subplots()
    bounded = saturation.limits[np.isfinite(saturation.limits)]
    # No limit is drawn as a column beyond the largest finite one.
    shown = np.where(np.isfinite(saturation.limits), saturation.limits, bounded.max() * 4 if len(bounded) else 1.0)
    labels = []
    row = 0
    for c, controller in enumerate(saturation.controllers):
        for s, (name, _) in enumerate(saturation.initial_states):
            ok = saturation.success[c, s]
            codes = (saturation.outcome_codes[c, s] if saturation.outcome_codes is not None
                     else np.where(ok, 0, len(CLASS_COLOURS) - 2))
            colours = [CLASS_COLOURS[int(code)] for code in codes]
            axes.scatter(shown, np.full(len(shown), row), marker="s", c=colours, s=36, edgecolors="#424242",
                         linewidths=0.4)
            labels.append(" ".join(filter(None, (controller.long_label.split(" (")[0], controller.angles))) + f" — {name}")
            row += 1
    axes.set_yticks(range(row), labels, fontsize=8)
    axes.set_ylim(-0.6, row - 0.4)
    axes.invert_yaxis()
    axes.set(xscale="log", xlabel="torque limit [N·m] (rightmost column: no limit)")
    axes.set_title("swing-up under a torque limit: how each run ends", fontsize=9)
    axes.grid(True, axis="x", which="both", linewidth=0.3)
    _class_legend(figure)
    figure.tight_layout(rect=(0, 0.1, 1, 1))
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
    # At the text width (6.7 in) the 7-pt ticks print at 6.3 pt, the 8-pt titles at 7.2 pt.
    figure = Figure(figsize=(7.4, 2.0 * rows))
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
        axes[p].set_title(perturbation.label() + ("\n(rightmost: none)" if not finite.all() else ""), fontsize=8)
        axes[p].tick_params(labelsize=7)
        axes[p].grid(True, linewidth=0.3)
    for extra in axes[count:]:
        extra.set_visible(False)
    for row in range(rows):
        axes[row * columns].set_ylabel("success rate", fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    if count < len(axes):  # the legend in the empty panels of the last row, off the data
        figure.tight_layout()
        first, last = axes[count].get_position(), axes[-1].get_position()
        figure.legend(handles, labels, loc="center", fontsize=8, frameon=False,
                      bbox_to_anchor=((first.x0 + last.x1) / 2, (first.y0 + first.y1) / 2))
    else:
        figure.legend(handles, labels, loc="lower center", ncol=min(len(handles), 2), fontsize=8, frameon=False)
        figure.tight_layout(rect=(0, 0.6 / (2.0 * rows + 0.4), 1, 1))
    return figure


def derivation_doa_figure(item: DerivationDoa):
    """The map of a derivation file's ``reaches`` claim: each cell's outcome class, the claim's
    start and target, and the cells run again in Drake (filled: Drake agrees; open: it does not)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    figure = Figure(figsize=(6.0, 5.6))
    axes = figure.subplots()
    (low_a, high_a), (low_b, high_b) = item.ranges()
    _class_map(axes, item.outcome_grid(), (low_a, high_a, low_b, high_b))
    axes.plot(*item.target[:2], marker="*", color="white", markeredgecolor="black", markersize=13, linestyle="none")
    axes.plot(*item.start[:2], marker="D", color="#fdd835", markeredgecolor="black", markersize=7, linestyle="none")
    markers = [Line2D([], [], marker="*", color="white", markeredgecolor="black", markersize=11, linestyle="none",
                      label="target"),
               Line2D([], [], marker="D", color="#fdd835", markeredgecolor="black", markersize=7, linestyle="none",
                      label="the claim's start")]
    for agree in (True, False):
        cells = [sample["state"][:2] for sample in item.drake_samples if sample["agree"] == agree]
        if cells:
            points = np.array(cells)
            label = "run in Drake: " + ("same verdict" if agree else "other verdict")
            axes.scatter(points[:, 0], points[:, 1], marker="o", s=36, edgecolors="#1565c0",
                         facecolors="#1565c0" if agree else "none", linewidths=1.4)
            markers.append(Line2D([], [], marker="o", markersize=7, markeredgecolor="#1565c0", linestyle="none",
                                  markerfacecolor="#1565c0" if agree else "none", label=label))
    units = ["rad" if angle else "length unit" for angle in item.angles]
    axes.set(xlabel=f"{item.coordinates[0]} [{units[0]}]", ylabel=f"{item.coordinates[1]} [{units[1]}]")
    title = f"claim {item.claim_id}: reaches the target from {100 * item.fraction:.1f} % of the {item.grid_text}"
    title += (f"\n({100 * (1 - item.changed_fraction):.1f} % of the verdicts unchanged at h/2"
              + ("; CHAOTIC: no domain of attraction)" if item.chaotic else ")"))
    axes.set_title(title, fontsize=9)
    _class_legend(figure, list(item.outcome_counts().values()), extra_handles=markers, columns=3,
                  labels=TARGET_CLASS_LABELS)
    figure.tight_layout(rect=(0, 0.17, 1, 1))
    return figure

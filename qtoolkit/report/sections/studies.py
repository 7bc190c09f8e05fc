"""Batch studies: domain of attraction, gains and saturation, robustness (qtoolkit.studies.batch).

The report chooses each study's size (quick or full, :meth:`ReportContext.choose`), runs it, has
its claims judged (:mod:`qtoolkit.studies.batch.claims`) and typesets its tables
(:mod:`qtoolkit.studies.batch.tables`) and figures (:mod:`qtoolkit.studies.batch.figures`) with
the words below.
"""

from __future__ import annotations

from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, SectionOutput, Table, Text
from qtoolkit.report.context import ReportContext

__all__ = ["build_domain_of_attraction", "build_gains", "build_robustness"]


def _claims(claims: tuple[ClaimCheck, ...], anchor: str) -> list[Claim]:
    return [Claim(id=claim.id, statement=claim.statement, verdict=claim.verdict, reason=claim.reason, anchor=anchor)
            for claim in claims]


def _table(header, rows, *, caption: str = "", font_size: float = 7.0, widths=None) -> Table:
    return Table(header=tuple(header), rows=tuple(tuple(str(cell) for cell in row) for row in rows), caption=caption,
                 font_size=font_size, widths=widths)


def _opening(title: str, anchor: str, text: str) -> list:
    return [Heading(title), Anchor(anchor), Text(text)]


def build_domain_of_attraction(context: ReportContext) -> SectionOutput:
    """Maps over (x1, x2) at rest (12² quick, 60² full) and the step-halving check (8², 30²)."""
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import doa_claims
    from qtoolkit.studies.batch.doa import run_doa_study
    from qtoolkit.studies.batch.figures import doa_study_figures

    study = run_doa_study(grid=context.choose(full=60, quick=12), halving_grid=context.choose(full=30, quick=8))
    blocks: list = _opening("Domain of attraction", "study-doa", (
        "Thousands of closed-loop runs at once (numba-compiled RK4 generated from the toolkit's sympy law and "
        f"model, both cores). Success criterion: {study.settings.criterion()} Maps over (x1, x2) with zero "
        "velocities; for the unwrapped treatment the failed runs' end points are refined by root-finding on the "
        "closed-loop vector field and classified."
    ))
    # Wall times would make two builds with the same seed differ: they stay out of the report.
    blocks.append(_table(tables.DOA_SUMMARY_HEADER[:-1], tables.doa_summary_rows(study, wall_time=False),
                         caption="Fraction of the box that swings up, per controller."))
    for name, figure in doa_study_figures(study).items():
        # The unwrapped map has a second panel (where the failed runs end): give it the full width.
        width = 0.95 if len(figure.axes) > 1 else 0.62
        blocks.append(Figure(figure, caption=f"Success map ({name}); axes in radians.", width=width))
    equilibria = tables.equilibrium_rows(study)
    if equilibria:
        blocks.append(Heading("Spurious closed-loop equilibria", level=2))
        blocks.append(_table(tables.EQUILIBRIUM_HEADER, equilibria, font_size=6.5,
                             caption="Where the failed runs end: equilibria of the closed loop other than the upright."))
    blocks.append(Heading("Is the step small enough?", level=2))
    blocks.append(_table(tables.HALVING_HEADER, tables.halving_rows(study), font_size=6.5,
                         caption="Verdicts that change when the RK4 step is halved, and when x1(0) moves by 1e-9 rad."))
    return SectionOutput(blocks=blocks, claims=_claims(doa_claims(study), "study-doa"))


def build_gains(context: ReportContext) -> SectionOutput:
    """The gain search (24 samples and 8² maps quick; 300 samples, every feasible set screened on 10²
    and 30² maps full) and the saturation study (three limits quick, all full)."""
    import numpy as np

    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import tune_claims
    from qtoolkit.studies.batch.figures import tune_study_figures
    from qtoolkit.studies.batch.tune import DEFAULT_TORQUE_LIMITS, TuneStudy, run_gain_search, run_saturation_study

    search = run_gain_search(samples=context.choose(full=300, quick=24), seed=context.seed,
                             doa_grid=context.choose(full=30, quick=8), doa_candidates=context.choose(full=300, quick=4),
                             doa_screen_grid=context.choose(full=10, quick=6))
    saturation = run_saturation_study(limits=context.choose(full=DEFAULT_TORQUE_LIMITS, quick=(20.0, 1e3, np.inf)))
    study = TuneStudy(search=search, saturation=saturation)
    figures = tune_study_figures(study)
    blocks: list = _opening("Gains and torque limits", "study-gains", (
        "A seeded search over k1…k4 for the trade-off between peak torque, peak velocity and time to upright, "
        "subject to swinging up from (π, 0, 0, 0) and to stable linearised eigenvalues; then the domain-of-"
        "attraction fraction of chosen sets against k = (10, 1, 1, 1), and the success from the paper's initial "
        "states against a torque limit for both controllers."
    ))
    blocks += [
        _table(tables.QUANTITY_HEADER, tables.gain_search_rows(search), widths=(1, 3)),
        _table(tables.PARETO_HEADER, tables.pareto_rows(search), caption="The Pareto front.", font_size=6.5),
        _table(tables.CHOSEN_HEADER, tables.chosen_rows(search), font_size=6.5,
               caption="Chosen gain sets and their domain-of-attraction fractions."),
    ]
    for name in ("pareto", "doa_of_chosen_gains"):
        blocks.append(Figure(figures[name], caption=name.replace("_", " ").capitalize() + ".", width=0.8))
    blocks.append(Heading("Torque limits", level=2))
    blocks.append(Anchor("study-saturation"))
    blocks.append(_table(tables.SATURATION_COMPACT_HEADER, tables.saturation_compact_rows(saturation), font_size=7,
                         widths=(2.2, 2.2, 4, 1.2),
                         caption="Swing-up under a torque limit (±U saturation); 'none' in the list means no limit."))
    blocks.append(Figure(figures["saturation"], caption="Success against the torque limit.", width=0.75))
    return SectionOutput(blocks=blocks, claims=_claims(tune_claims(study), "study-gains"))


def build_robustness(context: ReportContext) -> SectionOutput:
    """Every perturbation at two levels with 2 repeats quick; at all levels with 8 repeats full."""
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import robustness_claims
    from qtoolkit.studies.batch.figures import robustness_figure
    from qtoolkit.studies.batch.robustness import default_perturbations, run_robustness_study

    study = run_robustness_study(repeats=context.choose(full=8, quick=2), seed=context.seed,
                                 perturbations=default_perturbations(quick=context.quick))
    blocks: list = _opening("Robustness", "study-robustness", (
        "In the manner of the RealAIGym acrobot robustness benchmark: each controller is designed on the nominal "
        "Table I model and the plant is perturbed — each of m1, m2, l1, l2, lc1, lc2, I1, I2 scaled, unmodelled "
        "viscous damping, Gaussian measurement noise on positions and velocities, torque noise, a control delay "
        f"and a torque limit — with {study.repeats} seeded runs per level (seed {study.seed}) from the hanging "
        f"state. Criterion: {study.settings.criterion()}"
    ))
    blocks += [
        _table(tables.robustness_compact_header(study), tables.robustness_compact_rows(study), font_size=6.5,
               widths=(1.5, 2.6, 2.1, 2.1, 2.1),
               caption="Success rate per perturbation level (each list in the order of the levels)."),
        _table(("controller", "score (mean success over levels that change the plant)"), tables.score_rows(study),
               widths=(1, 2)),
        Figure(robustness_figure(study), caption="Success rate against perturbation level.", width=1.0),
    ]
    return SectionOutput(blocks=blocks, claims=_claims(robustness_claims(study), "study-robustness"))

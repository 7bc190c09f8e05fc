"""Batch studies: domain of attraction, gains and saturation, robustness (qtoolkit.studies.batch).

Each study module of :mod:`qtoolkit.studies.batch` has a ``run_<study>_for_report(quick=, seed=,
progress=)`` hook returning the study (with ``claims``) and its figures; the functions below only
typeset them.
"""

from __future__ import annotations

from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, SectionOutput, Table, Text


def _claims(study, anchor: str) -> list[Claim]:
    return [
        Claim(id=claim.id, statement=claim.statement, verdict=claim.verdict, reason=claim.reason, anchor=anchor)
        for claim in study.claims
    ]


def _table(header, rows, *, caption: str = "", font_size: float = 7.0, widths=None) -> Table:
    return Table(header=tuple(header), rows=tuple(tuple(str(cell) for cell in row) for row in rows), caption=caption,
                 font_size=font_size, widths=widths)


def build_domain_of_attraction(context) -> SectionOutput:
    from qtoolkit.studies.batch.doa import run_doa_for_report

    study, figures = run_doa_for_report(quick=context.quick, seed=context.seed, progress=False)
    blocks: list = [
        Heading("Domain of attraction"),
        Anchor("study-doa"),
        Text(
            "Thousands of closed-loop runs at once (numba-compiled RK4 generated from the toolkit's sympy law and "
            f"model, both cores). Success criterion: {study.settings.criterion()} Maps over (x1, x2) with zero "
            "velocities; for the unwrapped treatment the failed runs' end points are refined by root-finding on the "
            "closed-loop vector field and classified."
        ),
        # Wall times would make two builds with the same seed differ: they stay out of the report.
        _table(study.SUMMARY_HEADER[:-1], study.summary_rows(wall_time=False),
               caption="Fraction of the box that swings up, per controller."),
    ]
    for name, figure in figures.items():
        # The unwrapped map has a second panel (where the failed runs end): give it the full width.
        width = 0.95 if len(figure.axes) > 1 else 0.62
        blocks.append(Figure(figure, caption=f"Success map ({name}); axes in radians.", width=width))
    equilibria = study.equilibrium_rows()
    if equilibria:
        blocks.append(Heading("Spurious closed-loop equilibria", level=2))
        blocks.append(_table(study.EQUILIBRIUM_HEADER, equilibria, font_size=6.5,
                             caption="Where the failed runs end: equilibria of the closed loop other than the upright."))
    blocks.append(Heading("Is the step small enough?", level=2))
    blocks.append(_table(study.HALVING_HEADER, study.halving_rows(), font_size=6.5,
                         caption="Verdicts that change when the RK4 step is halved, and when x1(0) moves by 1e-9 rad."))
    return SectionOutput(blocks=blocks, claims=_claims(study, "study-doa"))


def build_gains(context) -> SectionOutput:
    from qtoolkit.studies.batch.tune import run_tune_for_report

    study, figures = run_tune_for_report(quick=context.quick, seed=context.seed, progress=False)
    search, saturation = study.search, study.saturation
    blocks: list = [
        Heading("Gains and torque limits"),
        Anchor("study-gains"),
        Text(
            "A seeded search over k1…k4 for the trade-off between peak torque, peak velocity and time to upright, "
            "subject to swinging up from (π, 0, 0, 0) and to stable linearised eigenvalues; then the domain-of-"
            "attraction fraction of chosen sets against k = (10, 1, 1, 1), and the success from the paper's initial "
            "states against a torque limit for both controllers."
        ),
        _table(("quantity", "value"), study.summary_rows(), widths=(1, 3)),
        _table(search.PARETO_HEADER, search.pareto_rows(), caption="The Pareto front.", font_size=6.5),
        _table(search.CHOSEN_HEADER, search.chosen_rows(), font_size=6.5,
               caption="Chosen gain sets and their domain-of-attraction fractions."),
    ]
    for name in ("pareto", "doa_of_chosen_gains"):
        if name in figures:
            blocks.append(Figure(figures[name], caption=name.replace("_", " ").capitalize() + ".", width=0.8))
    blocks.append(Heading("Torque limits", level=2))
    blocks.append(Anchor("study-saturation"))
    blocks.append(_table(saturation.COMPACT_HEADER, saturation.compact_rows(), font_size=7, widths=(2.2, 2.2, 4, 1.2),
                         caption="Swing-up under a torque limit (±U saturation); 'none' in the list means no limit."))
    if "saturation" in figures:
        blocks.append(Figure(figures["saturation"], caption="Success against the torque limit.", width=0.75))
    return SectionOutput(blocks=blocks, claims=_claims(study, "study-gains"))


def build_robustness(context) -> SectionOutput:
    from qtoolkit.studies.batch.robustness import run_robustness_for_report

    study, figures = run_robustness_for_report(quick=context.quick, seed=context.seed, progress=False)
    blocks: list = [
        Heading("Robustness"),
        Anchor("study-robustness"),
        Text(
            "In the manner of the RealAIGym acrobot robustness benchmark: each controller is designed on the nominal "
            "Table I model and the plant is perturbed — each of m1, m2, l1, l2, lc1, lc2, I1, I2 scaled, unmodelled "
            "viscous damping, Gaussian measurement noise on positions and velocities, torque noise, a control delay "
            f"and a torque limit — with {study.repeats} seeded runs per level (seed {study.seed}) from the hanging "
            f"state. Criterion: {study.settings.criterion()}"
        ),
        _table(study.compact_header(), study.compact_rows(), font_size=6.5, widths=(1.5, 2.6, 2.1, 2.1, 2.1),
               caption="Success rate per perturbation level (each list in the order of the levels)."),
        _table(("controller", "score (mean success over levels that change the plant)"), study.score_rows(),
               widths=(1, 2)),
    ]
    for name, figure in figures.items():
        blocks.append(Figure(figure, caption="Success rate against perturbation level.", width=1.0))
    return SectionOutput(blocks=blocks, claims=_claims(study, "study-robustness"))

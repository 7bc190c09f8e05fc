"""``qtoolkit robustness``: success rates of the quotient and Spong controllers, designed on the
nominal Table I model, on perturbed plants, with noise, delay and a torque limit (RealAIGym style).

Exit codes: 0 done, 1 the Dask cluster was lost mid-run, 2 bad input (an empty range, zero repeats, a study
past the work or memory limit, an unwritable ``--out``, a malformed or unreachable scheduler), 130 interrupted.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import positive_int
from qtoolkit.cli.commands._batch_arguments import add_common, budget, check_out, finish, interval, runner

NAME = "robustness"
HELP = "robustness of the quotient and Spong controllers to model errors, noise, delay and torque limits"
ORDER = 62

__all__ = ["FIGURE_NAMES", "HELP", "NAME", "ORDER", "add_arguments", "run"]

#: The figures written to ``--out`` (:func:`qtoolkit.studies.batch.figures.robustness_figure`), checked before
#: computing.
FIGURE_NAMES = ("success_rates",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--repeats N] [--scale-range LO,HI] [--scale-levels N] [--quick]`` plus the common options."""
    parser.add_argument("--repeats", type=positive_int, default=8, metavar="N",
                        help="runs per level: the hanging state and N-1 seeded offsets around it (default 8); "
                             "3 controllers × levels × N runs, refused before starting past --max-work or "
                             "--max-memory")
    parser.add_argument("--scale-range", type=interval, metavar="LO,HI",
                        help="range of the model-parameter scale factors, evenly spaced, 1 added (default: "
                             "0.5 … 1.5, denser near 1)")
    parser.add_argument("--scale-levels", type=positive_int, default=11, metavar="N",
                        help="scale factors in --scale-range (default 11)")
    parser.add_argument("--quick", action="store_true", help="two levels per perturbation (a smoke run)")
    add_common(parser)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    import numpy as np

    from qtoolkit.core.errors import InputError
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import claim_records, robustness_claims
    from qtoolkit.studies.batch.figures import robustness_figure
    from qtoolkit.studies.batch.robustness import default_perturbations, robustness_estimate, run_robustness_study
    from qtoolkit.studies.batch.study import check_range, memory_guard

    perturbations = default_perturbations(quick=args.quick)
    levels = sum(len(p.levels) for p in perturbations)
    if args.scale_range is not None:
        low, high = check_range("the scale range", *args.scale_range)
        if low <= 0:
            raise InputError(f"scale factors must be positive, got the range [{low:g}, {high:g}]")
        # Counted before the levels are made: --scale-levels could ask for more than memory holds.
        levels = sum(args.scale_levels + 1 if p.kind == "scale" else len(p.levels) for p in perturbations)
    study_budget = budget(args)
    estimate = study_budget.check(robustness_estimate(repeats=args.repeats, levels=levels, step=args.step,
                                                      duration=args.duration), "robustness study")
    check_out(args, stem="robustness", figure_names=FIGURE_NAMES)
    if args.scale_range is not None:
        scales = tuple(sorted(set(np.round(np.linspace(low, high, args.scale_levels), 10).tolist()) | {1.0}))
        perturbations = tuple(replace(p, levels=scales) if p.kind == "scale" else p for p in perturbations)
    with memory_guard(estimate), runner(args) as batch_runner:
        study = run_robustness_study(repeats=args.repeats, seed=args.seed, perturbations=perturbations,
                                     step=args.step, duration=args.duration, runner=batch_runner, budget=study_budget)

    def text() -> str:
        from qtoolkit.studies.batch.outcomes import EXTENSION_FACTOR

        outcome_rows = tables.robustness_outcome_rows(study)
        return "\n".join([
            f"criterion: {study.settings.criterion()}; {study.repeats} runs per level, seed {study.seed}",
            tables.format_table(tables.robustness_header(study), tables.robustness_rows(study)),
            "\nrobustness score (mean success over the levels that change the closed loop):",
            tables.format_table(tables.SCORE_HEADER, tables.score_rows(study)),
            "\nmargins (the levels around the nominal one at which every run meets the criterion):",
            tables.format_table(tables.margin_header(study), tables.margin_rows(study)),
            f"\nhow the runs that are not upright end (runs still moving near the upright at {study.settings.duration:g} "
            f"s run again over {EXTENSION_FACTOR * study.settings.duration:g} s):",
            tables.format_table(tables.ROBUSTNESS_OUTCOME_HEADER, outcome_rows) if outcome_rows else "every run is upright",
        ])

    return finish(args, stem="robustness", outputs=lambda: (study.arrays(), {"success_rates": robustness_figure(study)}),
                  record={**study.as_dict(), "claims": claim_records(robustness_claims(study))}, text=text)

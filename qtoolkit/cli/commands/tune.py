"""``qtoolkit tune``: the gain search (Pareto front of peak torque, peak velocity, time to upright),
the domain of attraction of chosen gain sets against k = (10, 1, 1, 1), and the saturation study.

Exit codes: 0 done, 1 the Dask cluster was lost mid-run, 2 bad input (an empty range, no samples, a study
past the work or memory limit, an unwritable ``--out``, a malformed or unreachable scheduler), 130 interrupted.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import positive_int
from qtoolkit.cli.commands._batch_arguments import add_common, budget, check_out, finish, interval, limits_list, runner

NAME = "tune"
HELP = "gain search over k1..k4 (Pareto front), DoA of chosen gains, success against the torque limit"
ORDER = 61

__all__ = ["FIGURE_NAMES", "HELP", "NAME", "ORDER", "add_arguments", "run"]

#: The figures written to ``--out`` (:func:`qtoolkit.studies.batch.figures.tune_study_figures`), checked before
#: computing.
FIGURE_NAMES = ("pareto", "doa_of_chosen_gains", "saturation")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--samples N] [--angles A] [--k1-range LO,HI] … [--doa-grid N] [--doa-halving-cells N] [--limits L,...]``
    plus the common options."""
    from qtoolkit.studies.batch.tune import (
        DEFAULT_DOA_CANDIDATES, DEFAULT_DOA_GRID, DEFAULT_DOA_HALVING_CELLS, DEFAULT_DOA_SCREEN_GRID, DEFAULT_GAIN_RANGES,
        DEFAULT_TORQUE_LIMITS,
    )

    parser.add_argument("--samples", type=positive_int, default=300, metavar="N",
                        help="gain sets sampled (the paper's included; default 300); the study (these runs, the "
                             "DoA maps, the saturation runs) is refused before starting past --max-work or "
                             "--max-memory")
    parser.add_argument("--angles", choices=("unwrapped", "wrapped"), default="unwrapped",
                        help="angle treatment of the quotient law (default unwrapped)")
    for index, (low, high) in enumerate(DEFAULT_GAIN_RANGES, start=1):
        parser.add_argument(f"--k{index}-range", type=interval, default=(low, high), metavar="LO,HI",
                            help=f"log-uniform sampling range of k{index} (default {low:g},{high:g})")
    parser.add_argument("--doa-grid", type=positive_int, default=DEFAULT_DOA_GRID, metavar="N",
                        help=f"grid of the DoA maps of the chosen gain sets (default {DEFAULT_DOA_GRID})")
    parser.add_argument("--doa-candidates", type=positive_int, default=DEFAULT_DOA_CANDIDATES, metavar="N",
                        help=f"other feasible gain sets screened for the widest DoA (default {DEFAULT_DOA_CANDIDATES})")
    parser.add_argument("--doa-screen-grid", type=positive_int, default=DEFAULT_DOA_SCREEN_GRID, metavar="N",
                        help=f"grid of the screening maps (default {DEFAULT_DOA_SCREEN_GRID})")
    parser.add_argument("--doa-halving-cells", type=positive_int, default=DEFAULT_DOA_HALVING_CELLS, metavar="N",
                        help=f"cells of each chosen set's map run again at h/2, its step check (default "
                             f"{DEFAULT_DOA_HALVING_CELLS})")
    parser.add_argument("--limits", type=limits_list, default=DEFAULT_TORQUE_LIMITS, metavar="L1,L2,...",
                        help="torque limits of the saturation study [N·m], inf for none")
    add_common(parser)


def run(args: argparse.Namespace) -> int:
    from qtoolkit.sim.outcomes import OUTCOME_CLASSES
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.claims import claim_records, tune_claims
    from qtoolkit.studies.batch.figures import tune_study_figures
    from qtoolkit.studies.batch.study import default_settings, memory_guard
    from qtoolkit.studies.batch.tune import (
        TuneStudy, gain_search_estimate, run_gain_search, run_saturation_study, saturation_estimate,
    )

    study_budget = budget(args)
    estimate = study_budget.check(
        gain_search_estimate(samples=args.samples, doa_grid=args.doa_grid, doa_candidates=args.doa_candidates,
                             doa_screen_grid=args.doa_screen_grid, step=args.step, duration=args.duration,
                             doa_halving_cells=args.doa_halving_cells)
        + saturation_estimate(limits=len(args.limits), step=args.step, duration=args.duration),
        "gain search and saturation study")
    check_out(args, stem="tune", figure_names=FIGURE_NAMES)
    settings = default_settings(step=args.step, duration=args.duration)
    ranges = (args.k1_range, args.k2_range, args.k3_range, args.k4_range)
    with memory_guard(estimate), runner(args) as batch_runner:
        search = run_gain_search(samples=args.samples, seed=args.seed, angles=args.angles, ranges=ranges,
                                 settings=settings, doa_grid=args.doa_grid, doa_candidates=args.doa_candidates,
                                 doa_screen_grid=args.doa_screen_grid, doa_halving_cells=args.doa_halving_cells,
                                 runner=batch_runner, budget=study_budget)
        saturation = run_saturation_study(limits=args.limits, settings=settings, runner=batch_runner,
                                          budget=study_budget)
    study = TuneStudy(search=search, saturation=saturation)
    claims = tune_claims(study)

    def text() -> str:
        return "\n".join([
            tables.format_table(tables.QUANTITY_HEADER, tables.gain_search_rows(search)),
            "\nPareto front:", tables.format_table(tables.PARETO_HEADER, tables.pareto_rows(search)),
            "\nchosen gain sets:", tables.format_table(tables.CHOSEN_HEADER, tables.chosen_rows(search)),
            "\nsaturation study (how each run ends: " + ", ".join(
                f"{word} = {name.replace('_', ' ')}" for word, name in zip(tables.CLASS_SHORT, OUTCOME_CLASSES)) + "):",
            tables.format_table(tables.saturation_header(saturation), tables.saturation_rows(saturation)),
            "\nclaims:", tables.format_table(tables.CLAIM_HEADER, tables.claim_rows(claims)),
        ])

    return finish(args, stem="tune", outputs=lambda: (study.arrays(), tune_study_figures(study)),
                  record={**study.as_dict(), "claims": claim_records(claims), "seed": args.seed}, text=text)

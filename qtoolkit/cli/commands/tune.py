"""``qtoolkit tune``: the gain search (Pareto front of peak torque, peak velocity, time to upright),
the domain of attraction of chosen gain sets against k = (10, 1, 1, 1), and the saturation study.

Exit codes: 0 done, 2 bad input (an empty range, no samples, an unreachable scheduler), 130 interrupted.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import positive_int
from qtoolkit.cli.commands._batch_arguments import add_common, interval, limits_list, print_json

NAME = "tune"
HELP = "gain search over k1..k4 (Pareto front), DoA of chosen gains, success against the torque limit"
ORDER = 61


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--samples N] [--angles A] [--k1-range LO,HI] … [--doa-grid N] [--limits L,...]`` plus the common options."""
    from qtoolkit.studies.batch.tune import DEFAULT_GAIN_RANGES, DEFAULT_TORQUE_LIMITS

    parser.add_argument("--samples", type=positive_int, default=300, metavar="N",
                        help="gain sets sampled (the paper's included; default 300)")
    parser.add_argument("--angles", choices=("unwrapped", "wrapped"), default="unwrapped",
                        help="angle treatment of the quotient law (default unwrapped)")
    for index, (low, high) in enumerate(DEFAULT_GAIN_RANGES, start=1):
        parser.add_argument(f"--k{index}-range", type=interval, default=(low, high), metavar="LO,HI",
                            help=f"log-uniform sampling range of k{index} (default {low:g},{high:g})")
    parser.add_argument("--doa-grid", type=positive_int, default=30, metavar="N",
                        help="grid of the DoA maps of the chosen gain sets (default 30)")
    parser.add_argument("--doa-candidates", type=positive_int, default=16, metavar="N",
                        help="other feasible gain sets screened for the widest DoA (default 16)")
    parser.add_argument("--doa-screen-grid", type=positive_int, default=12, metavar="N",
                        help="grid of the screening maps (default 12)")
    parser.add_argument("--limits", type=limits_list, default=DEFAULT_TORQUE_LIMITS, metavar="L1,L2,...",
                        help="torque limits of the saturation study [N·m], inf for none")
    add_common(parser)


def run(args: argparse.Namespace) -> int:
    from qtoolkit.studies.batch.distributed import Runner
    from qtoolkit.studies.batch.doa import default_settings
    from qtoolkit.studies.batch.study import format_table, write_outputs
    from qtoolkit.studies.batch.tune import TuneStudy, run_gain_search, run_saturation_study, tune_claims

    settings = default_settings(step=args.step, duration=args.duration)
    ranges = (args.k1_range, args.k2_range, args.k3_range, args.k4_range)
    with Runner(scheduler=args.scheduler, progress=not args.no_progress) as runner:
        search = run_gain_search(samples=args.samples, seed=args.seed, angles=args.angles, ranges=ranges,
                                 settings=settings, doa_grid=args.doa_grid, doa_candidates=args.doa_candidates,
                                 doa_screen_grid=args.doa_screen_grid, runner=runner)
        saturation = run_saturation_study(limits=args.limits, settings=settings, runner=runner)
    study = TuneStudy(search=search, saturation=saturation, claims=tune_claims(search, saturation))
    written = []
    if args.out:
        arrays = {**{f"search_{key}": value for key, value in search.arrays().items()},
                  **{f"saturation_{key}": value for key, value in saturation.arrays().items()}}
        written = write_outputs(args.out, arrays=arrays, figures=study.figures(), stem="tune",
                                figure_format=args.figure_format)
    if args.json:
        print_json({**study.as_dict(), "seed": args.seed, "written": [str(path) for path in written]})
        return 0
    print(format_table(("quantity", "value"), search.summary_rows()))
    print("\nPareto front:")
    print(format_table(search.PARETO_HEADER, search.pareto_rows()))
    print("\nchosen gain sets:")
    print(format_table(search.CHOSEN_HEADER, search.chosen_rows()))
    print("\nsaturation study (swings up?):")
    print(format_table(saturation.header(), saturation.rows()))
    print("\nclaims:")
    print(format_table(("claim", "verdict", "reason"), [(c.id, c.verdict, c.reason) for c in study.claims]))
    for path in written:
        print(f"wrote {path}")
    return 0

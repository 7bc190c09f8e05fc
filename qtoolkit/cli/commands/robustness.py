"""``qtoolkit robustness``: success rates of the quotient and Spong controllers, designed on the
nominal Table I model, on perturbed plants, with noise, delay and a torque limit (RealAIGym style).

Exit codes: 0 done, 2 bad input (an empty range, zero repeats, an unreachable scheduler), 130 interrupted.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import positive_int
from qtoolkit.cli.commands._batch_arguments import add_common, interval, print_json

NAME = "robustness"
HELP = "robustness of the quotient and Spong controllers to model errors, noise, delay and torque limits"
ORDER = 62


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--repeats N] [--scale-range LO,HI] [--scale-levels N] [--quick]`` plus the common options."""
    parser.add_argument("--repeats", type=positive_int, default=8, metavar="N",
                        help="runs per level: the hanging state and N-1 seeded offsets around it (default 8)")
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

    from qtoolkit.studies.batch.distributed import Runner
    from qtoolkit.studies.batch.robustness import default_perturbations, run_robustness_study
    from qtoolkit.studies.batch.study import check_range, format_table, write_outputs

    perturbations = default_perturbations(quick=args.quick)
    if args.scale_range is not None:
        low, high = check_range("the scale range", *args.scale_range)
        if low <= 0:
            from qtoolkit.core.errors import InputError

            raise InputError(f"scale factors must be positive, got the range [{low:g}, {high:g}]")
        scales = tuple(sorted(set(np.round(np.linspace(low, high, args.scale_levels), 10).tolist()) | {1.0}))
        perturbations = tuple(replace(p, levels=scales) if p.kind == "scale" else p for p in perturbations)
    with Runner(scheduler=args.scheduler, progress=not args.no_progress) as runner:
        study = run_robustness_study(repeats=args.repeats, seed=args.seed, perturbations=perturbations,
                                     step=args.step, duration=args.duration, runner=runner)
    written = []
    if args.out:
        written = write_outputs(args.out, arrays=study.arrays(), figures={"success_rates": study.figure()},
                                stem="robustness", figure_format=args.figure_format)
    if args.json:
        print_json({**study.as_dict(), "written": [str(path) for path in written]})
        return 0
    print(f"criterion: {study.settings.criterion()}; {study.repeats} runs per level, seed {study.seed}")
    print(format_table(study.header(), study.rows()))
    print("\nrobustness score (mean success over the levels that change the closed loop):")
    print(format_table(("controller", "score"), study.score_rows()))
    for path in written:
        print(f"wrote {path}")
    return 0

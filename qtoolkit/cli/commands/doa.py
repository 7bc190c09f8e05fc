"""``qtoolkit doa``: the domain of attraction of one controller over a slice of initial states.

Exit codes: 0 done (the map is a finding, whatever it shows), 2 bad input (a grid of zero size, an
empty range, an unreachable scheduler, ...), 130 interrupted (nothing written).
"""

from __future__ import annotations

import argparse
import math

from qtoolkit.cli.commands._arguments import float_list
from qtoolkit.cli.commands._batch_arguments import add_common, axes_pair, grid_size, interval, print_json

NAME = "doa"
HELP = "domain-of-attraction map of the quotient or Spong controller (batch simulation, Dask optional)"
ORDER = 60


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--controller quotient|spong] [--angles A] [--gains K] [--grid N[,M]] [--axes xi,xj] [--range-a LO,HI]
    [--range-b LO,HI] [--fixed X1,X2,X3,X4] [--equilibria/--no-equilibria]`` plus the common options."""
    parser.add_argument("--controller", choices=("quotient", "spong"), default="quotient",
                        help="the quotient law (default) or Drake's energy swing-up re-implemented on Table I")
    parser.add_argument("--angles", choices=("unwrapped", "wrapped"),
                        help="angle treatment of the quotient law (default unwrapped)")
    parser.add_argument("--gains", type=float_list(4, name="gains"), metavar="K1,K2,K3,K4",
                        help="quotient gains (default the paper's 10,1,1,1)")
    parser.add_argument("--grid", type=grid_size, default=(100, 100), metavar="N[,M]",
                        help="grid points along the two axes (default 100)")
    parser.add_argument("--axes", type=axes_pair, default=(0, 1), metavar="xi,xj",
                        help="the two state components varied (default x1,x2)")
    parser.add_argument("--range-a", type=interval, default=(-math.pi, math.pi), metavar="LO,HI",
                        help="range of the first axis (default -pi,pi; write --range-a=-1,1 for a negative LO)")
    parser.add_argument("--range-b", type=interval, default=(-math.pi, math.pi), metavar="LO,HI",
                        help="range of the second axis (default -pi,pi; write --range-b=-1,1 for a negative LO)")
    parser.add_argument("--fixed", type=float_list(4, name="fixed"), default=[0.0, 0.0, 0.0, 0.0],
                        metavar="X1,X2,X3,X4", help="the other components (paper convention; default all 0)")
    parser.add_argument("--no-equilibria", action="store_true",
                        help="do not search for the closed-loop equilibria where failed runs end")
    add_common(parser)


def run(args: argparse.Namespace) -> int:
    from qtoolkit.studies.batch.distributed import Runner
    from qtoolkit.studies.batch.doa import ControllerChoice, StateSlice, default_settings, doa_map
    from qtoolkit.studies.batch.study import format_table, write_outputs

    from qtoolkit.core.errors import InputError

    if args.controller == "spong":
        if args.angles is not None or args.gains is not None:
            raise InputError("--angles and --gains belong to the quotient controller, not to --controller spong")
        controller = ControllerChoice.spong()
    else:
        controller = ControllerChoice.quotient(args.angles or "unwrapped", args.gains or (10.0, 1.0, 1.0, 1.0))
    state_slice = StateSlice(axes=args.axes, ranges=(args.range_a, args.range_b), sizes=args.grid,
                             fixed=tuple(args.fixed))
    settings = default_settings(step=args.step, duration=args.duration)
    with Runner(scheduler=args.scheduler, progress=not args.no_progress) as runner:
        result = doa_map(controller=controller, state_slice=state_slice, settings=settings, runner=runner,
                         find_equilibria=not args.no_equilibria)
    written = []
    if args.out:
        stem = f"doa_{controller.family}"
        written = write_outputs(args.out, arrays=result.arrays(), figures={"map": result.figure()}, stem=stem,
                                figure_format=args.figure_format)
    if args.json:
        print_json({**result.as_dict(), "seed": args.seed, "written": [str(path) for path in written]})
        return 0
    print(format_table(("quantity", "value"), result.summary_rows()))
    if result.equilibria:
        print()
        print("closed-loop equilibria where failed runs end:")
        rows = [(f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state),
                 f"{equilibrium.torque:.4g}", equilibrium.classification, str(equilibrium.runs))
                for number, equilibrium in enumerate(result.equilibria, start=1)]
        print(format_table(("", "x* (paper, unwrapped)", "u* [N·m]", "classification", "runs"), rows))
    for path in written:
        print(f"wrote {path}")
    return 0

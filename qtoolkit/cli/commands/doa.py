"""``qtoolkit doa``: the domain of attraction of one controller over a slice of initial states.

Exit codes: 0 done (the map is a finding, whatever it shows), 1 the Dask cluster was lost mid-run,
2 bad input (a grid of zero size, an empty range, a map past the work or memory limit, an unwritable
``--out``, a malformed or unreachable scheduler, ...), 130 interrupted (nothing written).
"""

from __future__ import annotations

import argparse
import math

from qtoolkit.cli.commands._arguments import float_list, positive_int
from qtoolkit.cli.commands._batch_arguments import (
    add_common, axes_pair, budget, check_out, finish, grid_size, interval, runner,
)

NAME = "doa"
HELP = "domain-of-attraction map of the quotient or Spong controller (batch simulation, Dask optional)"
ORDER = 60

__all__ = ["FIGURE_NAMES", "HELP", "NAME", "ORDER", "add_arguments", "run"]

#: The figures written to ``--out`` (:func:`qtoolkit.studies.batch.figures.doa_map_figure`), checked before computing.
FIGURE_NAMES = ("map",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--controller quotient|spong] [--angles A] [--gains K] [--grid N[,M]] [--axes xi,xj] [--range-a LO,HI]
    [--range-b LO,HI] [--fixed X1,X2,X3,X4] [--no-equilibria] [--halving-cells N]`` plus the common options."""
    parser.add_argument("--controller", choices=("quotient", "spong"), default="quotient",
                        help="the quotient law (default) or Drake's energy swing-up re-implemented on Table I")
    parser.add_argument("--angles", choices=("unwrapped", "wrapped"),
                        help="angle treatment of the quotient law (default unwrapped)")
    parser.add_argument("--gains", type=float_list(4, name="gains"), metavar="K1,K2,K3,K4",
                        help="quotient gains (default the paper's 10,1,1,1)")
    parser.add_argument("--grid", type=grid_size, default=(100, 100), metavar="N[,M]",
                        help="grid points along the two axes (default 100); N×M runs of duration/step steps each, "
                             "refused before starting past --max-work or --max-memory")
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
    from qtoolkit.studies.batch.doa import CHAOTIC_CHANGE, HALVING_CELLS

    parser.add_argument("--halving-cells", type=positive_int, default=HALVING_CELLS, metavar="N",
                        help=f"cells of the map run again at h/2, every s-th along each axis (default {HALVING_CELLS}): "
                             f"the fraction's step check; a map whose verdicts change at more than "
                             f"{100 * CHAOTIC_CHANGE:g} %% of them is marked chaotic (no domain of attraction)")
    add_common(parser)


def run(args: argparse.Namespace) -> int:
    from qtoolkit.control.registry import choice_from_name
    from qtoolkit.core.errors import InputError
    from qtoolkit.studies.batch import tables
    from qtoolkit.studies.batch.doa import StateSlice, doa_map, doa_map_estimate
    from qtoolkit.studies.batch.figures import doa_map_figure
    from qtoolkit.studies.batch.study import default_settings, memory_guard

    if args.controller == "spong" and (args.angles is not None or args.gains is not None):
        raise InputError("--angles and --gains belong to the quotient controller, not to --controller spong")
    controller = choice_from_name(args.controller, gains=args.gains, angles=args.angles)
    state_slice = StateSlice(axes=args.axes, ranges=(args.range_a, args.range_b), sizes=args.grid,
                             fixed=tuple(args.fixed))
    study_budget = budget(args)
    estimate = study_budget.check(doa_map_estimate(state_slice.sizes, step=args.step, duration=args.duration,
                                                   halving_cells=args.halving_cells), "domain-of-attraction map")
    stem = f"doa_{controller.family}"
    check_out(args, stem=stem, figure_names=FIGURE_NAMES)
    settings = default_settings(step=args.step, duration=args.duration)
    with memory_guard(estimate), runner(args) as batch_runner:
        result = doa_map(controller=controller, state_slice=state_slice, settings=settings, runner=batch_runner,
                         find_equilibria=not args.no_equilibria, budget=study_budget, halving_cells=args.halving_cells)

    def text() -> str:
        lines = [tables.format_table(tables.QUANTITY_HEADER, tables.map_rows(result))]
        if result.equilibria:
            lines += ["", "closed-loop equilibria where failed runs end:",
                      tables.format_table(tables.MAP_EQUILIBRIUM_HEADER, tables.map_equilibrium_rows(result))]
        return "\n".join(lines)

    return finish(args, stem=stem,
                  outputs=lambda: (result.arrays(), {"map": doa_map_figure(result)}),
                  record={**result.as_dict(), "seed": args.seed}, text=text)

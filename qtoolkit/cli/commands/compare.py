"""``qtoolkit compare``: the quotient controller against Drake's energy swing-up (Spong).

Runs :func:`qtoolkit.studies.comparison.runner.run_comparison` (every run in a Drake diagram, cross-validated
with solve_ivp) and prints the table, or with ``--json`` a JSON list of row objects. One progress
line per run goes to stderr. Exit codes: 0 when the comparison ran (a controller that fails to
swing up is a finding in the table), 2 on bad input.

The work is estimated before any run: each horizon is at most
:data:`qtoolkit.sim.simulation.MAX_DURATION`, each initial state within the divergence bound, and
the runs together at most :data:`MAX_SIMULATED_TIME` seconds of simulated time.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import float_list, positive_float, positive_int

__all__ = ["HELP", "MAX_SIMULATED_TIME", "NAME", "ORDER", "add_arguments", "run"]

NAME = "compare"
HELP = "compare the quotient controller with Drake's energy swing-up (Spong) on Table I and Drake's plants"
ORDER = 52

#: Most simulated time of one comparison, summed over its runs [s]: the default comparison is 75
#: runs × 30 s = 2250 s (its Drake runs alone took 145 s on one core here); 1e4 s allows about
#: four times that: the default runs at 130 s each, or the 1000 s horizon limit for 10 runs.
MAX_SIMULATED_TIME = 10_000.0


def _name_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--duration T] [--plants A,B] [--controllers A,B] [--torque-limits U1,U2]
    [--limited-plants A,B] [--x0 X1,X2,X3,X4 ...] [--workers N] [--figures DIR] [--json]``."""
    from qtoolkit.control.registry import CONTROLLER_NAMES
    from qtoolkit.sim.simulation import DIVERGENCE_BOUND, MAX_DURATION
    from qtoolkit.studies.comparison.plan import COMPARISON_PLANTS, DEFAULT_DURATION, LIMITED_PLANTS, QUOTIENT_TORQUE_LIMITS

    parser.add_argument("--duration", type=positive_float, default=DEFAULT_DURATION, metavar="T",
                        help=f"simulated time of each run [s] (default {DEFAULT_DURATION:g}, at most {MAX_DURATION:g}; "
                        f"all runs together at most {MAX_SIMULATED_TIME:g} s)")
    parser.add_argument("--plants", type=_name_list, default=list(COMPARISON_PLANTS), metavar="A,B",
                        help=f"plants to run on (default {','.join(COMPARISON_PLANTS)})")
    parser.add_argument("--controllers", type=_name_list, default=list(CONTROLLER_NAMES),
                        metavar="A,B", help="controller kinds: quotient (unwrapped, wrapped and torque-limited), "
                        "spong (the re-implementation), drake_spong (Drake's own); default all three")
    parser.add_argument("--torque-limits", type=float_list(name="--torque-limits"),
                        default=list(QUOTIENT_TORQUE_LIMITS), metavar="U1,U2",
                        help="torque limits [N·m] for the extra quotient runs (default "
                        f"{','.join(f'{limit:g}' for limit in QUOTIENT_TORQUE_LIMITS)})")
    parser.add_argument("--limited-plants", type=_name_list, default=list(LIMITED_PLANTS), metavar="A,B",
                        help="plants on which the torque-limited quotient runs are made (default "
                        f"{','.join(LIMITED_PLANTS)})")
    parser.add_argument("--x0", type=float_list(4, name="--x0"), action="append", metavar="X1,X2,X3,X4",
                        help="an initial state in the paper's coordinates, instead of the default ones "
                        f"(the paper's three and Drake's two), each component within ±{DIVERGENCE_BOUND:g}; repeatable")
    parser.add_argument("--workers", type=positive_int, default=1, metavar="N",
                        help="processes to spread the runs over (default 1)")
    parser.add_argument("--figures", metavar="DIR", help="also write the comparison figures (SVG) to DIR")
    parser.add_argument("--json", action="store_true", help="print a JSON list of row objects instead of the table")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from qtoolkit.control.registry import CONTROLLER_NAMES
    from qtoolkit.core.errors import InputError
    from qtoolkit.core.files import check_writable_directory
    from qtoolkit.studies.comparison.figures import comparison_figures, write_figures
    from qtoolkit.sim.simulation import check_initial_state, check_run_size
    from qtoolkit.studies.comparison.plan import COMPARISON_MAX_STEP, comparison_initial_states, default_controllers
    from qtoolkit.studies.comparison.runner import run_comparison
    from qtoolkit.studies.comparison.text import format_table

    if any(limit <= 0 for limit in args.torque_limits):
        raise InputError(f"--torque-limits must be positive, got {args.torque_limits}")
    unknown = sorted(set(args.controllers) - set(CONTROLLER_NAMES))
    if unknown:
        raise InputError(f"unknown controller(s) {', '.join(unknown)}; expected some of {', '.join(CONTROLLER_NAMES)}")
    controllers = [choice for choice in default_controllers(torque_limits=args.torque_limits)
                   if choice.name in args.controllers]
    for x0 in args.x0 or []:
        check_initial_state(x0, name="--x0")
    check_run_size(duration=args.duration, max_step=COMPARISON_MAX_STEP)
    _check_total_work(args, controllers, state_count=len(args.x0) if args.x0 else len(comparison_initial_states()))
    if args.figures is not None:
        check_writable_directory(args.figures)
    initial_states = None
    if args.x0:
        initial_states = {f"x0 = ({', '.join(f'{value:g}' for value in x0)})": x0 for x0 in args.x0}
    result = run_comparison(duration=args.duration, plants=args.plants, initial_states=initial_states,
                            controllers=controllers, limited_plants=args.limited_plants, workers=args.workers,
                            progress=lambda line: print(line, file=sys.stderr, flush=True))
    if args.figures is not None:
        for path in write_figures(comparison_figures(result), args.figures):
            print(f"wrote {path}", file=sys.stderr)
    print(json.dumps(result.table_rows(), indent=2, allow_nan=False) if args.json else format_table(result))
    return 0


def _check_total_work(args: argparse.Namespace, controllers, *, state_count: int) -> None:
    """Refuse a comparison whose runs together exceed :data:`MAX_SIMULATED_TIME` (counted as
    :func:`qtoolkit.studies.comparison.runner.run_comparison` makes its cases)."""
    from qtoolkit.core.errors import InputError

    runs = state_count * sum(1 for plant in args.plants for choice in controllers
                             if choice.torque_limit is None or plant in args.limited_plants)
    total = runs * args.duration
    if total > MAX_SIMULATED_TIME:
        raise InputError(f"{runs} runs × {args.duration:g} s is {total:.3g} s of simulated time, more than the limit "
                         f"of {MAX_SIMULATED_TIME:g} s for one comparison")

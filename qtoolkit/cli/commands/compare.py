"""``qtoolkit compare``: the quotient controller against Drake's energy swing-up (Spong).

Runs :func:`qtoolkit.studies.comparison.runner.run_comparison` (every run in a Drake diagram, cross-validated
with solve_ivp) and prints the table, or with ``--json`` a JSON list of row objects. One progress
line per run goes to stderr. The runs are spread over every available core by default. With
``spong_tuned`` among the controllers (the default), the Spong controller tuned for Table I
(:mod:`qtoolkit.studies.comparison.tuned_spong`, a few seconds of batch runs) joins the runs on
the table1 plant. Exit codes: 0 when the comparison ran (a controller that fails to swing up is a
finding in the table), 2 on bad input, 130 (Ctrl-C) or 143 (SIGTERM) after printing the table (or
JSON list) of the runs already finished.

The work is estimated before any run: each horizon is at most
:data:`qtoolkit.sim.simulation.MAX_DURATION`, each initial state within the divergence bound, and
the runs together at most :data:`MAX_SIMULATED_TIME` seconds of simulated time.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import float_list, positive_float, positive_int

__all__ = ["HELP", "MAX_SIMULATED_TIME", "NAME", "ORDER", "TUNED_PLANT", "TUNED_SPONG", "add_arguments", "controller_names",
           "run"]

NAME = "compare"
HELP = "compare the quotient controller with Drake's energy swing-up (Spong) on Table I and Drake's plants"
ORDER = 52

#: The controller names of ``--controllers``: the registry's, and the Spong controller tuned for Table I.
TUNED_SPONG = "spong_tuned"
#: The plant the tuned Spong controller is tuned for (and run on).
TUNED_PLANT = "table1"

#: Most simulated time of one comparison, summed over its runs [s]: the default comparison is 80
#: runs × 30 s = 2400 s (75 of them took 145 s of Drake runs on one core here); 1e4 s allows about
#: four times that: the default runs at 125 s each, or the 1000 s horizon limit for 10 runs.
MAX_SIMULATED_TIME = 10_000.0


def _name_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def controller_names() -> tuple[str, ...]:
    """Every name ``--controllers`` takes, in table order."""
    from qtoolkit.control.registry import CONTROLLER_NAMES

    names = list(CONTROLLER_NAMES)
    names.insert(names.index("spong") + 1, TUNED_SPONG)
    return tuple(names)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--duration T] [--plants A,B] [--controllers A,B] [--torque-limits U1,U2]
    [--limited-plants A,B] [--x0 X1,X2,X3,X4 ...] [--workers N] [--figures DIR] [--json]``."""
    from qtoolkit.sim.simulation import DIVERGENCE_BOUND, MAX_DURATION
    from qtoolkit.core.processes import available_cores
    from qtoolkit.studies.comparison.plan import COMPARISON_PLANTS, DEFAULT_DURATION, LIMITED_PLANTS, QUOTIENT_TORQUE_LIMITS

    parser.add_argument("--duration", type=positive_float, default=DEFAULT_DURATION, metavar="T",
                        help=f"simulated time of each run [s] (default {DEFAULT_DURATION:g}, at most {MAX_DURATION:g}; "
                        f"all runs together at most {MAX_SIMULATED_TIME:g} s)")
    parser.add_argument("--plants", type=_name_list, default=list(COMPARISON_PLANTS), metavar="A,B",
                        help=f"plants to run on (default {','.join(COMPARISON_PLANTS)})")
    parser.add_argument("--controllers", type=_name_list, default=list(controller_names()),
                        metavar="A,B", help="controller kinds: quotient (unwrapped, wrapped and torque-limited), "
                        f"spong (the re-implementation, Drake's gains), {TUNED_SPONG} (the re-implementation tuned "
                        f"for Table I by a seeded batch search, run on {TUNED_PLANT} only), drake_spong (Drake's own); "
                        "default all four")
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
    cores = available_cores()
    parser.add_argument("--workers", type=positive_int, default=cores, metavar="N",
                        help=f"processes to spread the runs over (default: every available core, here {cores})")
    parser.add_argument("--figures", metavar="DIR", help="also write the comparison figures (SVG) to DIR")
    parser.add_argument("--json", action="store_true", help="print a JSON list of row objects instead of the table")
    parser.epilog = ("Ctrl-C (or SIGTERM) stops the comparison and prints the table, or the JSON list, of the runs "
                     "already finished (exit code 130, or 143).")


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from qtoolkit.core.errors import InputError
    from qtoolkit.core.files import check_writable_directory
    from qtoolkit.studies.comparison.figures import comparison_figures, write_figures
    from qtoolkit.sim.simulation import check_initial_state, check_run_size
    from qtoolkit.studies.comparison.plan import COMPARISON_MAX_STEP, comparison_initial_states, default_controllers
    from qtoolkit.studies.comparison.runner import run_comparison
    from qtoolkit.studies.comparison.text import format_table

    if any(limit <= 0 for limit in args.torque_limits):
        raise InputError(f"--torque-limits must be positive, got {args.torque_limits}")
    names = controller_names()
    unknown = sorted(set(args.controllers) - set(names))
    if unknown:
        raise InputError(f"unknown controller(s) {', '.join(unknown)}; expected some of {', '.join(names)}")
    controllers = [choice for choice in default_controllers(torque_limits=args.torque_limits)
                   if _kind(choice) in args.controllers]
    tuned = TUNED_SPONG in args.controllers and TUNED_PLANT in args.plants
    for x0 in args.x0 or []:
        check_initial_state(x0, name="--x0")
    check_run_size(duration=args.duration, max_step=COMPARISON_MAX_STEP)
    _check_total_work(args, controllers, state_count=len(args.x0) if args.x0 else len(comparison_initial_states()),
                      tuned=tuned)
    if args.figures is not None:
        check_writable_directory(args.figures)
    initial_states = None
    if args.x0:
        initial_states = {f"x0 = ({', '.join(f'{value:g}' for value in x0)})": x0 for x0 in args.x0}

    def say(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if tuned:
        from qtoolkit.studies.comparison.tuned_spong import tuned_spong_choice

        say(f"tuning the Spong controller for {TUNED_PLANT} (seeded batch search)")
        tuned_choice, tuning = tuned_spong_choice(TUNED_PLANT)
        say(f"tuned in {tuning.wall_time:.1f} s: {tuned_choice.long_label}; {tuning.chosen_successes[0]} of "
            f"{tuning.state_count} criterion states swung up (Drake's gains: {tuning.drake_successes})")
        controllers = [choice for choice in default_controllers(torque_limits=args.torque_limits, tuned=tuned_choice)
                       if _kind(choice) in args.controllers]

    def show(result) -> None:
        print(json.dumps(result.table_rows(), indent=2, allow_nan=False) if args.json else format_table(result),
              flush=True)

    def keep_finished(result) -> None:
        say(f"interrupted: printing the {len(result.rows)} of {result.planned_runs} runs already finished")
        show(result)

    result = run_comparison(duration=args.duration, plants=args.plants, initial_states=initial_states,
                            controllers=controllers, limited_plants=args.limited_plants, workers=args.workers,
                            progress=say, on_interrupt=keep_finished)
    if args.figures is not None:
        for path in write_figures(comparison_figures(result), args.figures):
            say(f"wrote {path}")
    show(result)
    return 0


def _kind(choice) -> str:
    """The ``--controllers`` name of a controller choice."""
    return TUNED_SPONG if choice.name == "spong" and choice.tuned_for is not None else choice.name


def _check_total_work(args: argparse.Namespace, controllers, *, state_count: int, tuned: bool) -> None:
    """Refuse a comparison whose runs together exceed :data:`MAX_SIMULATED_TIME` (counted as
    :func:`qtoolkit.studies.comparison.runner.run_comparison` makes its cases)."""
    from qtoolkit.core.errors import InputError

    runs = state_count * (sum(1 for plant in args.plants for choice in controllers
                              if choice.torque_limit is None or plant in args.limited_plants) + int(tuned))
    total = runs * args.duration
    if total > MAX_SIMULATED_TIME:
        raise InputError(f"{runs} runs × {args.duration:g} s is {total:.3g} s of simulated time, more than the limit "
                         f"of {MAX_SIMULATED_TIME:g} s for one comparison")

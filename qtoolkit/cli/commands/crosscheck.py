"""``qtoolkit crosscheck``: the paper's Section II and the derived model against Pinocchio and Drake.

Exit codes: 0 when the derived model agrees with every reference (printed disagreements are
findings, reported in the output), 1 when the derived model disagrees with a reference (for
example a URDF outside the paper's model class), 2 on bad input (including ``--samples`` above
:data:`qtoolkit.core.sampling.MAX_SAMPLES`, refused before any work).
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

__all__ = ["HELP", "NAME", "ORDER", "SECONDS_PER_SAMPLE", "add_arguments", "run"]

#: Wall time per sampled state [s] of the cross-check on this project's 2-core machine (1e5 states:
#: 38 s), to say in the refusal what a count above the limit would cost.
SECONDS_PER_SAMPLE = 3.6e-4

NAME = "crosscheck"
HELP = "cross-check the paper's printed model and the derived model against Pinocchio and Drake"
ORDER = 10


def _robot_choices() -> str:
    """The named robots of :data:`qtoolkit.robots.registry.ROBOTS`, each alias after its robot."""
    from qtoolkit.robots.registry import ROBOT_ALIASES, ROBOTS

    aliases = {robot: alias for alias, robot in ROBOT_ALIASES.items()}
    return ", ".join(f"{name} (alias {aliases[name]})" if name in aliases else name for name in ROBOTS)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``[--urdf PATH | --robot NAME] [--samples N] [--seed S] [--json]``."""
    from qtoolkit.checks.crosscheck import DEFAULT_SAMPLES, DEFAULT_SEED
    from qtoolkit.core.sampling import MAX_SAMPLES

    source = parser.add_mutually_exclusive_group()
    source.add_argument("--urdf", metavar="PATH", help="a planar two-link acrobot URDF")
    source.add_argument("--robot", metavar="NAME",
                        help=f"a named robot: {_robot_choices()} (default: bundled)")
    parser.add_argument("--samples", type=positive_int, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"random states (default {DEFAULT_SAMPLES}); at most {MAX_SAMPLES} "
                             f"({MAX_SAMPLES * SECONDS_PER_SAMPLE:.0f} s on 2 cores)")
    parser.add_argument("--seed", type=non_negative_int, default=DEFAULT_SEED, metavar="S",
                        help=f"random seed (default {DEFAULT_SEED})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    """Run the cross-check and print its table or its JSON; see the module docstring for exit codes."""
    import json

    from qtoolkit.cli.commands._progress import stage_printer
    from qtoolkit.core.sampling import MAX_SAMPLES, check_sample_request

    check_sample_request(args.samples, args.seed, limit=MAX_SAMPLES, seconds_per_sample=SECONDS_PER_SAMPLE)
    from qtoolkit.checks.crosscheck import format_crosscheck_table, result_json_ready, run_crosscheck

    result = run_crosscheck(args.urdf, robot=args.robot, samples=args.samples, seed=args.seed,
                            progress=stage_printer(args.samples * SECONDS_PER_SAMPLE))
    if args.json:
        print(json.dumps(result_json_ready(result), indent=2, allow_nan=False))
    else:
        print(format_crosscheck_table(result))
    return result.exit_code

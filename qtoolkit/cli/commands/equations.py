"""``qtoolkit equations``: check every printed equation of Section III against the dynamics."""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "equations"
HELP = "check Section III of the paper equation by equation (forward sweep, ζ, y3d) against the dynamics"
ORDER = 30


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=positive_int, default=200,
                        help="random states per numeric comparison (default 200)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of the random states (default 0)")
    parser.add_argument("--json", action="store_true",
                        help='print {"equations": [...], "self_consistency": {...}} as JSON, not a table')


def run(args: argparse.Namespace) -> int:
    from qtoolkit.checks.equations import format_table, run_equation_checks
    from qtoolkit.core.errors import ComputationFailed

    report = run_equation_checks(samples=args.samples, seed=args.seed)
    print(report.to_json() if args.json else format_table(report))
    if not report.self_consistent:
        failed = [check.name for check in report.self_consistency if not check.passed]
        raise ComputationFailed(
            f"the toolkit's recomputed sweep failed its self-consistency checks: {', '.join(failed)}"
        )
    return 0

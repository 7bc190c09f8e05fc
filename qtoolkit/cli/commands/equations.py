"""``qtoolkit equations``: check every printed equation of Section III against the dynamics.

``--samples`` above :data:`qtoolkit.core.sampling.MAX_SAMPLES` is refused before any work (exit code 2).
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

__all__ = ["HELP", "NAME", "ORDER", "SECONDS_PER_SAMPLE", "add_arguments", "run"]

#: Wall time per sampled state [s] of the equation checks on this project's 2-core machine (1e5
#: states: 6 s, after 3 s of set-up), to say in the refusal what a count above the limit would cost.
SECONDS_PER_SAMPLE = 3e-5

NAME = "equations"
HELP = "check Section III of the paper equation by equation (forward sweep, ζ, y3d) against the dynamics"
ORDER = 30


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from qtoolkit.core.sampling import MAX_SAMPLES

    parser.add_argument("--samples", type=positive_int, default=200,
                        help=f"random states per numeric comparison (default 200, at most {MAX_SAMPLES})")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of the random states (default 0)")
    parser.add_argument("--json", action="store_true",
                        help='print {"equations": [...], "self_consistency": {...}} as JSON, not a table')


def run(args: argparse.Namespace) -> int:
    from qtoolkit.core.sampling import MAX_SAMPLES, check_sample_request

    check_sample_request(args.samples, args.seed, limit=MAX_SAMPLES, seconds_per_sample=SECONDS_PER_SAMPLE)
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

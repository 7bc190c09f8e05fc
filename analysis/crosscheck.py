"""Cross-check the paper's Section II and the derived acrobot model against Pinocchio and Drake.

A thin script over :func:`qtoolkit.checks.crosscheck.run_crosscheck` (the same study as
``qtoolkit crosscheck``); by default it runs every named robot in turn and prints each table.

    python analysis/crosscheck.py                      # all named robots, 1000 samples each
    python analysis/crosscheck.py --robot bundled --samples 200
"""

from __future__ import annotations

import argparse
import sys

from qtoolkit.checks.crosscheck import (
    DEFAULT_SAMPLES,
    DEFAULT_SEED,
    format_crosscheck_table,
    run_crosscheck,
)
from qtoolkit.core.errors import InputError
from qtoolkit.robots.registry import ROBOTS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="append", choices=sorted(ROBOTS), help="robot(s) to check (default: all)")
    parser.add_argument("--samples", type=int, default=DEFAULT_SAMPLES)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    worst = 0
    for robot in args.robot or list(ROBOTS):
        try:
            result = run_crosscheck(robot=robot, samples=args.samples, seed=args.seed)
        except InputError as error:
            print(f"crosscheck: error: {error}", file=sys.stderr)
            return 2
        print(format_crosscheck_table(result))
        print()
        worst = max(worst, result.exit_code)
    return worst


if __name__ == "__main__":
    raise SystemExit(main())

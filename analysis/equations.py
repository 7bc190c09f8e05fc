"""Section III equation by equation: print the table, optionally write the JSON (atomically).

    .venv/bin/python analysis/equations.py [--samples N] [--seed S]
        [--params table1|drake-undamped] [--json-out PATH]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qtoolkit.checks.equations import format_table, run_equation_checks
from qtoolkit.core.files import write_atomically
from qtoolkit.core.params import AcrobotParams

PARAMETER_SETS = {
    "table1": AcrobotParams.table1,
    "drake-undamped": lambda: AcrobotParams.drake_default().replace(b1=0.0, b2=0.0),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--params", choices=sorted(PARAMETER_SETS), default="table1")
    parser.add_argument("--json-out", type=Path, default=None, help="also write the JSON report here")
    args = parser.parse_args(argv)
    report = run_equation_checks(samples=args.samples, seed=args.seed, params=PARAMETER_SETS[args.params]())
    print(format_table(report))
    if args.json_out is not None:
        args.json_out.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(args.json_out, report.to_json())
    return 0 if report.self_consistent else 1


if __name__ == "__main__":
    sys.exit(main())

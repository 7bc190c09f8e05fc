"""``qtoolkit check FILE``: a derivation file's equations of motion against Pinocchio, Drake and MuJoCo.

``qtoolkit check --template KIND`` prints a commented starting file instead. Exit codes: 0 when
the check ran (a derivation that is wrong, a claim that fails: findings, reported in the
output), 1 when the engines disagree with each other (the toolkit is at fault) or a claim's run
diverged (its partial figures are in the output), 2 on a bad file or bad arguments.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "check"
HELP = "check a derivation file (TOML) against Pinocchio, Drake and MuJoCo, and locate its mistakes"
ORDER = 5
#: The kinds ``--template`` writes a starting file for.
TEMPLATE_KINDS = ("acrobot", "pendubot", "cartpole")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``FILE [--samples N] [--seed S] [--no-claims] [--report OUT.pdf] [--json]`` or ``--template KIND``."""
    from qtoolkit.checks.derivation_check import DEFAULT_SAMPLES, DEFAULT_SEED, MAX_SAMPLES

    parser.add_argument("file", nargs="?", metavar="FILE", help="the derivation file (TOML; see the README)")
    parser.add_argument("--template", choices=TEMPLATE_KINDS, metavar="KIND",
                        help=f"print a commented starting file for {', '.join(TEMPLATE_KINDS)} and exit")
    parser.add_argument("--samples", type=positive_int, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"random states (default {DEFAULT_SAMPLES}, at most {MAX_SAMPLES})")
    parser.add_argument("--seed", type=non_negative_int, default=DEFAULT_SEED, metavar="S",
                        help=f"random seed (default {DEFAULT_SEED})")
    parser.add_argument("--no-claims", action="store_true",
                        help="check the equations only, not the file's [[claims]] (which may run simulations)")
    parser.add_argument("--report", metavar="OUT.pdf", help="also write the validation report of the file as a PDF")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    """Print the template, or run the check and print its table or JSON."""
    import json
    import sys

    from qtoolkit.core.errors import InputError

    if args.template is not None:
        if args.file is not None:
            raise InputError("give either FILE or --template KIND, not both")
        from qtoolkit.derivations.templates import template_text

        print(template_text(args.template), end="")
        return 0
    if args.file is None:
        raise InputError("give a derivation FILE to check (or --template KIND for a starting file)")
    if args.report is not None:
        from pathlib import Path

        target = Path(args.report)
        if target.suffix.lower() != ".pdf":
            raise InputError(f"--report {args.report}: the report is a PDF; give a path ending in .pdf")
        if not target.parent.is_dir():
            raise InputError(f"--report {args.report}: folder {target.parent} does not exist")
    from qtoolkit.checks.derivation_check import run_check
    from qtoolkit.checks.derivation_display import format_check_table
    from qtoolkit.derivations.document import load_derivation

    # The user named this file on the command line: a `python` controller in it may be imported.
    result = run_check(load_derivation(args.file), samples=args.samples, seed=args.seed, claims=not args.no_claims,
                       allow_python=True)
    if args.json:
        print(json.dumps(result.json_ready(), indent=2, allow_nan=False))
    else:
        print(format_check_table(result))
    if args.report is not None:
        from qtoolkit.core.files import write_atomically
        from qtoolkit.report.derivation_report import derivation_report_pdf

        pdf, pages = derivation_report_pdf(result)
        written = write_atomically(args.report, pdf)
        print(f"wrote {written} ({pages} pages)", file=sys.stderr if args.json else sys.stdout)
    return result.exit_code

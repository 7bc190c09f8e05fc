"""``qtoolkit check FILE``: a derivation file's equations of motion against Pinocchio, Drake and MuJoCo.

``qtoolkit check FILE --doa`` also maps the domain of attraction of a ``reaches`` claim's target
in batch (:mod:`qtoolkit.studies.batch.derivation_doa`).

``qtoolkit check --template KIND`` prints a commented starting file instead. Exit codes: 0 when
the check ran (a derivation that is wrong, a claim that fails: findings, reported in the
output), 1 when the engines disagree with each other (the toolkit is at fault) or a claim's run
diverged (its partial figures are in the output), 2 on a bad file or bad arguments.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_float, positive_int

__all__ = ["HELP", "NAME", "ORDER", "add_arguments", "run"]

NAME = "check"
HELP = "check a derivation file (TOML) against Pinocchio, Drake and MuJoCo, and locate its mistakes"
ORDER = 5
#: The kinds ``--template`` writes a starting file for.
TEMPLATE_KINDS = ("acrobot", "pendubot", "cartpole")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``FILE [--samples N] [--seed S] [--no-claims] [--doa [--grid N] …] [--report OUT.pdf] [--json]`` or ``--template KIND``."""
    from qtoolkit.checks.derivation_check import DEFAULT_SAMPLES, DEFAULT_SEED, MAX_SAMPLES
    from qtoolkit.studies.batch.derivation_doa import (
        DEFAULT_DOA_GRID, DEFAULT_LINEAR_SPAN, MAX_DOA_GRID, MAX_DOA_STATE_STEPS,
    )
    from qtoolkit.studies.batch.study import DEFAULT_STEP

    parser.add_argument("file", nargs="?", metavar="FILE", help="the derivation file (TOML; see the README)")
    parser.add_argument("--template", choices=TEMPLATE_KINDS, metavar="KIND",
                        help=f"print a commented starting file for {', '.join(TEMPLATE_KINDS)} and exit")
    parser.add_argument("--samples", type=positive_int, default=DEFAULT_SAMPLES, metavar="N",
                        help=f"random states (default {DEFAULT_SAMPLES}, at most {MAX_SAMPLES})")
    parser.add_argument("--seed", type=non_negative_int, default=DEFAULT_SEED, metavar="S",
                        help=f"random seed (default {DEFAULT_SEED})")
    parser.add_argument("--no-claims", action="store_true",
                        help="check the equations only, not the file's [[claims]] (which may run simulations)")
    parser.add_argument("--doa", action="store_true",
                        help="also map, in batch, the cells of q1 × q2 from which a `reaches` claim's target is reached "
                             "(the claim's velocities, limit, tolerance and times; step halving and Drake runs check it)")
    parser.add_argument("--claim", metavar="ID", help="the `reaches` claim --doa maps (default: the file's first)")
    parser.add_argument("--grid", type=positive_int, default=DEFAULT_DOA_GRID, metavar="N",
                        help=f"--doa cells per axis (default {DEFAULT_DOA_GRID}, at most {MAX_DOA_GRID}; the work, "
                             f"N² × steps × 3, may be at most {MAX_DOA_STATE_STEPS:.0e} state-steps)")
    parser.add_argument("--step", type=positive_float, default=DEFAULT_STEP, metavar="H",
                        help=f"--doa RK4 step [s] (default {DEFAULT_STEP:g}; the map is redone at H/2 to check it)")
    parser.add_argument("--span", type=positive_float, metavar="W",
                        help="--doa half-width of both axes around the target (default: π for an angle, a full turn; "
                             f"{DEFAULT_LINEAR_SPAN:g} for a length)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="run the --doa batches on a Dask scheduler")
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
    doa_options = [name for name in ("claim", "scheduler", "span") if getattr(args, name) is not None]
    if not args.doa and doa_options:
        raise InputError(f"--{doa_options[0]} belongs to --doa; add --doa")
    if args.report is not None:
        from pathlib import Path

        from qtoolkit.core.files import check_output_file

        target = Path(args.report)
        if target.suffix.lower() != ".pdf":
            raise InputError(f"--report {args.report}: the report is a PDF; give a path ending in .pdf")
        check_output_file(target, "--report")
    from qtoolkit.checks.derivation_check import run_check
    from qtoolkit.checks.derivation_display import format_check_table
    from qtoolkit.derivations.document import load_derivation

    from contextlib import ExitStack

    derivation = load_derivation(args.file)
    maps = []
    with ExitStack() as stack:
        then = None
        if args.doa:  # validated, estimated and connected before the model check runs
            from qtoolkit.studies.batch.derivation_doa import derivation_doa, doa_request
            from qtoolkit.studies.batch.distributed import Runner

            request = doa_request(derivation, claim_id=args.claim, grid=args.grid, step=args.step, span=args.span)
            runner = stack.enter_context(Runner(scheduler=args.scheduler, progress=not args.json))

            def then(_result, context) -> None:
                maps.append(derivation_doa(request, context, seed=args.seed, runner=runner))

        # The user named this file on the command line: a `python` controller in it may be imported.
        result = run_check(derivation, samples=args.samples, seed=args.seed, claims=not args.no_claims,
                           allow_python=True, then=then)
    if args.json:
        data = result.json_ready()
        if maps:
            data["doa"] = maps[0].as_dict()
        print(json.dumps(data, indent=2, allow_nan=False))
    else:
        print(format_check_table(result))
        for line in (maps[0].summary_lines() if maps else []):
            print(line)
    if args.report is not None:
        from qtoolkit.core.files import write_atomically
        from qtoolkit.report.derivation_report import derivation_report_pdf

        pdf, pages = derivation_report_pdf(result, doa=maps[0] if maps else None)
        written = write_atomically(args.report, pdf)
        print(f"wrote {written} ({pages} pages)", file=sys.stderr if args.json else sys.stdout)
    return result.exit_code

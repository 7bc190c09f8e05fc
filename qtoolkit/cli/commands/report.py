"""``qtoolkit report``: build the PDF validation report (the toolkit's main job)."""

from __future__ import annotations

import argparse
from pathlib import Path

from qtoolkit.cli.commands._arguments import non_negative_int

NAME = "report"
HELP = "write the PDF validation report (every number computed during the run)"
ORDER = 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.epilog = ("Ctrl-C (exit code 130) or SIGTERM (143) stops the build at once: nothing is written, an existing "
                     "report is kept, and the figure worker stops with it (also when qtoolkit is killed).")
    parser.add_argument("--out", type=Path, default=Path("reports/out/validation-report.pdf"),
                        help="PDF to write, atomically (default: reports/out/validation-report.pdf)")
    parser.add_argument("--quick", action="store_true",
                        help="the same structure with fewer samples and shorter simulations")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="seed of every random sample (default 0)")
    parser.add_argument("--html", type=Path, metavar="OUT.html",
                        help="also write the report as one self-contained HTML file, with a Meshcat animation of "
                             "each of the paper's runs (no network needed to open it)")


def run(args: argparse.Namespace) -> int:
    from qtoolkit.report.builder import build_report, command_line_of

    build_report(args.out, quick=args.quick, seed=args.seed, command_line=command_line_of(), html=args.html)
    return 0

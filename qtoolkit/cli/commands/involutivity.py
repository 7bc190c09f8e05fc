"""``qtoolkit involutivity``: Δ0 … Δ3 of a system by the exact symbolic and the numeric Lie engines."""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

NAME = "involutivity"
HELP = (
    "Lie-bracket distributions span{g, [f, g], ...}: rank, involutivity and feedback "
    "linearizability of the acrobot, pendubot, cart-pole or a URDF"
)
ORDER = 40

SYSTEM_CHOICES = ("acrobot", "pendubot", "cartpole")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--system",
        choices=SYSTEM_CHOICES,
        help="a named system: its symbolic model and its bundled URDF (default: acrobot)",
    )
    source.add_argument(
        "--urdf",
        metavar="PATH",
        help="a two-DOF serial-chain URDF with one <transmission> (numeric method only)",
    )
    parser.add_argument(
        "--method",
        choices=("symbolic", "numeric", "both"),
        help="engine(s) to run (default: both for --system, numeric for --urdf)",
    )
    parser.add_argument("--samples", type=positive_int, default=20, help="seeded sample states (default 20)")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    import json

    from qtoolkit.lie.involutivity import render_text, run_study

    methods = None
    if args.method == "both":
        methods = ("symbolic", "numeric")
    elif args.method is not None:
        methods = (args.method,)
    system = args.system if args.system is not None or args.urdf is not None else "acrobot"
    study = run_study(system, urdf=args.urdf, methods=methods, samples=args.samples, seed=args.seed)
    if args.json:
        print(json.dumps(study.to_json_dict(), indent=2, allow_nan=False))
    else:
        print(render_text(study))
    return 0 if study.self_consistent else 1

"""Δ0 … Δ3 of the acrobot, the pendubot and the cart-pole by both Lie engines; the paper's claims.

    .venv/bin/python analysis/involutivity.py [--systems acrobot,pendubot,cartpole]
        [--samples N] [--seed S] [--json-out PATH]

Prints each system's table (as ``qtoolkit involutivity`` does) and a one-line summary per claim;
``--json-out`` also writes ``{"studies": [...]}`` (atomically). Exit 1 if an engine disagrees.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from qtoolkit.cli.commands.involutivity import render_text
from qtoolkit.core.files import write_atomically
from qtoolkit.lie.involutivity import run_study
from qtoolkit.model.systems import SYSTEM_NAMES


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--systems", default=",".join(SYSTEM_NAMES), help="comma-separated system names")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json-out", type=Path, default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    studies = [run_study(name, samples=args.samples, seed=args.seed) for name in args.systems.split(",")]
    for study in studies:
        print(render_text(study))
        print()
    print("Summary of the paper's claims:")
    for study in studies:
        for verdict in study.claims:
            print(f"  {verdict.claim.id:36} {verdict.verdict}")
    if args.json_out is not None:
        payload = {"studies": [study.to_json_dict() for study in studies]}
        write_atomically(args.json_out, json.dumps(payload, indent=2, allow_nan=False) + "\n")
    return 0 if all(study.self_consistent for study in studies) else 1


if __name__ == "__main__":
    sys.exit(main())

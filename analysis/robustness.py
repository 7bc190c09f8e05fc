"""Robustness of the quotient and Spong controllers (RealAIGym style): success rate per perturbation
level, written to a folder.

    python analysis/robustness.py --repeats 8 --seed 0 --out reports/out/robustness

A thin script over ``qtoolkit robustness`` (the same options).
"""

from __future__ import annotations

import sys

from qtoolkit.cli.main import main

if __name__ == "__main__":
    arguments = sys.argv[1:]
    if "--out" not in arguments:
        arguments += ["--out", "reports/out/robustness"]
    sys.exit(main(["robustness", *arguments]))

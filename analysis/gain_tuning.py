"""Gain search (Pareto front of peak torque, peak velocity, time to upright), domain of attraction of
the chosen gain sets against k = (10, 1, 1, 1), and the saturation study; written to a folder.

    python analysis/gain_tuning.py --samples 300 --seed 0 --out reports/out/tune

A thin script over ``qtoolkit tune`` (the same options).
"""

from __future__ import annotations

import sys

from qtoolkit.cli.main import main

if __name__ == "__main__":
    arguments = sys.argv[1:]
    if "--out" not in arguments:
        arguments += ["--out", "reports/out/tune"]
    sys.exit(main(["tune", *arguments]))

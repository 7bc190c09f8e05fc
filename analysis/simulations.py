"""Section IV's simulations rerun: three initial states, 30 s, both angle treatments, Table I.

    python analysis/simulations.py                    # figures and tables in reports/out/simulations/
    python analysis/simulations.py --out DIR --duration 30

Writes, for each angle treatment, ``figure_<angles>.pdf`` and ``.svg`` (Figs. 2 and 3's panels
plus u(t)); ``runs.csv`` and ``runs.md`` (one row per run); ``simulations.json`` (everything,
including the wrap crossings and the observation verdicts). One line per run on stdout.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

from qtoolkit.core.files import write_atomically
from qtoolkit.method.backward import ANGLE_TREATMENTS
from qtoolkit.paper.section4 import SIMULATION_DURATION
from qtoolkit.studies.paper_runs.figures import plot_treatment
from qtoolkit.studies.paper_runs.runs import reproduce_paper_simulations
from qtoolkit.studies.paper_runs.text import table_rows


def _markdown(rows: list[dict]) -> str:
    def cell(value) -> str:
        if isinstance(value, float):
            return f"{value:.4g}"
        return "—" if value is None else str(value)

    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(row[key]) for key in header) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("reports/out/simulations"))
    parser.add_argument("--duration", type=float, default=SIMULATION_DURATION)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    simulations = reproduce_paper_simulations(duration=args.duration, progress=lambda line: print(line, flush=True))
    for angles in ANGLE_TREATMENTS:
        for suffix in (".pdf", ".svg"):
            plot_treatment(simulations, angles, args.out / f"figure_{angles}{suffix}")
    rows = table_rows(simulations)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    write_atomically(args.out / "runs.csv", buffer.getvalue())
    write_atomically(args.out / "runs.md", _markdown(rows))
    write_atomically(args.out / "simulations.json", json.dumps(simulations.as_dict(), indent=2, default=float))
    for angles, verdicts in simulations.observations.items():
        for verdict in verdicts:
            print(f"[{angles}] {verdict.key}: {'holds' if verdict.holds else 'does not hold'} — {verdict.detail}")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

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

from qtoolkit.core.files import atomic_output_path
from qtoolkit.studies.paper_runs import plot_treatment, reproduce_paper_simulations, table_rows


def _write_atomically(path: Path, text: str) -> None:
    with atomic_output_path(path) as temporary:
        temporary.write_text(text, encoding="utf-8")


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
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    simulations = reproduce_paper_simulations(duration=args.duration, progress=lambda line: print(line, flush=True))
    for angles in ("unwrapped", "wrapped"):
        for suffix in (".pdf", ".svg"):
            plot_treatment(simulations, angles, args.out / f"figure_{angles}{suffix}")
    rows = table_rows(simulations)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    _write_atomically(args.out / "runs.csv", buffer.getvalue())
    _write_atomically(args.out / "runs.md", _markdown(rows))
    _write_atomically(args.out / "simulations.json", json.dumps(simulations.as_dict(), indent=2, default=float))
    for angles, verdicts in simulations.observations.items():
        for verdict in verdicts:
            print(f"[{angles}] {verdict.key}: {'holds' if verdict.holds else 'does not hold'} — {verdict.detail}")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

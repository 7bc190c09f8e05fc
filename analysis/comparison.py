"""The quotient controller against Drake's energy swing-up, and the proof that the re-implemented
Spong controller equals Drake's, written to a folder (table, JSON, SVG figures).

    python analysis/comparison.py                              # everything, 30 s runs (long)
    python analysis/comparison.py --duration 10 --plants drake --workers 2
    python analysis/comparison.py --equality-only

A thin script over :func:`qtoolkit.studies.comparison.spong_equality.spong_equality_study` and
:func:`qtoolkit.studies.comparison.runner.run_comparison` (``qtoolkit compare`` prints the same table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import check_writable_directory, write_atomically
from qtoolkit.studies.comparison.figures import comparison_figures, write_figures
from qtoolkit.studies.comparison.plan import COMPARISON_PLANTS, DEFAULT_DURATION
from qtoolkit.studies.comparison.runner import run_comparison
from qtoolkit.studies.comparison.spong_equality import EQUALITY_STATES, spong_equality_study
from qtoolkit.studies.comparison.text import comparison_notes, format_table


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=DEFAULT_DURATION,
                        help=f"seconds per run (default {DEFAULT_DURATION:g})")
    parser.add_argument("--plants", default=",".join(COMPARISON_PLANTS), help="comma-separated plant names")
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument("--states", type=int, default=EQUALITY_STATES,
                        help=f"states of the equality check (default {EQUALITY_STATES})")
    parser.add_argument("--equality-only", action="store_true", help="only the Spong equality check")
    parser.add_argument("--out", type=Path, default=Path("reports/out/comparison"), help="output folder")
    args = parser.parse_args(argv)
    try:
        out = check_writable_directory(args.out)
        equality = spong_equality_study(states=args.states)
        print(
            f"Spong re-implementation vs Drake's AcrobotSpongController (Drake's default acrobot): "
            f"max |Δu| = {equality.max_abs_du:.3g} N·m over {equality.states} seeded states "
            f"(relative to the swing-up terms {equality.max_relative_du:.3g}; branches {equality.branch_counts}); "
            f"closed loop from θ0 = ({', '.join(f'{value:g}' for value in equality.trajectory_theta0)}) for {equality.horizon:g} s: "
            f"max ‖Δx‖ = {equality.max_trajectory_deviation:.3g}, final {equality.final_deviation:.3g} "
            f"({equality.integrator})"
        )
        document = {"equality": equality.as_dict()}
        if not args.equality_only:
            result = run_comparison(
                duration=args.duration,
                plants=[name.strip() for name in args.plants.split(",") if name.strip()],
                workers=args.workers,
                progress=lambda line: print(line, file=sys.stderr, flush=True),
            )
            table = format_table(result)
            print()
            print(table)
            write_atomically(out / "comparison_table.txt", table + "\n")
            document.update({"rows": result.table_rows(), "notes": comparison_notes(result), "duration": result.duration,
                             "integrator": result.integrator, "criterion": result.criterion})
            for path in write_figures(comparison_figures(result), out):
                print(f"wrote {path}", file=sys.stderr)
        write_atomically(out / "comparison.json", json.dumps(document, indent=1, allow_nan=False) + "\n")
    except InputError as error:
        print(f"comparison: error: {error}", file=sys.stderr)
        return 2
    print(f"\nwritten to {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Domain of attraction of the quotient law (both treatments) and of the Spong controller, with the
step-halving check, written to a folder (npz data, figures, a JSON summary).

    python analysis/domain_of_attraction.py                       # 60×60 maps, each checked at h/2 on 900 cells
    python analysis/domain_of_attraction.py --grid 100 --out reports/out/doa
    python analysis/domain_of_attraction.py --scheduler tcp://127.0.0.1:8786

A thin script over :func:`qtoolkit.studies.batch.doa.run_doa_study`; ``qtoolkit doa`` maps one controller.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qtoolkit.core.errors import InputError
from qtoolkit.studies.batch import tables
from qtoolkit.studies.batch.claims import claim_records, doa_claims
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.doa import HALVING_CELLS, run_doa_study
from qtoolkit.studies.batch.figures import doa_map_figure
from qtoolkit.studies.batch.study import write_json, write_outputs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=60, help="points per axis of each map (default 60)")
    parser.add_argument("--halving-cells", type=int, default=HALVING_CELLS,
                        help=f"cells of each map run again at h/2 (default {HALVING_CELLS})")
    parser.add_argument("--out", type=Path, default=Path("reports/out/doa"), help="output folder")
    parser.add_argument("--scheduler", help="Dask scheduler address (default: local, all cores)")
    args = parser.parse_args(argv)
    try:
        with Runner(scheduler=args.scheduler, progress=True) as runner:
            study = run_doa_study(grid=args.grid, halving_cells=args.halving_cells, runner=runner)
        claims = doa_claims(study)
        for item in study.maps:
            write_outputs(args.out, arrays=item.arrays(), figures={"map": doa_map_figure(item)},
                          stem=f"doa_{item.controller.family}")
        write_json(args.out / "doa_study.json", {**study.as_dict(), "claims": claim_records(claims)})
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(tables.format_table(tables.DOA_SUMMARY_HEADER, tables.doa_summary_rows(study)))
    print()
    print(tables.format_table(tables.EQUILIBRIUM_HEADER, tables.equilibrium_rows(study)))
    print()
    print(tables.format_table(tables.HALVING_HEADER, tables.halving_rows(study)))
    print()
    print(tables.format_table(tables.CLAIM_HEADER, tables.claim_rows(claims)))
    print(f"\nwritten to {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())

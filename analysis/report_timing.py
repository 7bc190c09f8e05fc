"""How long the report takes: quick and full, warm caches, and (``--cold``) a first run on a fresh cache.

    python analysis/report_timing.py                 # warm: quick, then full
    python analysis/report_timing.py --cold          # also a full build on an empty cache first
    python analysis/report_timing.py --json          # the same as one JSON object
    python analysis/report_timing.py --only quick    # one mode

Each build is the command a user types (``qtoolkit report``, in a fresh interpreter, so imports
and process start-up count), to a temporary PDF; its wall time is measured here, and its section
times are read from the progress lines it prints. ``--cold`` points ``QTOOLKIT_CACHE_DIR`` at an
empty folder, so the symbolic derivations and the batch kernels are derived and compiled again,
as on a fresh clone after ``pip install`` (the targets of issue 14: full <= 60 s and quick <= 15 s
warm, a cold full build <= 3 min). The processor model, its vector units and the load average are
printed with the figures: speeds differ between machines and with the other work on this one.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from qtoolkit.core.machine import cpu_model, load_average, speed_probe, vector_flags

#: A section's progress line: "[ 3/12] <title> <seconds> s".
_SECTION_LINE = re.compile(r"^\[\s*(\d+)/(\d+)\]\s+(.*?)\s+([0-9.]+) s$")
_TYPESET_LINE = re.compile(r"^\[ ✓\] typeset (\d+) pages\s+([0-9.]+) s$")


#: Where the warm builds write their PDFs (git-ignored): the same path every run.
WARM_FOLDER = Path(__file__).resolve().parent.parent / "reports" / "out" / "timing"


def time_build(*, quick: bool, cache: Path | None, folder: Path) -> dict:
    """One ``qtoolkit report`` run: wall time [s], its sections' times [s], pages."""
    out = folder / f"report-{'quick' if quick else 'full'}-{'cold' if cache else 'warm'}.pdf"
    command = [sys.executable, "-m", "qtoolkit", "report", "--out", str(out)] + (["--quick"] if quick else [])
    environment = dict(os.environ)
    if cache is not None:
        environment["QTOOLKIT_CACHE_DIR"] = str(cache)
    started = time.perf_counter()
    finished = subprocess.run(command, env=environment, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if finished.returncode != 0:
        tail = finished.stderr.strip().splitlines()[-1:] or ["(no output)"]
        raise SystemExit(f"report_timing: {' '.join(command[2:])} failed (exit {finished.returncode}): {tail[0]}")
    sections: dict[str, float] = {}
    pages = typeset = None
    for line in finished.stderr.splitlines():
        if match := _SECTION_LINE.match(line.strip()):
            sections[match.group(3)] = float(match.group(4))
        elif match := _TYPESET_LINE.match(line.strip()):
            pages, typeset = int(match.group(1)), float(match.group(2))
    return {"mode": "quick" if quick else "full", "caches": "cold" if cache else "warm", "wall_s": wall,
            "pages": pages, "typesetting_s": typeset, "sections_s": sections,
            "sum_of_sections_s": sum(sections.values())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--cold", action="store_true", help="first a full build on an empty cache")
    parser.add_argument("--only", choices=("quick", "full"), help="time one mode only")
    args = parser.parse_args(argv)
    load_before = load_average()
    probe_before = speed_probe()
    builds = []
    with tempfile.TemporaryDirectory(prefix="qtoolkit-report-timing-") as folder:
        folder = Path(folder)
        if args.cold:
            cache = folder / "cache"
            cache.mkdir()
            builds.append(time_build(quick=args.only == "quick", cache=cache, folder=folder))
        # The warm builds write where the previous run's did, as a user repeating the command does
        # (the command line is on the report's last page, so another path is another document).
        WARM_FOLDER.mkdir(parents=True, exist_ok=True)
        for quick in (True, False):
            if args.only is None or args.only == ("quick" if quick else "full"):
                builds.append(time_build(quick=quick, cache=None, folder=WARM_FOLDER))
    figures = {"machine": {"lscpu_model": cpu_model(), "cores": os.cpu_count(), "vector_flags": list(vector_flags()),
                           "speed_probe_s": [probe_before, speed_probe()]},
               "load_average_before": list(load_before), "load_average_after": list(load_average()), "builds": builds}
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, vector units {' '.join(vector_flags()) or 'none named'}")
    print(f"load average before {load_before[0]:.2f}, after {figures['load_average_after'][0]:.2f} (1 min)")
    before, after = figures["machine"]["speed_probe_s"]
    print(f"speed probe (qtoolkit.core.machine.speed_probe, one core; smaller is faster): {before:.3f} s before, "
          f"{after:.3f} s after")
    for build in builds:
        print(f"\nqtoolkit report{' --quick' if build['mode'] == 'quick' else ''} ({build['caches']} caches): "
              f"{build['wall_s']:.1f} s wall, {build['pages']} pages, sections {build['sum_of_sections_s']:.1f} s "
              f"summed (they run in two processes), typesetting {build['typesetting_s']} s")
        for title, seconds in sorted(build["sections_s"].items(), key=lambda item: -item[1]):
            print(f"  {seconds:7.1f} s  {title}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

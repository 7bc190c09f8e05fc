"""Probe every command with hostile input, as a new user or an attacker would, and count the outcomes.

    python analysis/hostile_inputs.py              # the table of outcomes and the counts
    python analysis/hostile_inputs.py --json       # the same as one JSON object
    python analysis/hostile_inputs.py --only doa   # the cases of one command

Each case runs the real CLI in a fresh process under a wall-time limit (:data:`TIME_LIMIT_S`) and
an address-space limit (:data:`MEMORY_LIMIT_BYTES`), and is classified:

``refused``     exit code 2 with exactly one line on stderr (the contract for bad input);
``failed``      exit code 1 with exactly one line (a computation that could not be done);
``ran``         exit code 0 (the input was acceptable after all);
``traceback``   a Python traceback on stderr;
``hang``        still running at the time limit;
``blow-up``     out of memory (MemoryError, or killed);
``other``       anything else (several stderr lines, an unexpected exit code).

Cases with an output path also check that a previous output survives a failed run byte for byte
and keeps its mode (``data loss`` otherwise). The hostile-input tests (``tests/test_hostile_*.py``,
``tests/test_cache_integrity.py``, ``tests/test_urdf_validation.py``) keep the findings closed;
this script measures the whole surface at once for the README.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import stat
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

#: Wall time [s] after which a case counts as a hang: every refusal is expected in a few seconds,
#: and the heaviest legitimate case here (a small report section) in well under this.
TIME_LIMIT_S = 60.0
#: Address-space limit [bytes] of each case: ~4× what the heaviest command here needs (Drake,
#: Pinocchio, MuJoCo and numba loaded), far below the machine's 24 GiB.
MEMORY_LIMIT_BYTES = 6 * 1024**3
ROOT = Path(__file__).resolve().parents[1]
NUMBERS = ("nan", "inf", "-inf", "0", "-1", "1e308", "1e400", "abc", "", "1e-300", "9" * 400)


@dataclass
class Case:
    command: str
    arguments: list[str]
    protect: str | None = None  # an output path whose previous content must survive a failure
    outcome: str = ""
    seconds: float = 0.0
    first_line: str = ""
    data_loss: bool = False
    extra: dict = field(default_factory=dict)


def _paths(folder: Path) -> dict[str, str]:
    """Hostile paths: a folder, a FIFO, a symlink loop, a missing file, a path under a file, /dev/zero."""
    (folder / "a_folder").mkdir(exist_ok=True)
    fifo = folder / "a_fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    loop = folder / "a_loop"
    if not loop.is_symlink():
        os.symlink(loop, loop)
    (folder / "a_file").write_text("not a folder\n")
    (folder / "garbage.bin").write_bytes(bytes(range(256)) * 64)
    big = folder / "big.txt"
    if not big.exists():
        with open(big, "wb") as stream:
            stream.truncate(40 * 1024 * 1024)
    return {"folder": str(folder / "a_folder"), "fifo": str(fifo), "symlink loop": str(loop),
            "missing": str(folder / "missing.urdf"), "under a file": str(folder / "a_file" / "x"),
            "device": "/dev/zero", "garbage": str(folder / "garbage.bin"), "40 MB": str(big)}


def cases(folder: Path) -> list[Case]:
    paths = _paths(folder)
    derivation = ROOT / "qtoolkit" / "derivations" / "bundled" / "pendubot_textbook.toml"
    hostile_toml = folder / "hostile.toml"
    hostile_toml.write_text(derivation.read_text().replace('u = "-(k1', 'u = "__import__(\'os\').system(\'touch '
                                                           + str(folder / "pwned") + '\') - (k1', 1))
    out: list[Case] = []

    def add(command: str, *arguments: str, protect: str | None = None) -> None:
        out.append(Case(command, [command, *arguments], protect))

    for value in NUMBERS:
        add("crosscheck", "--samples", value)
        add("equations", "--samples", value)
        add("involutivity", "--samples", value)
        add("simulate", "--x0", f"{value},0,0,0", "--duration", "1")
        add("simulate", "--x0", "0.1,0,0,0", "--duration", value)
        add("eig", "--gains", f"{value},1,1,1")
        add("doa", "--grid", value, "--duration", "1")
        add("doa", "--step", value, "--duration", "1", "--grid", "2")
        add("tune", "--samples", value)
        add("robustness", "--repeats", value, "--quick")
        add("check", str(derivation), "--samples", value, "--no-claims")
        add("check", str(derivation), "--doa", "--grid", value)
    for value in ("1e5", "2e4", "1e308"):
        add("simulate", "--x0", f"0,0,{value},0", "--duration", "2")
    for value in ("10000", "100000"):
        add("doa", "--grid", value)
    add("tune", "--samples", "100000000")
    add("robustness", "--repeats", "10000000")
    add("crosscheck", "--samples", "1000000000")
    add("crosscheck", "--samples", "10000000")
    add("equations", "--samples", "10000000")
    add("simulate", "--x0", "0.1,0,0,0", "--duration", "1e9")
    add("doa", "--duration", "1e9")
    add("doa", "--step", "1e-9")
    add("doa", "--range-a=-1e308,1e308", "--grid", "2", "--duration", "1")
    add("simulate", "--x0", "0.1,0,0,0", "--gains", "1e308,1,1,1", "--duration", "2")
    add("eig", "--gains", "1e308,1,1,1")
    add("eig", "--place", "1,1,1,1")
    add("eig", "--place", "nan,-1,-1,-1")
    add("doa", "--grid", "2", "--duration", "1", "--scheduler", "not-an-address::")
    add("doa", "--grid", "2", "--duration", "1", "--scheduler", "tcp://127.0.0.1:1")
    for name, path in paths.items():
        add("crosscheck", "--urdf", path)
        add("involutivity", "--urdf", path)
        add("simulate", "--urdf", path, "--x0", "0.1,0,0,0", "--duration", "1")
        add("check", path)
        if name in ("folder", "under a file", "device", "fifo", "symlink loop"):
            add("simulate", "--x0", "0.1,0,0,0", "--duration", "0.5", "--out", path)
            add("doa", "--grid", "2", "--duration", "1", "--out", path)
            add("report", "--quick", "--out", path)
            add("check", str(derivation), "--no-claims", "--samples", "5", "--report", path)
    add("check", str(hostile_toml))
    kept = folder / "kept"
    kept.mkdir(exist_ok=True)
    previous = kept / "doa.npz"
    previous.write_bytes(b"previous output")
    previous.chmod(0o600)
    (kept / "doa_map.pdf").mkdir(exist_ok=True)  # the figure's path blocked: the set must not half-replace
    add("doa", "--grid", "2", "--duration", "1", "--out", str(kept), protect=str(previous))
    return out


def _limits() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT_BYTES, MEMORY_LIMIT_BYTES))
    os.setsid()


def run(case: Case, folder: Path) -> Case:
    before = None
    if case.protect:
        target = Path(case.protect)
        before = (target.read_bytes(), stat.S_IMODE(target.stat().st_mode))
    began = time.perf_counter()
    process = subprocess.Popen([sys.executable, "-m", "qtoolkit", *case.arguments], cwd=folder, stdin=subprocess.DEVNULL,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_limits)
    try:
        _, stderr = process.communicate(timeout=TIME_LIMIT_S)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, 9)
        process.communicate()
        case.outcome, case.seconds = "hang", time.perf_counter() - began
        return case
    case.seconds = time.perf_counter() - began
    lines = [line for line in stderr.splitlines() if line.strip()]
    case.first_line = lines[0][:200] if lines else ""
    code = process.returncode
    if "Traceback (most recent call last)" in stderr:
        case.outcome = "blow-up" if "MemoryError" in stderr else "traceback"
    elif code < 0 or "MemoryError" in stderr or "Cannot allocate" in stderr:
        case.outcome = "blow-up"
    elif code == 0:
        case.outcome = "ran"
    elif code in (1, 2) and len(lines) == 1:
        case.outcome = "refused" if code == 2 else "failed"
    else:
        case.outcome = "other"
        case.extra["stderr"] = stderr[-600:]
        case.extra["exit_code"] = code
    if before is not None:
        target = Path(case.protect)
        after = (target.read_bytes(), stat.S_IMODE(target.stat().st_mode)) if target.exists() else None
        case.data_loss = code != 0 and after != before
    return case


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--only", metavar="COMMAND")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="qtoolkit-hostile-"))
    try:
        selected = [case for case in cases(folder) if args.only in (None, case.command)]
        began = time.perf_counter()
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            done = list(pool.map(lambda case: run(case, folder), selected))
        wall = time.perf_counter() - began
        pwned = (folder / "pwned").exists()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    counts: dict[str, int] = {}
    for case in done:
        counts[case.outcome] = counts.get(case.outcome, 0) + 1
    summary = {"machine": platform.processor() or platform.machine(), "cases": len(done), "counts": counts,
               "data_loss": sum(case.data_loss for case in done), "code_ran_from_input": pwned,
               "wall_seconds": round(wall, 1)}
    if args.json:
        print(json.dumps({"summary": summary, "cases": [case.__dict__ for case in done]}, indent=1))
        return 0
    for case in done:
        if case.outcome not in ("refused", "ran", "failed") or case.data_loss:
            print(f"{case.outcome:10s} {case.seconds:5.1f} s  {' '.join(case.arguments)[:90]}  | {case.first_line[:120]}")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

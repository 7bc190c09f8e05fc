"""Capture the golden contract of qtoolkit's outputs (run once, on the commit the contract freezes).

The contract has three parts, each checked by ``tests/test_golden_contract.py``:

* ``json_key_paths.json``: for every command, the set of key paths of its ``--json`` output
  (list elements merged under ``[]``), run with the small arguments in :data:`COMMANDS`;
* ``report_quick_seed3.txt``: the text pypdf extracts from the quick report for seed 3, the
  date and qtoolkit's module paths masked, with the machine it was made on (numbers may differ in their last digits on a
  processor with other vector units, so the exact comparison applies on that machine only);
* ``urdf_sha256.json``: the bytes of the bundled URDFs, with qtoolkit's module paths masked (the
  generated files name their generator in a comment, and a restructure moves it).

Usage: ``python tests/golden/capture.py [json|report|urdf ...]``.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

#: Drake's run_swing_up test state θ = (0.1, −0.1, 0, 0.02) in the paper's x (x1 = θ1 − π).
DRAKE_TEST_X0 = "-3.041592653589793,-0.1,0,0.02"

#: name -> arguments; each is run with ``--json`` (and ``--out`` into a temporary folder where listed).
COMMANDS: dict[str, list[str]] = {
    "crosscheck": ["crosscheck", "--samples", "20", "--seed", "0"],
    "crosscheck_drake_acrobot": ["crosscheck", "--robot", "drake_acrobot", "--samples", "20", "--seed", "0"],
    "equations": ["equations", "--samples", "20", "--seed", "0"],
    "involutivity_acrobot": ["involutivity", "--system", "acrobot", "--samples", "5", "--seed", "0"],
    "involutivity_cartpole_urdf": ["involutivity", "--urdf", "urdf/cartpole.urdf", "--samples", "5", "--seed", "0"],
    "eig": ["eig"],
    "eig_place": ["eig", "--place", "-1,-1,-1,-1"],
    "simulate": ["simulate", "--x0", "0.05,-0.03,0.02,0", "--duration", "2"],
    "simulate_spong": ["simulate", "--x0", "0.05,-0.03,0.02,0", "--controller", "spong", "--duration", "1"],
    "compare": ["compare", "--duration", "0.5", "--plants", "drake,table1", "--controllers",
                "spong,drake_spong,quotient", f"--x0={DRAKE_TEST_X0}"],
    "doa": ["doa", "--grid", "3,2", "--duration", "30", "--angles", "wrapped", "--out", "{out}"],
    "tune": ["tune", "--samples", "3", "--doa-grid", "2", "--doa-candidates", "1", "--doa-screen-grid", "2",
             "--limits", "20,inf", "--out", "{out}"],
    "robustness": ["robustness", "--quick", "--repeats", "1", "--duration", "2", "--out", "{out}"],
    "check_paper": ["check", "qtoolkit/derivations/bundled/quotient_paper_section2.toml", "--samples", "20", "--no-claims"],
    "check_cartpole": ["check", "qtoolkit/derivations/bundled/cartpole_textbook.toml", "--samples", "20"],
}

#: Keys whose values are maps from data (names, counts) rather than a fixed schema: their own
#: keys are not part of the contract (e.g. ``counts`` keyed by outcome class).
OPEN_MAPS: frozenset[str] = frozenset()

REPORT_SEED = 3


def key_paths(value, prefix: str = "") -> set[str]:
    """Every key path in a JSON value: ``a.b``, list elements merged as ``a[]``."""
    paths: set[str] = set()
    if isinstance(value, dict):
        for key, item in value.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            paths.add(path)
            paths |= key_paths(item, path)
    elif isinstance(value, list):
        for item in value:
            paths |= key_paths(item, f"{prefix}[]")
    return paths


def run_json(arguments: list[str]) -> tuple[int, object, str]:
    with tempfile.TemporaryDirectory() as folder:
        argv = [argument.replace("{out}", folder) for argument in arguments]
        completed = subprocess.run([sys.executable, "-m", "qtoolkit", *argv, "--json"], cwd=ROOT,
                                   capture_output=True, text=True, timeout=600)
    data = json.loads(completed.stdout) if completed.stdout.strip() else None
    return completed.returncode, data, completed.stderr


def machine() -> str:
    """The processor model and its widest vector unit (what can change the last digits)."""
    model = ""
    flags: set[str] = set()
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name") and not model:
            model = line.split(":", 1)[1].strip()
        if line.startswith("flags") and not flags:
            flags = set(line.split(":", 1)[1].split())
    vector = "avx512f" if "avx512f" in flags else "avx2" if "avx2" in flags else "sse"
    return f"{model} / {vector}"


def mask_module_paths(text: str) -> str:
    """qtoolkit's module paths (``qtoolkit.robots.urdf_gen``, ``qtoolkit/core/conventions.py``)
    replaced by one token: the layout is what a restructure changes."""
    import re

    return re.sub(r"qtoolkit(?:[./][A-Za-z_]+)+(?:\.py)?", "<qtoolkit module>", text)


def mask_date(text: str) -> str:
    """The date masked, and qtoolkit's module paths (:func:`mask_module_paths`)."""
    import re

    return mask_module_paths(re.sub(r"\b\d{4}-\d{2}-\d{2}\b", "YYYY-MM-DD", text))


def normalised_report_text(text: str) -> str:
    """What the report *says*: dates and module paths masked, the running page headers dropped
    and whitespace collapsed, so that a paragraph re-wrapped by a longer module path still counts
    as the same text."""
    import re

    header = re.compile(r"^qtoolkit validation report · seed \d+ · .*page \d+ of \d+$")
    lines = [line for line in mask_date(text).splitlines() if not header.match(line.strip())]
    collapsed = " ".join(" ".join(lines).split())
    # The reproducibility block names the build's source revision and machine, which change with
    # every commit and between machines; what the report says does not.
    collapsed = re.sub(r"commit [0-9a-f]{40} \((?:working tree as committed|with uncommitted changes in the working "
                       r"tree)\)|not a git checkout", "<source revision>", collapsed)
    collapsed = re.sub(r"machine .*? \d+ cores? \([^)]*\)", "machine <machine>", collapsed)
    # Its software table names the installed versions, which a fresh install may raise (the
    # dependencies are ranges): the packages it names are part of the text, their versions not.
    return re.sub(r"software version .*? The software that computed it\.",
                  lambda match: re.sub(r"\b\d+(?:\.\d+)+\S*", "<version>", match.group(0)), collapsed)


def report_text(seed: int = REPORT_SEED) -> str:
    from pypdf import PdfReader

    from qtoolkit.report.builder import build_report

    with tempfile.TemporaryDirectory() as folder:
        result = build_report(Path(folder) / "report.pdf", quick=True, seed=seed, progress=lambda _line: None)
        text = "\n".join(page.extract_text() for page in PdfReader(str(result.path)).pages)
    return mask_date(text)


def urdf_digests() -> dict[str, str]:
    """sha256 of each bundled URDF's text, its generator's module path masked (:func:`mask_module_paths`)."""
    return {path.name: hashlib.sha256(mask_module_paths(path.read_text(encoding="utf-8")).encode()).hexdigest()
            for path in sorted((ROOT / "urdf").glob("*.urdf"))}


def main(parts: list[str]) -> None:
    parts = parts or ["json", "report", "urdf"]
    if "json" in parts:
        contract = {}
        for name, arguments in COMMANDS.items():
            code, data, stderr = run_json(arguments)
            if data is None:
                raise SystemExit(f"{name}: no JSON (exit {code}): {stderr.strip()[-400:]}")
            contract[name] = {"arguments": arguments, "exit_code": code, "key_paths": sorted(key_paths(data))}
            print(f"{name}: exit {code}, {len(contract[name]['key_paths'])} key paths", file=sys.stderr)
        (HERE / "json_key_paths.json").write_text(json.dumps(contract, indent=1) + "\n")
    if "report" in parts:
        text = report_text()
        (HERE / "report_quick_seed3.txt").write_text(f"machine: {machine()}\n{text}")
    if "urdf" in parts:
        (HERE / "urdf_sha256.json").write_text(json.dumps(urdf_digests(), indent=1) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])

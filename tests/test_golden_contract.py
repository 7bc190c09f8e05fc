"""The golden contract: what the restructure (and any later change of layout) must not change.

Frozen by ``tests/golden/capture.py`` on the commit before the restructure: every command's
``--json`` key paths and exit code, and the bytes of the bundled URDFs. The quick report's text
is compared in ``tests/test_report.py``, which builds that report anyway.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import capture  # noqa: E402  (the capture script is the one definition of the contract)

CONTRACT = json.loads((capture.HERE / "json_key_paths.json").read_text())
URDF_DIGESTS = json.loads((capture.HERE / "urdf_sha256.json").read_text())


#: The contracts that take 4 s or more (measured): in the slow suite; the other commands' stay in `make test`.
SLOW_CONTRACTS = frozenset({"check_cartpole", "compare", "equations", "robustness", "tune"})


def test_every_slow_contract_is_a_contract() -> None:
    assert SLOW_CONTRACTS <= set(CONTRACT)


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW_CONTRACTS else name
                                  for name in sorted(CONTRACT)])
def test_json_key_paths_and_exit_code_unchanged(name: str) -> None:
    frozen = CONTRACT[name]
    code, data, stderr = capture.run_json(frozen["arguments"])
    assert data is not None, stderr
    assert code == frozen["exit_code"], stderr
    paths = capture.key_paths(data)
    missing = sorted(set(frozen["key_paths"]) - paths)
    added = sorted(paths - set(frozen["key_paths"]))
    assert (missing, added) == ([], []), f"missing {missing}, added {added}"


def test_the_golden_arguments_are_the_captured_ones() -> None:
    assert {name: entry["arguments"] for name, entry in CONTRACT.items()} == capture.COMMANDS


def test_bundled_urdf_bytes_unchanged() -> None:
    assert capture.urdf_digests() == URDF_DIGESTS

"""Caches cannot run anyone else's code, and a bad entry is repaired, not repeated.

Each attack is the one a probe found: a pickle planted under the predictable name of a cache
entry (it ran ``os.system``), garbage and truncated entries (a traceback on every later run), a
cache folder other users can write, and a generated batch kernel edited in place. Each test runs
the real command in a fresh interpreter with its own cache folder and key (``sys.prefix`` is the
venv's, so the key is redirected by running Python with ``-c`` under a patched prefix).
"""

from __future__ import annotations

import os
import pickle
import stat
import subprocess
import sys
from pathlib import Path

import pytest

#: Runs a qtoolkit command with the cache key beside a temporary "prefix" instead of the venv's.
_RUNNER = """
import sys
sys.prefix = sys.argv[1]
from qtoolkit.cli.main import main
raise SystemExit(main(sys.argv[2:]))
"""


class _Planted:
    """A pickle that, when loaded, creates a marker file (what an attacker's would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _qtoolkit(prefix: Path, cache: Path, *arguments: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, QTOOLKIT_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, "-c", _RUNNER, str(prefix), *arguments], capture_output=True, text=True,
                          env=env, timeout=600)


#: A cached function of the real cache machinery, run in a fresh interpreter: prints its value.
_PROBE = """
import sys
sys.prefix = sys.argv[1]
from qtoolkit.model.cache import persistent
print(persistent("probe")(lambda: {"answer": 42})()["answer"])
"""


def _probe(prefix: Path, cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, QTOOLKIT_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, "-c", _PROBE, str(prefix)], capture_output=True, text=True, env=env,
                          timeout=120)


@pytest.fixture()
def filled(tmp_path: Path) -> tuple[Path, Path]:
    """A private prefix and cache folder with one entry of the probe."""
    prefix, cache = tmp_path / "prefix", tmp_path / "cache"
    completed = _probe(prefix, cache)
    assert (completed.returncode, completed.stdout, completed.stderr) == (0, "42\n", "")
    assert len(list(cache.glob("probe-*.pickle"))) == 1
    return prefix, cache


@pytest.mark.slow
def test_a_pickle_planted_for_a_real_command_is_never_loaded(tmp_path: Path) -> None:
    """The probe's attack: `qtoolkit eig` with every entry it reads replaced by a planted pickle."""
    prefix, cache, marker = tmp_path / "prefix", tmp_path / "cache", tmp_path / "pwned"
    assert _qtoolkit(prefix, cache, "eig").returncode == 0
    entries = sorted(cache.glob("*.pickle"))
    assert entries, "eig caches its derivations"
    for entry in entries:  # the attacker knows the names: they are hashes of public sources
        entry.write_bytes(pickle.dumps(_Planted(marker)))
    completed = _qtoolkit(prefix, cache, "eig")
    assert completed.returncode == 0, completed.stderr
    assert not marker.exists(), "the planted pickle ran"
    assert "discarded cache entry" in completed.stderr and "Traceback" not in completed.stderr
    assert sorted(cache.glob("*.pickle")) == entries, "rewritten under the same names"


@pytest.mark.parametrize("damage", ["planted", "garbage", "another key",
                                    # the same refusal as garbage's, for other bytes: in the slow suite
                                    *(pytest.param(damage, marks=pytest.mark.slow) for damage in ("truncated", "empty"))])
def test_a_bad_entry_is_discarded_recomputed_and_rewritten(filled, tmp_path: Path, damage: str) -> None:
    prefix, cache = filled
    (entry,) = cache.glob("probe-*.pickle")
    data = entry.read_bytes()
    marker = tmp_path / "pwned"
    if damage == "another key":  # a valid entry of another installation
        other = tmp_path / "other"
        _probe(other, tmp_path / "other-cache")
        replacement = next((tmp_path / "other-cache").glob("probe-*.pickle")).read_bytes()
    else:
        replacement = {"planted": pickle.dumps(_Planted(marker)), "garbage": b"not a cache entry at all",
                       "truncated": data[: len(data) // 2], "empty": b""}[damage]
    entry.write_bytes(replacement)
    first = _probe(prefix, cache)
    assert (first.returncode, first.stdout) == (0, "42\n"), first.stderr
    assert first.stderr.count("\n") == 1 and "discarded cache entry" in first.stderr
    assert not marker.exists()
    second = _probe(prefix, cache)
    assert (second.returncode, second.stdout, second.stderr) == (0, "42\n", ""), "repaired"
    assert entry.read_bytes() == data, "rewritten by this installation"


def test_a_folder_other_users_can_write_is_not_used(tmp_path: Path) -> None:
    prefix, cache = tmp_path / "prefix", tmp_path / "shared"
    cache.mkdir()
    cache.chmod(0o777)
    completed = _probe(prefix, cache)
    assert (completed.returncode, completed.stdout) == (0, "42\n"), completed.stderr
    assert "is writable by other users" in completed.stderr and completed.stderr.count("\n") == 1
    assert not list(cache.iterdir()), "nothing written into it"


def test_a_key_others_can_read_turns_the_caches_off(filled) -> None:
    prefix, cache = filled
    key = prefix / "var" / "qtoolkit-cache.key"
    key.chmod(0o644)
    completed = _probe(prefix, cache)
    assert (completed.returncode, completed.stdout) == (0, "42\n"), completed.stderr
    assert "caches off" in completed.stderr and "readable by other users" in completed.stderr


def test_a_new_folder_and_key_are_private(filled) -> None:
    prefix, cache = filled
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE((prefix / "var" / "qtoolkit-cache.key").stat().st_mode) == 0o600


_KERNEL_SCRIPT = """
import sys
sys.prefix = sys.argv[1]
import sympy as sp
from qtoolkit.core import notation
from qtoolkit.studies.batch import codegen
codegen.cache_directory = lambda: __import__("pathlib").Path(sys.argv[2])
x1, x2, x3, x4 = notation.STATE
kernel = codegen.ExpressionKernel(controller=-sp.Symbol("c") * x3, plant=(-x1, sp.Integer(0), sp.Integer(1), sp.Integer(0)),
                                  controller_parameters=("c",), plant_parameters=(), angles=(True, True),
                                  label="a cache test")
family = codegen.register_expression_kernel(kernel)
module = codegen.kernel_module(family)
print(module.__file__)
"""


def _kernel(prefix: Path, folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _KERNEL_SCRIPT, str(prefix), str(folder)], capture_output=True,
                          text=True, timeout=600)


@pytest.mark.slow
def test_an_edited_batch_kernel_is_rebuilt_not_imported(tmp_path: Path) -> None:
    prefix, folder, marker = tmp_path / "prefix", tmp_path / "batch", tmp_path / "pwned"
    built = _kernel(prefix, folder)
    assert built.returncode == 0, built.stderr
    module = Path(built.stdout.strip())
    assert module.exists() and module.with_suffix(".manifest").exists()
    original = module.read_bytes()
    module.write_bytes(original + f"\nopen({str(marker)!r}, 'w')\n".encode())
    rebuilt = _kernel(prefix, folder)
    assert rebuilt.returncode == 0, rebuilt.stderr
    assert not marker.exists(), "the edited kernel was imported"
    assert "discarded the cached" in rebuilt.stderr
    assert module.read_bytes() == original, "regenerated from the toolkit's expressions"
    quiet = _kernel(prefix, folder)
    assert quiet.returncode == 0 and quiet.stderr == "", "the rebuilt kernel verifies"


@pytest.mark.slow
def test_two_processes_building_the_same_kernel_on_a_cold_cache_both_get_it(tmp_path: Path) -> None:
    """Without the build lock, the second found the first's files unverified (half-written) and
    deleted them under it (a FileNotFoundError under a parallel test run)."""
    prefix, folder = tmp_path / "prefix", tmp_path / "batch"
    started = [subprocess.Popen([sys.executable, "-c", _KERNEL_SCRIPT, str(prefix), str(folder)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [process.communicate(timeout=600) for process in started]
    results = [(process.returncode, out, err) for process, (out, err) in zip(started, outputs)]
    assert [code for code, _out, _err in results] == [0, 0], [err for _code, _out, err in results]
    assert [err for _code, _out, err in results] == ["", ""], "neither found the other's files damaged"
    assert len({out for _code, out, _err in results}) == 1
    quiet = _kernel(prefix, folder)
    assert (quiet.returncode, quiet.stderr, quiet.stdout) == (0, "", results[0][1]), "the kernel built verifies"


# -- entries per variant (a cached function with arguments) ----------------------------------------


@pytest.fixture()
def private_cache(tmp_path: Path, monkeypatch) -> Path:
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    monkeypatch.setenv("QTOOLKIT_CACHE_DIR", str(cache))
    monkeypatch.delenv("QTOOLKIT_NO_CACHE", raising=False)
    return cache


def test_each_variant_is_computed_once_and_keeps_its_own_value(private_cache: Path) -> None:
    from qtoolkit.model.cache import persistent, variant_of

    calls: list[int] = []

    def cached(argument: int) -> int:
        def compute() -> int:
            calls.append(argument)
            return argument * 10
        return persistent("variant_probe", variant=variant_of(argument))(compute)()

    assert [cached(1), cached(2), cached(1), cached(2)] == [10, 20, 10, 20]
    assert calls == [1, 2], "each variant computed once, then read"
    assert len(list(private_cache.glob("variant_probe~*.pickle"))) == 2


def test_at_most_max_variants_are_kept_the_most_recently_used(private_cache: Path) -> None:
    import os

    from qtoolkit.model.cache import MAX_VARIANTS, persistent, variant_of

    def cached(argument: int) -> int:
        return persistent("variant_probe", variant=variant_of(argument))(lambda: argument)()

    for argument in range(MAX_VARIANTS):
        cached(argument)
    entries = sorted(private_cache.glob("variant_probe~*.pickle"))
    for age, entry in enumerate(entries):  # distinct, increasing ages whatever the clock's resolution
        os.utime(entry, ns=(10**18 + age, 10**18 + age))
    oldest = entries[0]
    first_variant = oldest.name.split("~")[1].split("-")[0]
    chosen = next(argument for argument in range(MAX_VARIANTS) if variant_of(argument) == first_variant)
    cached(chosen)  # used again: now the most recent
    cached(MAX_VARIANTS)  # one more variant: the least recently used one goes
    kept = sorted(private_cache.glob("variant_probe~*.pickle"))
    assert len(kept) == MAX_VARIANTS
    assert oldest in kept, "the entry read last is kept"
    assert entries[1] not in kept, "the least recently used entry is discarded"


@pytest.mark.parametrize("variant", ["", "ABC", "../x", "0" * 65, "a b"])
def test_a_variant_that_is_not_short_lower_case_hex_is_refused(variant: str) -> None:
    from qtoolkit.model.cache import persistent

    with pytest.raises(ValueError, match="cache variant"):
        persistent("variant_probe", variant=variant)


def test_cached_equation_checks_and_exact_involutivity_equal_fresh_ones(tmp_path: Path, monkeypatch) -> None:
    """The two study results cached per argument (Section III's checks, the exact Lie engine's values)
    read back equal to their computation on a cache without them (the derivations copied in, so
    that only these two are computed)."""
    import shutil

    import numpy as np

    from qtoolkit.model.cache import cache_directory

    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    for entry in cache_directory().glob("*.pickle"):
        if "~" not in entry.name:
            shutil.copy2(entry, cache / entry.name)
    monkeypatch.setenv("QTOOLKIT_CACHE_DIR", str(cache))
    monkeypatch.delenv("QTOOLKIT_NO_CACHE", raising=False)

    from qtoolkit.checks.equations import run_equation_checks
    from qtoolkit.lie.involutivity import run_study

    def both():
        report = run_equation_checks(samples=4, seed=5)
        study = run_study("pendubot", samples=3, seed=5, methods=("symbolic",), general_parameters=False)
        values = [result.assessment.min_singular_value for result in study.distributions]
        return report.to_json(), values

    written = both()
    assert sorted(path.name.split("~")[0] for path in cache.glob("*~*.pickle")) == [
        "equation_checks", "involutivity_symbolic_pendubot"]
    read = both()
    assert written[0] == read[0]
    assert np.array_equal(written[1], read[1])


_TWO_PROCESSES_PROBE = """
import sys, time
from pathlib import Path
from qtoolkit.model.cache import persistent

def compute():
    with open(sys.argv[1], "a") as log:
        log.write("computed\\n")
    time.sleep(1.0)  # long enough for the other process to miss the entry and reach the lock
    return 42

print(persistent("lock_probe")(compute)())
"""


def test_two_processes_that_miss_one_entry_compute_it_once(private_cache: Path, tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    log = tmp_path / "computations"
    children = [subprocess.Popen([sys.executable, "-c", _TWO_PROCESSES_PROBE, str(log)], stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True, env=dict(os.environ)) for _ in range(2)]
    outputs = [child.communicate(timeout=120) for child in children]
    assert [child.returncode for child in children] == [0, 0], outputs
    assert [out for out, _ in outputs] == ["42\n", "42\n"]
    assert log.read_text() == "computed\n", "the second process waited for the first one's entry"


def test_a_lock_file_that_cannot_be_created_only_costs_the_wait(private_cache: Path) -> None:
    from qtoolkit.model.cache import persistent

    (private_cache / ".blocked_probe.lock").mkdir()  # cannot be opened as a file, even by root
    assert persistent("blocked_probe")(lambda: 7)() == 7
    assert len(list(private_cache.glob("blocked_probe-*.pickle"))) == 1, "the entry is still written"

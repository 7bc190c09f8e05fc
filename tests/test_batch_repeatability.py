"""The same batch inputs give the same bits: whatever the thread count, fresh or cached kernels,
and Dask workers in other processes (chunking and in-process Dask: ``tests/test_distributed.py``).

Arrays are compared bit for bit (``assert_array_equal`` on every output), not verdicts: a chaotic
map (the Spong swing-up) turns the last bit into another verdict, so the last bit is the contract.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qtoolkit.core.params import AcrobotParams
from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, simulate
from qtoolkit.studies.batch.study import STUDIED_CONTROLLERS

TABLE1 = AcrobotParams.table1()


def _assert_same(first, second) -> None:
    for name, values in first.arrays().items():
        np.testing.assert_array_equal(values, second.arrays()[name], err_msg=name)


@pytest.fixture(scope="module")
def spong_problem():
    """Spong from 70 seeded states over 6 s: long enough for its chaotic swing-ups to separate runs
    whose arithmetic differs anywhere."""
    spong = next(choice for choice in STUDIED_CONTROLLERS if choice.name == "spong")
    rng = np.random.default_rng(5)
    states = np.column_stack([rng.uniform(-np.pi, np.pi, (70, 2)), rng.uniform(-1, 1, (70, 2))])
    return choice_problem(spong, design=TABLE1, initial_states=states,
                          settings=IntegrationSettings(step=2e-3, duration=6.0))


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_the_thread_count_does_not_change_a_bit(spong_problem, threads):
    _assert_same(simulate(spong_problem, threads=threads), simulate(spong_problem, threads=1))


_RUN = """
import sys
import numpy as np
from pathlib import Path
import sympy as sp
from qtoolkit.core import notation
from qtoolkit.studies.batch import codegen
from qtoolkit.studies.batch.simulator import IntegrationSettings, make_problem, simulate
codegen.cache_directory = lambda: Path(sys.argv[1])
x1, x2, x3, x4 = notation.STATE
# A pendulum-like loop with every kind of operation the generator emits (sin, cos, atan, sqrt, powers).
kernel = codegen.ExpressionKernel(
    controller=-sp.Symbol("k") * (sp.sin(x1) + x3) - sp.atan(x4) * sp.sqrt(1 + x2**2),
    plant=(-9.81 * sp.sin(x1) + 0.3 * x4**2 * sp.cos(x2), -2 * sp.sin(x2 - x1), sp.Integer(1), sp.cos(x1)),
    controller_parameters=("k",), plant_parameters=(), angles=(True, True), label="a repeatability test")
family = codegen.register_expression_kernel(kernel)
rng = np.random.default_rng(9)
states = np.column_stack([rng.uniform(-3, 3, (40, 2)), rng.uniform(-2, 2, (40, 2))])
result = simulate(make_problem(family=family, initial_states=states, plant_parameters=np.zeros((1, 0)),
                               controller_parameters=[[1.5]], settings=IntegrationSettings(step=1e-3, duration=4.0)))
np.savez(sys.argv[2], **result.arrays())
"""


@pytest.mark.slow
def test_a_freshly_built_kernel_and_the_cached_one_give_the_same_bits(tmp_path: Path):
    """Run 1 generates, compiles (in a child) and runs; run 2 loads everything from the cache."""
    folder = tmp_path / "batch"
    outputs = [tmp_path / "fresh.npz", tmp_path / "cached.npz"]
    for output in outputs:
        completed = subprocess.run([sys.executable, "-c", _RUN, str(folder), str(output)], capture_output=True,
                                   text=True, timeout=600)
        assert completed.returncode == 0, completed.stderr
    fresh, cached = (np.load(output) for output in outputs)
    assert sorted(fresh.files) == sorted(cached.files)
    for name in fresh.files:
        np.testing.assert_array_equal(fresh[name], cached[name], err_msg=name)
    assert np.all(np.isfinite(fresh["final_states"])), "the runs are meaningful"


def test_dask_workers_in_other_processes_give_the_local_bits(spong_problem):
    from dask.distributed import LocalCluster

    from qtoolkit.studies.batch.distributed import Runner

    local = simulate(spong_problem, threads=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Runner(scheduler=cluster.scheduler_address, chunk_size=9) as runner:
            _assert_same(runner.run(spong_problem), local)

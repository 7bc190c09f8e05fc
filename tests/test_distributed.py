"""Results do not depend on chunking or on the Dask cluster; an unreachable scheduler fails fast."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.studies.batch.distributed import Runner, chunk_bounds, connect, run_batch
from qtoolkit.studies.batch.simulator import (
    IntegrationSettings,
    make_problem,
    plant_parameter_row,
    quotient_controller_parameters,
)
from qtoolkit.studies.batch.study import DEFAULT_STEP

TABLE1 = AcrobotParams.table1()


@pytest.fixture(scope="module")
def problem():
    """Noisy, delayed, limited, perturbed runs: everything that could depend on the chunking."""
    rng = np.random.default_rng(21)
    count = 37  # not a multiple of the lanes or of the chunk sizes below
    states = np.column_stack([rng.uniform(-0.6, 0.6, (count, 2)), rng.uniform(-0.3, 0.3, (count, 2))])
    plants = np.array([plant_parameter_row(TABLE1.replace(m2=TABLE1.m2 * s, b1=0.05 * s)) for s in rng.uniform(0.9, 1.1, count)])
    gains = np.exp(rng.uniform(np.log(0.5), np.log(20.0), (count, 4)))
    settings = IntegrationSettings(step=DEFAULT_STEP, duration=2.0, control="zero_order_hold", hold=0.5, seed=3)
    return make_problem(
        family="quotient_unwrapped", initial_states=states, plant_parameters=plants,
        controller_parameters=quotient_controller_parameters(TABLE1, gains), settings=settings,
        torque_limits=rng.choice([50.0, np.inf], count), measurement_std=(0.002, 0.02), torque_std=0.3,
        delays=rng.integers(0, 4, count) * DEFAULT_STEP,
    )


def _assert_same(first, second):
    for name, values in first.arrays().items():
        np.testing.assert_array_equal(values, second.arrays()[name], err_msg=name)


@pytest.fixture(scope="module")
def reference(problem):
    return run_batch(problem, chunk_size=problem.size)


def test_chunk_bounds_cover_every_run_once():
    bounds = chunk_bounds(1001, 64)
    covered = np.concatenate([np.arange(start, stop) for start, stop in bounds])
    np.testing.assert_array_equal(covered, np.arange(1001))


@pytest.mark.parametrize("chunk_size", [1, 5, 16])
def test_local_results_do_not_depend_on_the_chunking(problem, reference, chunk_size):
    _assert_same(run_batch(problem, chunk_size=chunk_size), reference)


@pytest.mark.parametrize("workers", [1, 2])
def test_dask_local_cluster_gives_the_local_results(problem, reference, workers):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with Runner(scheduler=cluster.scheduler_address, chunk_size=7) as runner:
            assert f"{workers} workers" in runner.where
            _assert_same(runner.run(problem), reference)


def _unused_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_unreachable_scheduler_is_a_quick_input_error():
    address = f"tcp://127.0.0.1:{_unused_port()}"
    started = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        connect(address, timeout=2.0)
    assert time.perf_counter() - started < 15.0  # the 2 s timeout plus Dask's start-up


@pytest.mark.parametrize("address", ["", "   "])
def test_empty_scheduler_address_is_an_input_error(address):
    with pytest.raises(InputError, match="scheduler address"):
        connect(address)

"""The batch kernel's fused RK4 step, lane widths and cache keys.

The kernel integrates a whole RK4 step per lane in registers, with fastmath flags wider than
``contract`` (:data:`qtoolkit.studies.batch.codegen.KERNEL_FASTMATH`) and a lane count chosen for
the CPU (:func:`qtoolkit.studies.batch.codegen.host_lanes`). These tests hold it to an independent
plain-numpy RK4 of the same law, to the same bits whatever the lane width, and to a cache that
never serves a kernel built from other sources.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.numerics import rk4_steps
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import QuotientLaw
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.studies.batch import codegen
from qtoolkit.studies.batch.doa import StateSlice
from qtoolkit.studies.batch.simulator import STATUS_CONVERGED, IntegrationSettings, choice_problem, simulate

TABLE1 = AcrobotParams.table1()


def _numpy_rk4(angles: str, states: np.ndarray, *, step: float, steps: int) -> np.ndarray:
    """Final states of a plain numpy-vectorised RK4 of the quotient law on the derived model."""
    law = QuotientLaw(TABLE1, GAINS_AS_PRINTED, angles=angles)
    model = AcrobotModel(TABLE1)

    def rates(x):
        return model.xdot(x, law.torque(x))

    return rk4_steps(rates, states, step=step, steps=steps)


@pytest.mark.parametrize("angles", ["unwrapped", pytest.param("wrapped", marks=pytest.mark.slow)])
def test_a_small_map_equals_a_plain_numpy_rk4(angles):
    """A 10 × 10 map of the angles over 10 s: the same end states as numpy's RK4 of QuotientLaw,
    so the same verdicts. The two evaluate the law in different operation orders (CSE, polynomial
    sin, cos, atan, fused multiply-adds), so they differ at the last bits of every stage; the
    quotient law's runs do not amplify that (measured ≤ 1.1e-12 apart on this map)."""
    from qtoolkit.core.conventions import wrap_angle

    states = StateSlice.angles(10).states()
    step, duration = 2e-3, 10.0
    settings = IntegrationSettings(step=step, duration=duration, settle_ball=0.0)
    result = simulate(choice_problem(ControllerChoice.quotient(angles, GAINS_AS_PRINTED), design=TABLE1,
                                     initial_states=states, settings=settings))
    reference = _numpy_rk4(angles, states, step=step, steps=settings.step_count)
    # 1e-9 rad, rad/s: three orders above the measured agreement, far below any verdict's margin.
    np.testing.assert_allclose(result.final_states, reference, rtol=0, atol=1e-9)
    wrapped = np.column_stack([wrap_angle(reference[:, 0]), wrap_angle(reference[:, 1]), reference[:, 2:]])
    inside = np.linalg.norm(wrapped, axis=1) <= settings.ball
    # Over 10 s with a 2 s hold, the kernel's verdict is "inside the ball now and for 2 s", the
    # reference's only "inside now": the kernel's converged runs are a subset of those inside.
    assert not np.any((result.status == STATUS_CONVERGED) & ~inside)


def _other_lanes() -> int:
    return next(width for width in codegen.LANE_CHOICES if width != codegen.host_lanes())


@pytest.mark.slow
@pytest.mark.parametrize("choice", [ControllerChoice.quotient("wrapped", GAINS_AS_PRINTED), ControllerChoice.spong()],
                         ids=["quotient_wrapped", "spong"])
def test_the_lane_width_does_not_change_a_bit(choice):
    """The host's lane count and the other one give the same bits on 37 runs (not a multiple of
    either width, so both have padding lanes), Spong over 6 s: chaotic, it turns any arithmetic
    difference into another end state."""
    rng = np.random.default_rng(11)
    states = np.column_stack([rng.uniform(-np.pi, np.pi, (37, 2)), rng.uniform(-1, 1, (37, 2))])
    problem = choice_problem(choice, design=TABLE1, initial_states=states,
                             settings=IntegrationSettings(step=2e-3, duration=6.0))
    host, other = simulate(problem, lanes=codegen.host_lanes()), simulate(problem, lanes=_other_lanes())
    for name, values in host.arrays().items():
        np.testing.assert_array_equal(values, other.arrays()[name], err_msg=name)


def test_the_host_lanes_follow_the_cpu():
    import llvmlite.binding

    has_avx512 = llvmlite.binding.get_host_cpu_features().get("avx512f", False)
    assert codegen.host_lanes() == (codegen.AVX512_LANES if has_avx512 else codegen.LANES)
    assert codegen.kernel_module("quotient_unwrapped").LANES == codegen.host_lanes()


def test_bad_lane_counts_are_input_errors():
    from qtoolkit.core.errors import InputError

    with pytest.raises(InputError, match="lanes must be one of"):
        codegen.kernel_module("spong", lanes=3)


def test_no_flag_assumes_finite_values():
    """nnan/ninf would let LLVM delete the NaN checks; reassoc would undo the Cody–Waite reduction."""
    assert not {"fast", "nnan", "ninf", "reassoc"} & set(codegen.KERNEL_FASTMATH)
    assert codegen.kernel_module("spong").FASTMATH == set(codegen.KERNEL_FASTMATH)


def test_a_template_change_gives_new_cache_keys(tmp_path: Path, monkeypatch):
    """Every source is hashed: one changed byte in a copy of the kernel template changes every
    family's key, and so the generated module's name (a stale kernel is never found)."""
    before = {(family, lanes): codegen.cache_key(family, lanes=lanes)
              for family in codegen.KERNEL_FAMILIES for lanes in codegen.LANE_CHOICES}
    assert len(set(before.values())) == len(before), "families and lane widths have keys of their own"
    copies = []
    for source in codegen._SOURCES:
        copy = tmp_path / source.name
        text = source.read_bytes()
        copy.write_bytes(text + b"\n# an edit\n" if source.name == "kernel_template.py" else text)
        copies.append(copy)
    monkeypatch.setattr(codegen, "_SOURCES", tuple(copies))
    after = {item: codegen.cache_key(item[0], lanes=item[1]) for item in before}
    assert all(after[item] != before[item] for item in before)


_GENERATE = """
import sympy as sp
from qtoolkit.core import notation
from qtoolkit.studies.batch import codegen
x1, x2, x3, x4 = notation.STATE
kernel = codegen.ExpressionKernel(controller=-sp.Symbol("c") * sp.atan(x3), plant=(-sp.sin(x1), sp.Integer(0),
                                  sp.Integer(1), sp.Integer(0)), controller_parameters=("c",), plant_parameters=(),
                                  angles=(True, True), label="a determinism test")
print(codegen.generate_module_source(codegen.register_expression_kernel(kernel), lanes=8))
"""


def test_the_generated_source_does_not_depend_on_the_process():
    """The source (its flags included) is the same text under any string-hash seed, so a cached
    module verifies in every process (its manifest tags the bytes)."""
    import os

    texts = {subprocess.run([sys.executable, "-c", _GENERATE], capture_output=True, text=True, check=True,
                            env=dict(os.environ, PYTHONHASHSEED=seed)).stdout for seed in ("1", "2", "3")}
    assert len(texts) == 1


def _nested_inline_kernel():
    """A fresh jitted function that inlines ``stage`` three times, each ``square`` twice."""
    from numba import njit

    @njit(inline="always")
    def square(x):
        return x * x

    @njit(inline="always")
    def stage(x):
        return square(x) + square(x + 1.0)

    @njit
    def kernel(x):
        return stage(x) + stage(2.0 * x) + stage(3.0 * x)

    return kernel


def _assembly(dispatcher) -> list[str]:
    """Its assembly without the names numba numbers per translation (and the one error string that
    holds such a name, whose length follows it)."""
    import re

    (text,) = dispatcher.inspect_asm().values()
    return [re.sub(r"_ZN[A-Za-z0-9_$.]+", "SYM", line) for line in text.splitlines() if "missing Environment" not in line]


def test_kept_translations_of_inlined_helpers_give_the_same_machine_code(monkeypatch):
    from numba.core.inline_closurecall import InlineWorker

    from qtoolkit.studies.batch.inlining import memoised_inlining

    numbas = InlineWorker.run_untyped_passes
    translations = []

    def counted(self, func, enable_ssa=False):
        translations.append(func.__name__)
        return numbas(self, func, enable_ssa)

    monkeypatch.setattr(InlineWorker, "run_untyped_passes", counted)
    plain = _nested_inline_kernel()
    assert plain(1.5) == 28 * 1.5**2 + 12 * 1.5 + 3  # Σ x² + (x + 1)² over x, 2x, 3x
    assert sorted(translations) == ["square"] * 6 + ["stage"] * 3, "numba translates at every call site"
    translations.clear()
    with memoised_inlining():
        kept = _nested_inline_kernel()
        assert kept(1.5) == plain(1.5)
    assert sorted(translations) == ["square", "stage"], "each helper translated once"
    assert InlineWorker.run_untyped_passes is counted, "numba's method put back"
    assert _assembly(kept) == _assembly(plain)

"""numba's ``inline="always"``, with each inlined function translated once per compile.

numba (0.68) inlines an ``inline="always"`` function by translating its bytecode to numba IR again
at every call site (``numba.core.inline_closurecall.InlineWorker.run_untyped_passes``), and the
kernel's helpers nest: the RK4 step inlines four stages, each stage the law, the law its sines,
cosines and arctangents. Within one compile that translation is the same every time (a function
of the Python function, the SSA switch and the caller's flags, typing and target contexts), and
numba copies it before it inlines it, so :func:`memoised_inlining` keeps the first translation of
each and hands it out again.

Measured (AMD EPYC, 2026-12-25, one fresh process per compile of a family's entry points, each
pair back to back): ``quotient_unwrapped`` 33.3 s, and 26.8 s with the translations kept; ``spong``
30.3 and 25.6 s; ``quotient_wrapped`` 43.3 and 33.2 s (a slower minute). The machine code is the
same instruction for instruction: the assembly numba reports for ``simulate_runs`` and
``closed_loop_rates_many``, compared line by line with and without for each of the three families,
differs only in the generated symbol names (numba numbers each translation) and in the length of
one error string that contains such a name. So the kernels' results are the same bits
(``tests/test_batch_kernel.py`` holds a small nested case to the same comparison).

Only the child that compiles a family's kernels (:func:`qtoolkit.studies.batch.simulator.compile_module_file`)
uses it, for the duration of that compile; numba's own function is put back afterwards. When numba
no longer has the method this replaces, nothing is replaced and numba compiles as it does.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["memoised_inlining"]


def _flags_key(flags: Any) -> tuple:
    """The caller's compile flags but the SSA switch (which ``run_untyped_passes`` itself sets)."""
    return tuple(sorted((name, repr(value)) for name, value in flags.values().items() if name != "enable_ssa"))


@contextmanager
def memoised_inlining() -> Iterator[None]:
    """Within the block, numba translates each ``inline="always"`` function once per caller set-up."""
    try:
        from numba.core.inline_closurecall import InlineWorker
    except ImportError:  # another numba layout: compile as numba does
        yield
        return
    original = getattr(InlineWorker, "run_untyped_passes", None)
    if original is None:
        yield
        return
    translations: dict[tuple, Any] = {}

    def run_untyped_passes(self, func, enable_ssa=False):
        key = (func, bool(enable_ssa), _flags_key(self.flags), id(self.typingctx), id(self.targetctx),
               repr(sorted(self.locals.items())) if self.locals else "")
        found = translations.get(key)
        if found is None:
            found = translations[key] = original(self, func, enable_ssa)
        else:
            self.flags.enable_ssa = enable_ssa  # what numba's translation leaves set on the caller's flags
        return found

    InlineWorker.run_untyped_passes = run_untyped_passes
    try:
        yield
    finally:
        InlineWorker.run_untyped_passes = original

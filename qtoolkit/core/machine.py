"""The machine a figure was measured on: processor model (as ``lscpu`` names it), cores, vector
units and load, one implementation for the report's reproducibility block and the benchmarks.

Speed differs between machines (an AMD EPYC one session, an Intel Xeon with AVX-512 another), so
every measured figure is printed with these, and speeds are compared as ratios measured in one run.
Two machines that ``lscpu`` names alike can still differ (measured: the same commit's quick report
took 20 s in one session and 32 s in another, both on an "AMD EPYC"), so the benchmarks also print
:func:`speed_probe`, the time of one fixed single-core workload, to compare figures across sessions.
"""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path

__all__ = ["SPEED_PROBE_ITERATIONS", "VECTOR_FLAGS", "cpu_model", "load_average", "machine_description", "speed_probe",
           "vector_flags"]

#: The x86 vector extensions worth naming beside a speed, widest last.
VECTOR_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl")


def _cpuinfo_lines() -> list[str]:
    cpuinfo = Path("/proc/cpuinfo")
    return cpuinfo.read_text(errors="replace").splitlines() if cpuinfo.is_file() else []


def cpu_model() -> str:
    """The processor model: ``lscpu``'s "Model name" (read where lscpu reads it, /proc/cpuinfo)."""
    for line in _cpuinfo_lines():
        if line.lower().startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine() or "unknown processor"


def vector_flags() -> tuple[str, ...]:
    """Which of :data:`VECTOR_FLAGS` the processor reports (its first core's flags)."""
    for line in _cpuinfo_lines():
        if line.lower().startswith("flags"):
            present = set(line.split(":", 1)[1].split())
            return tuple(flag for flag in VECTOR_FLAGS if flag in present)
    return ()


def load_average() -> tuple[float, float, float]:
    """The 1-, 5- and 15-minute load averages (zeros where the system has none)."""
    try:
        return os.getloadavg()
    except OSError:
        return (0.0, 0.0, 0.0)


def machine_description() -> str:
    """Processor model, cores and system, in one line (the report's reproducibility block)."""
    cores = os.cpu_count() or 0
    return f"{cpu_model()}, {cores} core{'s' if cores != 1 else ''} ({platform.system()} {platform.machine()})"


#: Iterations of :func:`speed_probe`'s loop (about 0.2 s on the machines of 2026-12).
SPEED_PROBE_ITERATIONS = 1_000_000


def speed_probe(repeats: int = 3) -> float:
    """Seconds for a fixed single-core workload of the kind the toolkit's Python runs (float
    arithmetic, ``math.sin``, calls): the least of ``repeats`` timings, so that a moment of other
    work on the machine does not count. Smaller is faster; a ratio of two probes compares machines."""
    def workload() -> float:
        total, x = 0.0, 0.5
        for index in range(SPEED_PROBE_ITERATIONS):
            x = x * 0.999 + 0.001 * index % 3.0
            total += math.sin(x) * 0.5
        return total

    best = math.inf
    for _ in range(max(1, int(repeats))):
        started = time.perf_counter()
        workload()
        best = min(best, time.perf_counter() - started)
    return best

"""The machine a figure was measured on: processor model (as ``lscpu`` names it), cores, vector
units and load, one implementation for the report's reproducibility block and the benchmarks.

Speed differs between machines (an AMD EPYC one session, an Intel Xeon with AVX-512 another), so
every measured figure is printed with these, and speeds are compared as ratios measured in one run.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

__all__ = ["VECTOR_FLAGS", "cpu_model", "load_average", "machine_description", "vector_flags"]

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

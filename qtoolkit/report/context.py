"""What every report section gets (:class:`ReportContext`) and what a section is (:class:`Section`)."""

from __future__ import annotations

import datetime
import sys
from collections.abc import Callable
from dataclasses import dataclass, field

from qtoolkit.core.params import AcrobotParams
from qtoolkit.report.blocks import SectionOutput

__all__ = ["Progress", "ReportContext", "Section", "print_progress"]

Progress = Callable[[str], None]


def print_progress(line: str) -> None:
    """Default progress sink: one line on stderr, flushed."""
    print(line, file=sys.stderr, flush=True)


@dataclass
class ReportContext:
    """What every section gets: the seed, quick mode, the parameters, and a shared cache.

    ``cached(key, compute)`` runs ``compute()`` once per report, so that a result two sections
    need (for example the paper's simulations, shown in one and compared in another) is computed
    once.
    """

    seed: int
    quick: bool
    params: AcrobotParams
    date: datetime.date
    progress: Progress = print_progress
    _cache: dict = field(default_factory=dict)

    def cached(self, key: str, compute: Callable[[], object]) -> object:
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def cache_keys(self) -> frozenset[str]:
        """The keys computed so far."""
        return frozenset(self._cache)

    def cache_entries(self, keys) -> dict[str, object]:
        """The cached results under ``keys`` (what a section worker sends back with a section)."""
        return {key: self._cache[key] for key in keys}

    def adopt(self, entries: dict[str, object]) -> None:
        """Results another process of this build computed (the section worker), as if computed
        here; a key already computed here keeps its own value."""
        for key, value in entries.items():
            self._cache.setdefault(key, value)

    def computed(self, key: str) -> object | None:
        """What ``cached(key, …)`` computed, or None when no section has asked for it."""
        return self._cache.get(key)

    def choose(self, *, full, quick):
        """The full-report value or the quick one."""
        return quick if self.quick else full


@dataclass(frozen=True)
class Section:
    """One section of the report: a key, a title, and a function that computes its content.

    ``uses``: the keys of the sections whose cached results (``ReportContext.cached``) this one
    reuses; the builder never computes such a result twice: the sections run in one process, or
    the used one in the section worker and this one here after it (:mod:`qtoolkit.report.schedule`).
    ``cost``: a hint of the section's share of a full build's time [s, roughly], for balancing the
    sections between processes; the report's contents never depend on it.
    """

    key: str
    title: str
    build: Callable[[ReportContext], SectionOutput]
    uses: tuple[str, ...] = ()
    cost: float = 1.0

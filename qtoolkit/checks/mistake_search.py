"""The search for a derivation's mistakes: definitions first, then each entry's own edit.

The edits themselves are :mod:`qtoolkit.checks.mistake_location`'s; this module tries them on a
:class:`qtoolkit.checks.derivation_values.Stage` (screened on a few states, confirmed on all)
and decides which ones are findings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from qtoolkit.checks.derivation_values import Stage, per_point_centred
from qtoolkit.checks.mistake_location import EDIT_PREFERENCE, Edit, candidate_edits

__all__ = ["MAX_ALTERNATIVES", "Location", "depends_on", "disagreeing", "edit_categories", "entry_fixes",
           "explains_better", "expression_text", "locate_mistakes", "residual_probes"]

# -- locating mistakes --------------------------------------------------------------------------


def edit_categories(derivation, before: str | None = None) -> tuple[tuple[sp.Symbol, ...], ...]:
    """Symbols an edit may exchange, by kind; in a definition's edit only the definitions before it."""
    names = list(derivation.definition_symbols)
    earlier = names[:names.index(before)] if before is not None else names
    return (tuple(derivation.parameter_symbols.values()), tuple(derivation.definition_symbols[name] for name in earlier),
            tuple(derivation.q), tuple(derivation.v))


def depends_on(derivation, entry, name: str) -> bool:
    return name in derivation.dependencies(entry.expression.expr)


@dataclass
class Location:
    """What the search found: definition fixes {name: Edit}, entry fixes {entry name: Edit}, and
    for each, the other edits that would do as well ({name: [Edit]})."""

    definitions: dict[str, Edit] = field(default_factory=dict)
    entries: dict[str, Edit] = field(default_factory=dict)
    alternatives: dict[str, list[Edit]] = field(default_factory=dict)


#: At most this many equally good edits are reported besides the one preferred.
MAX_ALTERNATIVES = 3


def disagreeing(entries, stage: Stage) -> set[str]:
    return {entry.name for entry in entries if not stage.agrees(entry, entry.expression.expr)}


def locate_mistakes(derivation, entries, full: Stage, screen: Stage) -> Location:
    location = Location()
    parameters = tuple(derivation.parameter_symbols.values())
    wrong = disagreeing(entries, full)
    for _round in range(len(derivation.definitions)):
        if not wrong:
            break
        suspects = [name for name in derivation.definitions if name not in location.definitions
                    and any(depends_on(derivation, entry, name) for entry in entries if entry.name in wrong)]
        found: list[tuple[tuple[int, int], str, Edit]] = []
        for name in suspects:
            dependents = [entry for entry in entries if depends_on(derivation, entry, name)]
            categories = edit_categories(derivation, before=name)
            for edit in candidate_edits(derivation.definitions[name].expr, parameters=parameters,
                                        categories=categories, additions=categories[0] + categories[1]):
                trial = screen.values["full"].with_definition(name, edit.expression)
                fixed = broken = 0
                for entry in dependents:
                    now = screen.errors(entry, trial(entry.expression.expr))[1] <= screen.tolerance(entry)
                    if entry.name in wrong:
                        fixed += now
                    else:
                        broken += not now
                # An edit of a definition is a finding when it breaks nothing and explains more
                # than one entry, or every entry of the definition that disagrees: one entry it
                # half-explains is better explained by an edit of that entry itself.
                wrong_dependents = [entry for entry in dependents if entry.name in wrong]
                if broken or not fixed:
                    continue
                if fixed < 2 and fixed < len(wrong_dependents) and not explains_better(
                        derivation, name, edit, wrong_dependents, full, screen, parameters):
                    continue
                found.append(((fixed, -EDIT_PREFERENCE.index(edit.kind)), name, edit))
        confirmed = None
        for rank, name, edit in sorted(found, key=lambda item: item[0], reverse=True):
            trial = full.with_definition(name, edit.expression)
            now_wrong = disagreeing(entries, trial)
            if now_wrong < wrong:
                if confirmed is None:
                    confirmed = (rank, name, edit, trial, now_wrong)
                elif rank[0] == confirmed[0][0] and len(location.alternatives.setdefault(confirmed[1], [])) < MAX_ALTERNATIVES:
                    location.alternatives[confirmed[1]].append(edit)
        if confirmed is None:
            break
        _, name, edit, full, wrong = confirmed
        location.definitions[name] = edit
        screen = screen.with_definition(name, edit.expression)
    for entry in entries:
        if entry.name not in wrong:
            continue
        edits = entry_fixes(derivation, entry, full, screen, parameters, limit=1 + MAX_ALTERNATIVES)
        if edits:
            location.entries[entry.name] = edits[0]
            if len(edits) > 1:
                location.alternatives[entry.name] = edits[1:]
    return location


def entry_fixes(derivation, entry, full: Stage, screen: Stage, parameters, *, limit: int) -> list[Edit]:
    """Up to ``limit`` single edits of the entry itself that make it agree (screened, then confirmed)."""
    found = []
    categories = edit_categories(derivation)
    for edit in candidate_edits(entry.expression.expr, parameters=parameters, categories=categories,
                                additions=categories[0] + categories[1]):
        if screen.agrees(entry, edit.expression) and full.agrees(entry, edit.expression):
            found.append(edit)
            if len(found) >= limit:
                break
    return found


def explains_better(derivation, name, edit, wrong_dependents, full: Stage, screen: Stage, parameters) -> bool:
    """Does editing definition ``name`` explain its disagreeing users with fewer edits than not?

    For an edit that fixes one of several users: with it, each user still wrong must need one
    edit of its own; without it, some user must be beyond any single edit. (A definition edit
    that half-explains what edits of the entries explain fully is not the simplest account.)
    """
    trial_full, trial_screen = full.with_definition(name, edit.expression), screen.with_definition(name, edit.expression)
    remaining = [entry for entry in wrong_dependents if not trial_full.agrees(entry, entry.expression.expr)]
    if not all(entry_fixes(derivation, entry, trial_full, trial_screen, parameters, limit=1) for entry in remaining):
        return False
    return not all(entry_fixes(derivation, entry, full, screen, parameters, limit=1) for entry in wrong_dependents)


def residual_probes(entry, stage: Stage) -> dict[str, float]:
    def residual(name):
        return stage.value(entry.expression.expr, name) - stage.truth_of(entry, name)

    rest, drift, full = residual("rest"), residual("drift"), residual("full")
    if entry.group == "potential_energy":
        rest, drift, full = (per_point_centred(array, stage.point) for array in (rest, drift, full))

    def largest(array):
        value = float(np.max(np.abs(array)))
        return value if math.isfinite(value) else math.nan

    return {"positions_only": largest(rest), "velocity_dependent": largest(drift - rest),
            "input_dependent": largest(full - drift)}


def expression_text(expression) -> str:
    return sp.sstr(expression)



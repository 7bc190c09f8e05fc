"""The map between a derivation's coordinates and a robot's joints: given, tried, or identified.

Candidates are every sign and every offset among 0, ±π/2, π per revolute joint (0 per prismatic
joint). Under each, :func:`map_score` counts the entries that agree with the truth to
:data:`IDENTIFICATION_TOLERANCE` and sums their correlations with it (the tie-break).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import sympy as sp

from qtoolkit.checks.derivation_values import stage_at
from qtoolkit.core.conventions import DerivationJointMap

__all__ = ["IDENTIFICATION_TOLERANCE", "REVOLUTE_OFFSETS", "CandidateMap", "candidate_maps", "correlation",
           "given_map", "given_map_fits", "map_score"]

#: An entry "fits" a candidate joint map when it agrees to this (relative) on the screening
#: states: looser than :data:`TOLERANCE`, so that a real URDF's small departure from the model
#: class (~1e-9 … 1e-3, judged after the map is chosen) does not hide the map, and far tighter
#: than what a wrong map gives (a sine for a cosine: errors of order 1).
IDENTIFICATION_TOLERANCE = 1e-6
#: Offsets tried per revolute joint when identifying the joint map [rad], as exact numbers.
REVOLUTE_OFFSETS = (sp.Integer(0), sp.pi / 2, -sp.pi / 2, sp.pi)
# -- the joint map ------------------------------------------------------------------------------


@dataclass(frozen=True)
class CandidateMap:
    numeric: DerivationJointMap
    matrix: sp.Matrix
    offset: sp.Matrix


def given_map(derivation) -> CandidateMap | None:
    if derivation.joints is None:
        return None
    q = sp.Matrix(derivation.q)
    expressions = sp.Matrix([parsed.expr for parsed in derivation.joints])
    matrix = expressions.jacobian(q)
    offset = expressions - matrix * q
    numeric = DerivationJointMap(tuple(tuple(float(value) for value in matrix.row(i)) for i in range(matrix.rows)),
                                 tuple(float(value) for value in offset))
    return CandidateMap(numeric, matrix, offset)


def candidate_maps(robot) -> list[CandidateMap]:
    per_joint = []
    for kind in robot.joint_kinds:
        offsets = REVOLUTE_OFFSETS if kind == "revolute" else (sp.Integer(0),)
        per_joint.append([(sign, offset) for sign in (1, -1) for offset in offsets])
    maps = []
    for combination in itertools.product(*per_joint):
        signs = [sign for sign, _ in combination]
        offsets = [offset for _, offset in combination]
        maps.append(CandidateMap(DerivationJointMap.diagonal(signs, [float(offset) for offset in offsets]), sp.diag(*signs),
                         sp.Matrix(offsets)))
    return maps


def correlation(value: np.ndarray, truth: np.ndarray) -> float:
    """Pearson correlation of an entry with the truth over the samples (1 for two equal constants,
    0 when either is constant otherwise or not finite): how alike their *shapes* are, whatever a
    wrong constant does to their size."""
    if not (np.all(np.isfinite(value)) and np.all(np.isfinite(truth))):
        return 0.0
    value, truth = value - value.mean(), truth - truth.mean()
    spread = float(np.linalg.norm(value) * np.linalg.norm(truth))
    if spread == 0.0:
        return 1.0 if np.allclose(value, truth) else 0.0
    return float(np.dot(value, truth) / spread)


def map_score(derivation, entries, evidence, robot, joint_map: CandidateMap, engine: str) -> tuple[int, float]:
    """(entries that agree, Σ correlation of each entry with the truth) under ``joint_map``.

    A wrong definition or term spoils agreement under every map, so the count alone cannot tell
    the right map; the correlations can, since a wrong map changes the *form* of the truth
    (cos ↔ sin, a flipped direction) while a wrong constant only rescales it.
    """
    stage = stage_at(derivation, evidence, joint_map, robot, engine)
    agreeing, alike = 0, 0.0
    for entry in entries:
        value = stage.value(entry.expression.expr)
        relative = stage.errors(entry, value)[1]
        agreeing += relative <= IDENTIFICATION_TOLERANCE
        alike += correlation(np.asarray(value, dtype=float), stage.truth_of(entry))
    return agreeing, alike


def given_map_fits(given_score: tuple[int, float], best_score: tuple[int, float]) -> bool:
    """A given map is refuted only by a map under which *more* entries agree: correlations
    break ties between candidates but cannot refute a map (a wrong derivation can correlate
    poorly with the truth under the right map, e.g. where a wrong constant makes its γ vanish)."""
    return given_score[0] >= best_score[0]



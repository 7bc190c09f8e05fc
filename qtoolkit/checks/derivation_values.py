"""A derivation's values and the truth at the same states, entry by entry, with their errors.

:class:`DerivationValues` evaluates a derivation's definitions and entries at one state set of
the evidence (every parameter point at once: each parameter is an array over the samples), by
walking its expression trees (:class:`qtoolkit.model.tree_values.TreeEvaluator`), so that a
definition can be replaced by a candidate edit cheaply. :class:`Stage` pairs them with the truth
in the derivation's coordinates (:mod:`qtoolkit.checks.derivation_truth`) and measures each
entry's error as :data:`RELATIVE_ERROR_DEFINITION` says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from qtoolkit.checks.crosscheck import RELATIVE_ERROR_FLOOR, error_statistics
from qtoolkit.checks.derivation_truth import derivation_inputs, truth_in_derivation_coordinates
from qtoolkit.model.tree_values import TreeEvaluator

__all__ = ["RELATIVE_ERROR_DEFINITION", "TOLERANCE", "DerivationValues", "Stage",
           "per_point_centred", "stage_at"]

#: Verdict threshold on the maximum relative error. Two correct implementations of the same
#: equations agree to ~1e-12 (the engines do, measured); a wrong term misses by far more.
TOLERANCE = 1e-9
#: The relative error of an entry. The floor is a fraction of the largest magnitude the *group*
#: reaches, so that an entry that is zero in truth (bias[2] of a cart-pole) is judged on the
#: scale of its group rather than on its own rounding noise.
RELATIVE_ERROR_DEFINITION = (
    f"|a - b| / max(|b|, {RELATIVE_ERROR_FLOOR:g} * max|b| over the group's entries and samples) elementwise, "
    "b the reference, max over samples"
)

# -- the derivation's values --------------------------------------------------------------------


class DerivationValues:
    """The derivation's definitions and entries at one state set (every parameter point), with
    definitions replaceable by edits."""

    def __init__(self, derivation, inputs, parameters: dict[str, np.ndarray], overrides: dict[str, sp.Expr] | None = None) -> None:
        q, v, u = inputs
        env: dict[sp.Symbol, object] = {symbol: value for symbol, value in zip(derivation.q, q.T)}
        env.update({symbol: value for symbol, value in zip(derivation.v, v.T)})
        env[derivation.u] = u
        env.update({derivation.parameter_symbols[name]: values for name, values in parameters.items()})
        self.overrides = dict(overrides or {})
        with np.errstate(all="ignore"):
            for name, parsed in derivation.definitions.items():
                expression = self.overrides.get(name, parsed.expr)
                env[derivation.definition_symbols[name]] = TreeEvaluator(env)(expression) * np.ones(len(u))
            self.evaluate = TreeEvaluator(env)
        self.derivation, self.inputs, self.parameters = derivation, inputs, parameters

    def __call__(self, expression: sp.Expr) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.broadcast_to(self.evaluate(expression), (len(self.inputs[2]),))

    def with_definition(self, name: str, expression: sp.Expr) -> "DerivationValues":
        return DerivationValues(self.derivation, self.inputs, self.parameters, {**self.overrides, name: expression})


@dataclass
class Stage:
    """The derivation's values and the truth at every state set, for one collection of states."""

    values: dict[str, DerivationValues]
    truth: dict[str, dict[str, np.ndarray]]
    point: np.ndarray
    #: Per entry, a relative tolerance wider than :data:`TOLERANCE` where the URDF departs from
    #: the model class (:mod:`qtoolkit.checks.model_class_departure`).
    tolerances: dict[str, float] = field(default_factory=dict)

    def with_definition(self, name: str, expression: sp.Expr) -> "Stage":
        return Stage({key: value.with_definition(name, expression) for key, value in self.values.items()},
                      self.truth, self.point, self.tolerances)

    def tolerance(self, entry) -> float:
        return self.tolerances.get(entry.name, TOLERANCE)

    def value(self, expression, state_set: str = "full") -> np.ndarray:
        return self.values[state_set](expression)

    def truth_of(self, entry, state_set: str = "full") -> np.ndarray:
        values = self.truth[state_set][entry.group]
        return values if values.ndim == 1 else values[(slice(None), *entry.index)]

    def errors(self, entry, value: np.ndarray, state_set: str = "full") -> tuple[float, float]:
        truth = self.truth_of(entry, state_set)
        if not np.all(np.isfinite(value)):
            return math.nan, math.nan
        group = self.truth[state_set][entry.group]
        if entry.group == "potential_energy":
            value, truth = per_point_centred(value, self.point), per_point_centred(truth, self.point)
            group = truth
        return error_statistics(value, truth, scale=float(np.max(np.abs(group))))

    def agrees(self, entry, expression) -> bool:
        return self.errors(entry, self.value(expression))[1] <= self.tolerance(entry)


def per_point_centred(values: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Values minus their mean at each parameter point (a potential energy's zero is a convention)."""
    out = np.array(values, dtype=float)
    for label in np.unique(point):
        mask = point == label
        out[mask] -= out[mask].mean()
    return out


def stage_at(derivation, evidence, joint_map, robot, engine: str) -> Stage:
    truth = truth_in_derivation_coordinates(evidence.engine(engine), evidence.samples, joint_map.numeric, robot.actuated)
    inputs = derivation_inputs(evidence.samples, joint_map.numeric, robot.actuated)
    values = {name: DerivationValues(derivation, inputs[name], evidence.parameters) for name in inputs}
    return Stage(values, truth, evidence.point)



"""The fourth reference of a derivation check: the toolkit's own symbolic Lagrangian of the robot.

For a robot of one of the generated kinds (and for the bundled URDFs, which are generated from
them) the toolkit derives the equations of motion itself with sympy
(:mod:`qtoolkit.model.systems`, :mod:`qtoolkit.model.derivation`): two rigid links on revolute
joints, or a cart and a pole. In the kind's joint coordinates x1, x2 (rates x3, x4) and its
physical parameters, renamed to the derivation's parameter symbols, and carried through the
joint map exactly (q_joint = A q + o with A and o as exact sympy numbers), it gives every
[model] group symbolically — which is what lets a residual be *simplified* (printed − truth in
the user's own symbols) and a missing term be named.
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.notation import x1, x2, x3, x4

__all__ = ["SYMBOLIC_BUDGET_SECONDS", "OutOfTime", "SymbolicReference", "kind_lagrangian", "simplified_within_budget",
           "symbolic_reference", "time_budget"]

#: Wall-clock budget of one symbolic simplification (a residual, a missing term) [s]: sympy
#: cannot bound its own work, and a residual it cannot simplify quickly is reported as null.
SYMBOLIC_BUDGET_SECONDS = 4.0


@lru_cache(maxsize=None)
def kind_lagrangian(kind: str):
    """The kind's :class:`qtoolkit.model.derivation.LagrangianSystem` in its joint coordinates,
    physical parameter symbols, the generated URDF's damping (acrobot: b1, b2; others none)."""
    from qtoolkit.model import derivation, systems

    if kind == "acrobot":
        return derivation.derive_physical()
    if kind == "pendubot":
        physical = derivation.derive_physical()
        return derivation.euler_lagrange(physical.kinetic_energy, physical.potential_energy,
                                         parameters=physical.parameters, input_matrix=sp.Matrix([1, 0]))
    if kind == "cartpole":
        kinetic, potential = systems.cartpole_lagrangian()
        return derivation.euler_lagrange(kinetic, potential, parameters=(*systems.CARTPOLE_SYMBOLS, notation.g),
                                         input_matrix=sp.Matrix([1, 0]))
    raise ValueError(f"no symbolic model of kind {kind!r}")


@dataclass(frozen=True)
class SymbolicReference:
    """Every [model] group of the kind in the derivation's coordinates and parameter symbols."""

    kind: str
    groups: dict[str, sp.Matrix]
    renamed: dict[str, str]

    def entry(self, group: str, index: tuple[int, ...]) -> sp.Expr:
        matrix = self.groups[group]
        if group in ("kinetic_energy", "potential_energy"):
            return matrix[0, 0]
        return matrix[index[0], index[1]] if len(index) == 2 else matrix[index[0], 0]


def symbolic_reference(
    kind: str, *, q: tuple[sp.Symbol, ...], v: tuple[sp.Symbol, ...], u: sp.Symbol, matrix: sp.Matrix,
    offset: sp.Matrix, sigma: int, parameters: dict[str, sp.Symbol], values: dict[str, float],
) -> SymbolicReference:
    """The kind's groups with q_joint = matrix q + offset and τ_joint = σ B u (B the kind's actuation).

    Parameters of the kind are renamed to the derivation's symbols of the same name; a kind
    parameter the derivation does not declare takes its value from ``values`` (exact decimal).
    """
    from qtoolkit.core.numerics import decimal_rational

    system = kind_lagrangian(kind)
    rename: dict[sp.Symbol, sp.Expr] = {}
    renamed = {}
    for symbol in (*system.parameters, notation.b1, notation.b2):
        name = str(symbol)
        if name in parameters:
            rename[symbol] = parameters[name]
            renamed[name] = name
        elif name in values:
            rename[symbol] = decimal_rational(values[name])
        else:
            rename[symbol] = sp.Integer(0) if name in ("b1", "b2") else symbol
    joint_q = matrix * sp.Matrix(q) + offset
    joint_v = matrix * sp.Matrix(v)
    coordinates = {x1: joint_q[0], x2: joint_q[1], x3: joint_v[0], x4: joint_v[1]}
    substitution = {**rename, **coordinates}

    def carry(expression: sp.Expr) -> sp.Expr:
        return sp.sympify(expression).xreplace(substitution)

    n = len(q)
    mass = system.mass_matrix.applyfunc(carry)
    bias = (system.bias + system.damping).applyfunc(carry)
    gravity = system.gravity.applyfunc(carry)
    drift = system.f[n:, 0].applyfunc(carry)
    input_column = system.g[n:, 0].applyfunc(carry)
    inverse = matrix.inv()
    transposed = matrix.T
    groups = {
        "M": transposed * mass * matrix,
        "bias": transposed * bias,
        "gravity": transposed * gravity,
        "accelerations": inverse * (drift + sigma * input_column * u),
        "f": sp.Matrix([*v, *(inverse * drift)]),
        "g": sp.Matrix([*([0] * n), *(sigma * inverse * input_column)]),
        "kinetic_energy": sp.Matrix([[carry(system.kinetic_energy)]]),
        "potential_energy": sp.Matrix([[carry(system.potential_energy)]]),
    }
    return SymbolicReference(kind, groups, renamed)


# -- symbolic work under a time budget -----------------------------------------------------------


class OutOfTime(Exception):
    pass


@contextmanager
def time_budget(seconds: float):
    """Raise :class:`OutOfTime` in the block after ``seconds`` (main thread only; elsewhere no limit).

    An alarm already set by someone else (pytest-timeout's, for one) is put back afterwards with
    the time it had left, and fires at once if that ran out meanwhile; a shorter one is honoured
    (the block is not given more time than it).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(_signal, _frame):
        raise OutOfTime

    started = time.monotonic()
    outer_remaining, _ = signal.getitimer(signal.ITIMER_REAL)
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, min(seconds, outer_remaining) if outer_remaining > 0 else seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer_remaining > 0:
            signal.setitimer(signal.ITIMER_REAL, max(outer_remaining - (time.monotonic() - started), 1e-3))


def simplified_within_budget(expression: sp.Expr) -> sp.Expr | None:
    """``expression`` simplified (rational-function normal form, trig expanded), or None past the budget."""
    try:
        with time_budget(SYMBOLIC_BUDGET_SECONDS):
            expanded = sp.expand(sp.expand_trig(expression))
            together = sp.cancel(sp.together(expanded))
            numerator, denominator = sp.fraction(together)
            numerator = sp.trigsimp(sp.expand(numerator)) if sp.count_ops(numerator) < 200 else numerator
            return sp.factor_terms(numerator / denominator)
    except OutOfTime:
        return None

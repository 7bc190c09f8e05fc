r"""Lie brackets, the distributions Δ_k and the feedback-linearizability test for ẋ = f(x) + g(x) u.

Sign convention (Isidori, *Nonlinear Control Systems*, 1989, the paper's reference [2]):

.. math::

    [X, Y](x) = \frac{\partial Y}{\partial x} X(x) - \frac{\partial X}{\partial x} Y(x),
    \qquad \mathrm{ad}_f g = [f, g], \quad \mathrm{ad}_f^k g = [f, \mathrm{ad}_f^{k-1} g],

so that [X, Y] acts on functions as X(Yφ) − Y(Xφ) (for example [∂/∂x, x ∂/∂y] = ∂/∂y). The
distributions are Δ_k = span{g, ad_f g, …, ad_f^k g}; Δ_k is *involutive* when every bracket of
two of its generators lies in it, which for a distribution of constant rank r is: the augmented
matrix [g, …, ad_f^k g, [ad_f^i g, ad_f^j g] (0 ≤ i < j ≤ k)] has rank r. A single-input system
on an n-manifold is (locally, static-state) feedback linearizable iff Δ_{n−1} has rank n and
Δ_{n−2} is involutive (Khalil, *Nonlinear Systems*, 3rd ed., Theorem 13.2, the paper's [1];
Isidori, chapter 4, the paper's [2]; both use the bracket sign above).

Two independent engines compute the same brackets:

:class:`SymbolicLieEngine` (exact)
    sympy on a symbolic model. The components are rational functions of the non-angle states, of
    sin and cos of the angle states and of exact rational parameters; with t = tan(θ/2) for
    each angle θ (sin θ = 2t/(1 + t²), cos θ = (1 − t²)/(1 + t²), d/dθ = (1 + t²)/2 · d/dt) they
    become elements of the rational function field ℚ(t, v), where sympy's sparse polynomial
    arithmetic keeps every bracket in canonical (cancelled) form. The parametrisation is
    birational, so the rank over that field *is* the generic rank on the state space, and
    involutivity is decided exactly: no simplification heuristics, no tolerance.
:class:`NumericLieEngine`
    numpy on truncated Taylor polynomials (:mod:`qtoolkit.model.jets`) of f and g at sample states,
    as :class:`qtoolkit.robots.rigid_body_fields.RigidBodyInputAffineSystem` builds them from a URDF.
    A bracket of jets of order K is a jet of order K − 1, so jets of order 3 give ad_f^3 g and
    every bracket of Δ2's generators with no finite differences.

Both engines evaluate at the same sample states (:func:`sample_states`), and
:func:`assess_distribution` decides rank and involutivity there from singular values:
σ_i ≤ ``rank_tolerance`` · σ_1 counts as zero (:data:`RANK_TOLERANCE`), with all singular values
kept for reports.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray
from sympy import QQ
from sympy.polys.matrices import DomainMatrix

from qtoolkit.model import jets
from qtoolkit.model.jets import Jet

__all__ = [
    "CERTIFICATE_ATTEMPTS", "CERTIFICATE_DENOMINATORS", "CERTIFICATE_NUMERATORS", "RANK_TOLERANCE",
    "DistributionAssessment", "ExactDistribution", "FieldValues", "JetSource", "NumericLieEngine",
    "RationalFunctionField", "StateKind", "SymbolicLieEngine", "ad_label", "assess_distribution",
    "bracket_label", "bracket_pairs", "feedback_linearizable", "jet_bracket", "lie_bracket", "numerical_rank",
    "sample_states"
]

#: Singular values at or below this fraction of the largest count as zero (relative, no unit).
#: Both engines compute the vectors to rounding (~1e-14 relative), far below it; every
#: assessment reports the smallest retained and the largest discarded σ/σ_1, the gap this
#: threshold must fall into.
RANK_TOLERANCE = 1e-9

#: The rank certificate of :meth:`RationalFunctionField.generic_rank`: how many random rational
#: points it tries, and the ranges of their numerators and denominators. The points only make
#: the computation faster; the rank found does not depend on them.
CERTIFICATE_ATTEMPTS = 5
CERTIFICATE_NUMERATORS = (-40, 41)
CERTIFICATE_DENOMINATORS = (1, 30)


# -- names -----------------------------------------------------------------------------------


def ad_label(k: int) -> str:
    """The paper's notation for ad_f^k g: g, [f, g], [f, [f, g]], …"""
    return "[f, " * k + "g" + "]" * k


def bracket_label(i: int, j: int) -> str:
    """[ad_f^i g, ad_f^j g] in the paper's notation."""
    return f"[{ad_label(i)}, {ad_label(j)}]"


def bracket_pairs(k: int) -> tuple[tuple[int, int], ...]:
    """The pairs (i, j), 0 ≤ i < j ≤ k, whose brackets decide the involutivity of Δ_k."""
    return tuple((i, j) for j in range(k + 1) for i in range(j))


# -- plain sympy -------------------------------------------------------------------------------


def lie_bracket(X: sp.Matrix, Y: sp.Matrix, states: Sequence[sp.Symbol]) -> sp.Matrix:
    """[X, Y] = (∂Y/∂x) X − (∂X/∂x) Y for sympy column vectors (no simplification)."""
    coordinates = sp.Matrix(states)
    return Y.jacobian(coordinates) * X - X.jacobian(coordinates) * Y


def jet_bracket(X: Jet, Y: Jet) -> Jet:
    """[X, Y] for vector fields given as jets of shape (..., n): a jet of one order less."""
    return jets.matmul(Y.jacobian(), X) - jets.matmul(X.jacobian(), Y)


# -- the exact engine ----------------------------------------------------------------------------


class RationalFunctionField:
    """ℚ(t_angles, other states, parameters): where :class:`SymbolicLieEngine` computes.

    Parameters
    ----------
    states : sequence of sympy.Symbol
        The state coordinates, in order.
    angle_states : sequence of sympy.Symbol
        The states that are angles; they may enter only through sin and cos.
    parameters : sequence of sympy.Symbol
        Symbols kept as field generators (parameters not given numerically).
    """

    def __init__(
        self, states: Sequence[sp.Symbol], *, angle_states: Sequence[sp.Symbol],
        parameters: Sequence[sp.Symbol] = (),
    ) -> None:
        self.states = tuple(states)
        self.angle_states = tuple(angle_states)
        unknown = set(self.angle_states) - set(self.states)
        if unknown:
            raise ValueError(f"angle states {sorted(map(str, unknown))} are not states")
        self.parameters = tuple(parameters)
        self.half_angle_symbols = {angle: sp.Symbol(f"t_{angle}") for angle in self.angle_states}
        generator_symbols = [self.half_angle_symbols.get(state, state) for state in self.states]
        self.domain = QQ.frac_field(*generator_symbols, *self.parameters)
        self.field = self.domain.field
        self.state_generators = self.field.gens[: len(self.states)]
        self._generator_symbols = tuple(generator_symbols)
        self._substitution = {}
        for angle, half in self.half_angle_symbols.items():
            self._substitution[sp.sin(angle)] = 2 * half / (1 + half**2)
            self._substitution[sp.cos(angle)] = (1 - half**2) / (1 + half**2)

    def convert(self, expression: sp.Expr):
        """A sympy expression as a field element (ValueError if it is not of the field's form)."""
        expanded = sp.expand_trig(sp.sympify(expression))
        substituted = expanded.xreplace(self._substitution) if self._substitution else expanded
        allowed = set(self._generator_symbols) | set(self.parameters)
        left = substituted.free_symbols - allowed
        if left:
            raise ValueError(
                f"expression is not rational in the states, sin/cos of the angles and the "
                f"parameters {sorted(map(str, self.parameters))}: {sorted(map(str, left))} remain"
            )
        try:
            return self.field.from_expr(sp.together(substituted))
        except (ValueError, TypeError, sp.PolynomialError) as error:
            raise ValueError(f"expression is not rational in the field's generators: {error}") from None

    def vector(self, matrix: sp.Matrix) -> tuple:
        """A sympy column vector as a tuple of field elements."""
        return tuple(self.convert(entry) for entry in matrix)

    def derivative(self, element, index: int):
        """∂/∂x_index: with t = tan(θ/2), ∂/∂θ = (1 + t²)/2 ∂/∂t."""
        generator = self.state_generators[index]
        if self.states[index] in self.half_angle_symbols:
            return element.diff(generator) * (1 + generator**2) / 2
        return element.diff(generator)

    def bracket(self, X: tuple, Y: tuple) -> tuple:
        """[X, Y] = (∂Y/∂x) X − (∂X/∂x) Y, exactly."""
        n = len(self.states)
        return tuple(
            sum(
                (self.derivative(Y[i], j) * X[j] - self.derivative(X[i], j) * Y[j] for j in range(n)),
                self.field.zero,
            )
            for i in range(n)
        )

    def to_expression(self, element) -> sp.Expr:
        """A field element back in the states: t_θ = sin θ / (1 + cos θ), lightly simplified."""
        back = {half: sp.sin(angle) / (1 + sp.cos(angle)) for angle, half in self.half_angle_symbols.items()}
        return sp.factor(sp.trigsimp(sp.together(element.as_expr().xreplace(back))))

    # -- exact evaluation ----------------------------------------------------------------------

    def _point_values(self, state: Sequence[float]) -> list:
        values = []
        for symbol, value in zip(self.states, state):
            if symbol in self.half_angle_symbols:
                value = np.tan(float(value) / 2.0)
            # A Fraction, not core.numerics.exact_rational's sympy Rational: the ground domain QQ
            # takes numerator and denominator, and Fraction is the exact value of the float as well.
            fraction = Fraction(float(value))
            values.append(QQ(fraction.numerator, fraction.denominator))
        return values

    def evaluate(self, elements: Sequence, states: ArrayLike) -> NDArray[np.float64]:
        """Field elements at float states (..., n), *exactly*, then rounded: shape (..., len).

        Each state is converted to the rational number it exactly is (angles through the float
        t = tan(θ/2)); numerator and denominator are evaluated in exact rational arithmetic.
        """
        if self.parameters:
            raise ValueError("cannot evaluate at states while parameters are symbols")
        states = np.asarray(states, dtype=float)
        flat = states.reshape(-1, states.shape[-1])
        out = np.empty((flat.shape[0], len(elements)))
        for row, state in enumerate(flat):
            point = self._point_values(state)
            for column, element in enumerate(elements):
                denominator = element.denom(*point)
                if denominator == 0:
                    out[row, column] = np.nan
                    continue
                value = element.numer(*point) / denominator
                out[row, column] = float(Fraction(int(value.numerator), int(value.denominator)))
        return out.reshape(states.shape[:-1] + (len(elements),))

    def exact_matrix_at(self, columns: Sequence[tuple], point: Sequence) -> DomainMatrix | None:
        """The columns at an exact rational point, over ℚ (None if a denominator vanishes)."""
        rows = []
        for i in range(len(self.states)):
            row = []
            for column in columns:
                denominator = column[i].denom(*point)
                if denominator == 0:
                    return None
                row.append(column[i].numer(*point) / denominator)
            rows.append(row)
        return DomainMatrix(rows, (len(rows), len(columns)), QQ)

    def generic_rank(self, columns: Sequence[tuple], *, seed: int = 0) -> int:
        """The rank of the matrix with these columns over the field: the generic rank.

        A cheap certificate first: the exact rank at a seeded random rational point is a lower
        bound, and equals the generic rank when it is already full. Otherwise the rank is
        computed over the field itself (exact fraction-free elimination). ``seed`` only chooses
        the points of the certificate, never the rank.
        """
        full = min(len(self.states), len(columns))
        rng = np.random.default_rng(seed)
        for _attempt in range(CERTIFICATE_ATTEMPTS):
            point = [
                QQ(int(rng.integers(*CERTIFICATE_NUMERATORS)), int(rng.integers(*CERTIFICATE_DENOMINATORS)))
                for _ in range(len(self.field.gens))
            ]
            matrix = self.exact_matrix_at(columns, point)
            if matrix is not None:
                if matrix.rank() == full:
                    return full
                break
        rows = [[column[i] for column in columns] for i in range(len(self.states))]
        return DomainMatrix(rows, (len(rows), len(columns)), self.domain).rank()

    def span_coefficients(self, columns: Sequence[tuple], target: tuple) -> tuple | None:
        """Coefficients a with target = Σ a_i columns_i over the field, or None if not in the span.

        ``columns`` must be independent over the field.
        """
        rows = [[column[i] for column in columns] + [target[i]] for i in range(len(self.states))]
        augmented = DomainMatrix(rows, (len(rows), len(columns) + 1), self.domain)
        reduced, pivots = augmented.rref()
        if len(columns) in pivots:
            return None
        entries = reduced.to_list()
        return tuple(entries[row][-1] / entries[row][column] for row, column in enumerate(pivots))


@dataclass(frozen=True)
class FieldValues:
    """ad_f^k g (k ≤ ``depth``) and the brackets of Δ_{involutivity_depth}'s generators at states.

    ``generators`` has shape (N, n, depth + 1): column k is ad_f^k g. ``brackets`` maps (i, j)
    to an (N, n) array of [ad_f^i g, ad_f^j g].
    """

    states: NDArray[np.float64]
    generators: NDArray[np.float64]
    brackets: dict[tuple[int, int], NDArray[np.float64]]


@dataclass(frozen=True)
class ExactDistribution:
    """Generic rank and involutivity of Δ_k decided over the rational function field.

    ``bracket_in_span`` says, bracket by bracket, whether [ad_f^i g, ad_f^j g] lies in Δ_k
    generically (which brackets break involutivity). ``span_coefficients`` maps each bracket
    (i, j) to its coefficients on the generators when Δ_k is involutive and of full column rank
    (field elements; see :meth:`SymbolicLieEngine.describe_coefficients`).
    """

    k: int
    rank: int
    augmented_rank: int | None
    involutive: bool | None
    bracket_in_span: dict[tuple[int, int], bool] = field(default_factory=dict)
    span_coefficients: dict[tuple[int, int], tuple] = field(default_factory=dict)


class SymbolicLieEngine:
    """Exact brackets of ẋ = f(x) + g(x) u over ℚ(t, v) (see the module docstring).

    Parameters
    ----------
    drift, input_field : sympy.Matrix
        f and g, n×1, rational in the non-angle states and in sin/cos of the angle states,
        with exact rational coefficients (or the ``parameters`` as symbols).
    states, angle_states, parameters
        As for :class:`RationalFunctionField`.
    """

    def __init__(
        self, drift: sp.Matrix, input_field: sp.Matrix, states: Sequence[sp.Symbol], *,
        angle_states: Sequence[sp.Symbol], parameters: Sequence[sp.Symbol] = (),
    ) -> None:
        self.space = RationalFunctionField(states, angle_states=angle_states, parameters=parameters)
        self.f = self.space.vector(drift)
        self.g = self.space.vector(input_field)
        self._ad: list[tuple] = [self.g]
        self._brackets: dict[tuple[int, int], tuple] = {}

    @property
    def dimension(self) -> int:
        """n, the number of states."""
        return len(self.space.states)

    def ad(self, k: int) -> tuple:
        """ad_f^k g (cached)."""
        while len(self._ad) <= k:
            self._ad.append(self.space.bracket(self.f, self._ad[-1]))
        return self._ad[k]

    def bracket(self, i: int, j: int) -> tuple:
        """[ad_f^i g, ad_f^j g] (cached)."""
        if (i, j) not in self._brackets:
            self._brackets[(i, j)] = self.space.bracket(self.ad(i), self.ad(j))
        return self._brackets[(i, j)]

    def exact_distribution(self, k: int, *, involutivity: bool = True) -> ExactDistribution:
        """Generic rank of Δ_k and, if asked, whether it is involutive (exact)."""
        generators = [self.ad(index) for index in range(k + 1)]
        rank = self.space.generic_rank(generators)
        if not involutivity:
            return ExactDistribution(k=k, rank=rank, augmented_rank=None, involutive=None)
        pairs = bracket_pairs(k)
        brackets = [self.bracket(i, j) for i, j in pairs]
        augmented_rank = self.space.generic_rank(generators + brackets) if brackets else rank
        involutive = augmented_rank == rank
        in_span = {
            pair: involutive or self.space.generic_rank(generators + [bracket]) == rank
            for pair, bracket in zip(pairs, brackets)
        }
        coefficients: dict[tuple[int, int], tuple] = {}
        if involutive and rank == len(generators):
            for pair, bracket in zip(pairs, brackets):
                solution = self.space.span_coefficients(generators, bracket)
                if solution is None:  # pragma: no cover - contradicts the rank computation
                    raise ArithmeticError(f"bracket {pair} is not in the span although ranks agree")
                coefficients[pair] = solution
        return ExactDistribution(
            k=k, rank=rank, augmented_rank=augmented_rank, involutive=involutive, bracket_in_span=in_span,
            span_coefficients=coefficients,
        )

    def describe_coefficients(self, coefficients: tuple) -> tuple[sp.Expr, ...]:
        """Span coefficients as expressions in the states (sin/cos of the angles)."""
        return tuple(self.space.to_expression(coefficient) for coefficient in coefficients)

    def values(self, states: ArrayLike, *, depth: int, involutivity_depth: int) -> FieldValues:
        """ad_f^k g for k ≤ depth and the brackets of Δ_{involutivity_depth}, evaluated exactly."""
        states = np.asarray(states, dtype=float)
        n = self.dimension
        generators = np.stack([self.space.evaluate(self.ad(k), states) for k in range(depth + 1)], axis=-1)
        brackets = {
            pair: self.space.evaluate(self.bracket(*pair), states) for pair in bracket_pairs(involutivity_depth)
        }
        assert generators.shape == states.shape[:-1] + (n, depth + 1)
        return FieldValues(states=states, generators=generators, brackets=brackets)


# -- the numeric engine --------------------------------------------------------------------------

#: (states (N, n), order) → (f, g) as jets of shape (N, n).
JetSource = Callable[[NDArray[np.float64], int], tuple[Jet, Jet]]


class NumericLieEngine:
    """Brackets of jets of f and g at sample states (see the module docstring).

    Parameters
    ----------
    jet_source : callable
        ``jet_source(states, order)`` returns the jets of f and g at ``states`` (N, n), each of
        shape (N, n) and order ≥ ``order``.
    """

    def __init__(self, jet_source: JetSource) -> None:
        self.jet_source = jet_source

    @staticmethod
    def required_order(depth: int, involutivity_depth: int) -> int:
        """Jet order that ad_f^depth g (order 0) and Δ_{involutivity_depth}'s brackets need."""
        return max(depth, involutivity_depth + 1)

    def ad_jets(self, states: ArrayLike, *, depth: int, order: int) -> list[Jet]:
        """Jets of ad_f^k g for k ≤ depth (ad_f^k g has order ``order`` − k)."""
        f, g = self.jet_source(np.asarray(states, dtype=float), order)
        sequence = [g.truncate(order)]
        for _ in range(depth):
            sequence.append(jet_bracket(f, sequence[-1]))
        return sequence

    def values(self, states: ArrayLike, *, depth: int, involutivity_depth: int) -> FieldValues:
        """ad_f^k g for k ≤ depth and the brackets of Δ_{involutivity_depth}, from jets."""
        states = np.asarray(states, dtype=float)
        order = self.required_order(depth, involutivity_depth)
        sequence = self.ad_jets(states, depth=depth, order=order)
        generators = np.stack([jet.value for jet in sequence], axis=-1)
        brackets = {
            (i, j): jet_bracket(sequence[i], sequence[j]).value for i, j in bracket_pairs(involutivity_depth)
        }
        return FieldValues(states=states, generators=generators, brackets=brackets)


# -- sample states ----------------------------------------------------------------------------

StateKind = str  # "angle" [rad], "position" [m] or "rate" [rad/s or m/s]


def sample_states(kinds: Sequence[StateKind], count: int, *, seed: int, rate_scale: float = 1.0) -> NDArray[np.float64]:
    """Seeded sample states: angles uniform in [−π, π], positions uniform in [−1, 1] m, rates
    normal with standard deviation ``rate_scale``; shape (count, len(kinds)).

    Unlike :func:`qtoolkit.core.sampling.sample_paper_states`, which draws the paper's two angles
    and two rates block by block, this draws one column after another, each by its kind, so that
    it serves any system: a cart-pole has a position where the acrobot has an angle. The two
    draw orders give different states from the same seed, so neither can stand in for the other.
    """
    if count < 1:
        raise ValueError(f"count must be ≥ 1, got {count}")
    rng = np.random.default_rng(seed)
    columns = []
    for kind in kinds:
        if kind == "angle":
            columns.append(rng.uniform(-np.pi, np.pi, count))
        elif kind == "position":
            columns.append(rng.uniform(-1.0, 1.0, count))
        elif kind == "rate":
            columns.append(rng.normal(0.0, rate_scale, count))
        else:
            raise ValueError(f"unknown state kind {kind!r} (angle, position or rate)")
    return np.column_stack(columns)


# -- deciding rank and involutivity at sample points -------------------------------------------


def numerical_rank(singular_values: NDArray[np.float64], rank_tolerance: float) -> NDArray[np.int64]:
    """Count of σ_i > rank_tolerance · σ_1, per row of a (N, m) array of descending σ."""
    largest = singular_values[..., :1]
    return np.sum(singular_values > rank_tolerance * largest, axis=-1) * (largest[..., 0] > 0)


def _retained_and_discarded(
    relative: NDArray[np.float64], ranks: NDArray[np.int64]
) -> tuple[float | None, float | None]:
    """min over samples of the smallest retained σ/σ_1, max of the largest discarded σ/σ_1."""
    retained = [row[rank - 1] for row, rank in zip(relative, ranks) if rank >= 1]
    discarded = [row[rank] for row, rank in zip(relative, ranks) if rank < row.shape[0]]
    return (float(min(retained)) if retained else None, float(max(discarded)) if discarded else None)


@dataclass(frozen=True)
class DistributionAssessment:
    """Rank and involutivity of Δ_k at N sample states, from singular values.

    ``singular_values`` (N, min(n, k + 1)) are those of [g, …, ad_f^k g]; ``augmented_singular_values``
    those of the augmented matrix with the brackets of :func:`bracket_pairs`. ``ranks`` and
    ``augmented_ranks`` count σ_i > ``rank_tolerance`` σ_1. ``involutive`` is True when the
    augmented rank equals the rank at every sample (None when no bracket was evaluated).
    ``*_smallest_retained`` / ``*_largest_discarded`` are relative (σ/σ_1): the minimum over
    samples of the smallest singular value counted, and the maximum of the largest not counted
    (None when there is none) — the gap a reader needs to trust the decision.
    """

    k: int
    rank_tolerance: float
    singular_values: NDArray[np.float64]
    ranks: NDArray[np.int64]
    augmented_singular_values: NDArray[np.float64] | None
    augmented_ranks: NDArray[np.int64] | None
    bracket_ranks: dict[tuple[int, int], NDArray[np.int64]] = field(default_factory=dict)

    @property
    def bracket_in_span(self) -> dict[tuple[int, int], bool]:
        """Per bracket: rank [generators, bracket] = rank at every sample."""
        return {pair: bool(np.all(ranks == self.ranks)) for pair, ranks in self.bracket_ranks.items()}

    @property
    def rank(self) -> int:
        """The rank at the samples (the largest, if it is not constant)."""
        return int(self.ranks.max())

    @property
    def constant_rank(self) -> bool:
        """Whether every sample has the same rank."""
        return bool(np.all(self.ranks == self.ranks[0]))

    @property
    def involutive(self) -> bool | None:
        """Augmented rank = rank at every sample (None if no brackets were evaluated)."""
        if self.augmented_ranks is None:
            return None
        return bool(np.all(self.augmented_ranks == self.ranks))

    @property
    def min_singular_value(self) -> float:
        """min over samples of σ_{k+1}, the smallest singular value of the k + 1 generators."""
        return float(self.singular_values[:, -1].min())

    @property
    def min_relative_singular_value(self) -> float:
        """min over samples of σ_{k+1}/σ_1."""
        return float((self.singular_values[:, -1] / self.singular_values[:, 0]).min())

    @cached_property
    def generator_gap(self) -> tuple[float | None, float | None]:
        """(smallest retained, largest discarded) relative singular values of the generators."""
        relative = self.singular_values / self.singular_values[:, :1]
        return _retained_and_discarded(relative, self.ranks)

    @cached_property
    def augmented_gap(self) -> tuple[float | None, float | None]:
        """(smallest retained, largest discarded) relative singular values, augmented matrix."""
        if self.augmented_singular_values is None:
            return (None, None)
        relative = self.augmented_singular_values / self.augmented_singular_values[:, :1]
        return _retained_and_discarded(relative, self.augmented_ranks)


def assess_distribution(
    values: FieldValues, k: int, *, rank_tolerance: float = RANK_TOLERANCE, involutivity: bool = True
) -> DistributionAssessment:
    """Rank and (if asked) involutivity of Δ_k at the states of ``values``."""
    if not 0.0 < rank_tolerance < 1.0:
        raise ValueError(f"rank_tolerance must lie in (0, 1), got {rank_tolerance}")
    generators = values.generators[..., : k + 1]
    singular = np.linalg.svd(generators, compute_uv=False)
    ranks = numerical_rank(singular, rank_tolerance)
    augmented_singular = augmented_ranks = None
    bracket_ranks: dict[tuple[int, int], NDArray[np.int64]] = {}
    pairs = bracket_pairs(k)
    if involutivity:
        if pairs:
            missing = [pair for pair in pairs if pair not in values.brackets]
            if missing:
                raise ValueError(f"brackets {missing} were not evaluated")
            augmented = np.concatenate(
                [generators] + [values.brackets[pair][..., None] for pair in pairs], axis=-1
            )
            augmented_singular = np.linalg.svd(augmented, compute_uv=False)
            augmented_ranks = numerical_rank(augmented_singular, rank_tolerance)
            for pair in pairs:
                single = np.concatenate([generators, values.brackets[pair][..., None]], axis=-1)
                bracket_ranks[pair] = numerical_rank(np.linalg.svd(single, compute_uv=False), rank_tolerance)
        else:
            augmented_singular, augmented_ranks = singular, ranks
    return DistributionAssessment(
        k=k, rank_tolerance=rank_tolerance, singular_values=singular, ranks=ranks,
        augmented_singular_values=augmented_singular, augmented_ranks=augmented_ranks,
        bracket_ranks=bracket_ranks,
    )


def feedback_linearizable(n: int, ranks: dict[int, int], involutive: dict[int, bool | None]) -> bool | None:
    """Isidori's test for one input: rank Δ_{n−1} = n and Δ_{n−2} involutive (None if unknown)."""
    if ranks.get(n - 1) is None:
        return None
    if ranks[n - 1] < n:
        return False
    verdict = involutive.get(n - 2)
    return None if verdict is None else bool(verdict)

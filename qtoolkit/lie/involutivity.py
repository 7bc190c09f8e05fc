r"""The involutivity study: Δ0 … Δ3 of the acrobot, the pendubot and the cart-pole, and the paper's claims.

For a system ẋ = f(x) + g(x) u on ℝ⁴ the study computes Δ_k = span{g, ad_f g, …, ad_f^k g} for
k ≤ 3 (rank) and the involutivity of Δ0, Δ1, Δ2, by

``symbolic``
    :class:`~qtoolkit.lie.brackets.SymbolicLieEngine` on the model of :mod:`qtoolkit.model.systems`
    (exact generic rank and involutivity, then exact values at the sample states);
``numeric``
    :class:`~qtoolkit.lie.brackets.NumericLieEngine` on the jets of the URDF model (Pinocchio).

At the states both are judged by :func:`qtoolkit.lie.brackets.assess_distribution` (σ ≤
:data:`~qtoolkit.lie.brackets.RANK_TOLERANCE` · σ_1 counts as zero) and their vectors are compared
entry by entry (:data:`AGREEMENT_TOLERANCE`). For a named system the symbolic engine also decides
Δ0 and Δ1 with the parameters as *symbols* (lumped c1–c5 for the two-link arms): "involutive" is
then an identity valid for every parameter value, "not involutive" holds for generic values.

The feedback-linearizability test (one input, n = 4) is rank Δ3 = 4 and Δ2 involutive. The
paper's claims about these distributions (:data:`qtoolkit.paper.distributions.PAPER_CLAIMS`)
receive a verdict each. The results are data (``to_json_dict`` is the JSON of ``qtoolkit
involutivity``); their text is the command's and the report's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.jsonable import finite_or_none
from qtoolkit.lie import brackets as lie
from qtoolkit.model import systems
from qtoolkit.model.cache import persistent, variant_of
from qtoolkit.paper.distributions import PAPER_CLAIMS, PaperClaim

__all__ = [
    "AGREEMENT_TOLERANCE", "DISTRIBUTION_DEPTH", "INVOLUTIVITY_DEPTH", "METHODS", "STATE_DIMENSION",
    "ClaimVerdict", "DistributionResult", "EngineAgreement", "GeneralParameterResult", "InvolutivityStudy",
    "Method", "compare_engines", "general_parameter_results", "run_study", "symbolic_engine"
]

#: n: the systems studied have four states (two coordinates and their rates).
STATE_DIMENSION = 4
#: Δ_k computed for k ≤ this (n − 1: the rank condition of feedback linearization).
DISTRIBUTION_DEPTH = STATE_DIMENSION - 1
#: Involutivity decided for k ≤ this (n − 2).
INVOLUTIVITY_DEPTH = STATE_DIMENSION - 2
#: Largest relative difference allowed between the two engines' vectors. The engines share no
#: code and both are exact up to rounding (they agree to ~1e-14), so anything larger is a defect.
AGREEMENT_TOLERANCE = 1e-9
#: Methods, in the order results are listed.
METHODS = ("symbolic", "numeric")

Method = Literal["symbolic", "numeric"]


# -- results -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DistributionResult:
    """Δ_k by one method.

    ``rank`` and ``involutive`` are the method's decision: exact (over the function field) for
    ``symbolic``, from the singular values at every sample for ``numeric``. The singular-value
    figures are at the sample states for both (see :class:`qtoolkit.lie.brackets.DistributionAssessment`).
    ``involutive`` of Δ3 is True when its rank is n (the whole tangent space) and None when its
    brackets were not computed. ``samples_agree`` (symbolic only) says whether the decisions at
    the samples equal the exact ones.
    """

    name: str
    k: int
    method: Method
    generators: tuple[str, ...]
    brackets: tuple[str, ...]
    rank: int
    involutive: bool | None
    exact: bool
    constant_rank: bool
    augmented_rank: int | None
    assessment: lie.DistributionAssessment
    samples_agree: bool | None
    bracket_in_span: dict[str, bool] = field(default_factory=dict)

    def to_json(self) -> dict:
        """The JSON object of ``qtoolkit involutivity --json``."""
        retained, discarded = self.assessment.generator_gap
        augmented_retained, augmented_discarded = self.assessment.augmented_gap
        augmented = self.assessment.augmented_singular_values
        return {
            "name": self.name,
            "generators": list(self.generators),
            "brackets": list(self.brackets),
            "method": self.method,
            "rank": self.rank,
            "involutive": self.involutive,
            "exact": self.exact,
            "constant_rank": self.constant_rank,
            "augmented_rank": self.augmented_rank,
            "brackets_in_span": self.bracket_in_span,
            "min_singular_value": self.assessment.min_singular_value,
            "min_relative_singular_value": self.assessment.min_relative_singular_value,
            "smallest_retained_relative": finite_or_none(retained),
            "largest_discarded_relative": finite_or_none(discarded),
            "augmented_smallest_retained_relative": finite_or_none(augmented_retained),
            "augmented_largest_discarded_relative": finite_or_none(augmented_discarded),
            "samples_agree_with_exact": self.samples_agree,
            "singular_values": self.assessment.singular_values.tolist(),
            "augmented_singular_values": None if augmented is None else augmented.tolist(),
        }


@dataclass(frozen=True)
class GeneralParameterResult:
    """Δ_k decided exactly with the parameters as symbols.

    Involutive means the bracket lies in the span identically in the parameters (for every
    value); not involutive means for generic values (all but a lower-dimensional set).
    ``span`` writes each bracket on the generators when involutive.
    """

    name: str
    k: int
    parameters: tuple[str, ...]
    rank: int
    involutive: bool
    span: tuple[str, ...]

    def to_json(self) -> dict:
        return {"name": self.name, "parameters": list(self.parameters), "rank": self.rank,
                "involutive": self.involutive, "span": list(self.span)}


@dataclass(frozen=True)
class EngineAgreement:
    """Largest relative difference, per vector, between the symbolic and the numeric values.

    For each of ad_f^k g and the brackets: max over samples and components of |a − b| divided by
    the largest |b| (symbolic value) over the samples.
    """

    tolerance: float
    differences: dict[str, float]

    @property
    def max_relative_difference(self) -> float:
        return max(self.differences.values())

    @property
    def agree(self) -> bool:
        return self.max_relative_difference <= self.tolerance

    def to_json(self) -> dict:
        return {"tolerance": self.tolerance, "max_relative_difference": self.max_relative_difference,
                "agree": self.agree, "per_vector": self.differences}


@dataclass(frozen=True)
class ClaimVerdict:
    """A paper claim and what each method found: ``holds``, ``fails``, ``engines disagree``,
    ``undecided``."""

    claim: PaperClaim
    found: dict[str, bool | None]
    verdict: str

    def to_json(self) -> dict:
        claim = self.claim
        return {
            "id": claim.id, "where": claim.where, "quote": claim.quote, "premise": claim.premise,
            "property": claim.property,
            "distribution": None if claim.distribution is None else f"Delta{claim.distribution}",
            "expected": claim.expected, "found": self.found, "verdict": self.verdict,
        }


@dataclass(frozen=True)
class InvolutivityStudy:
    """Everything ``qtoolkit involutivity`` prints, and the report typesets.

    ``states`` are the sample states (N, 4) in the system's coordinates (for a named system, the
    coordinates of :mod:`qtoolkit.model.systems`, which are its URDF's joint coordinates).
    """

    system: str
    title: str
    urdf: str | None
    methods: tuple[str, ...]
    samples: int
    seed: int
    rank_tolerance: float
    state_kinds: tuple[str, ...]
    states: NDArray[np.float64]
    distributions: tuple[DistributionResult, ...]
    feedback_linearizable_by_method: dict[str, bool | None]
    agreement: EngineAgreement | None
    claims: tuple[ClaimVerdict, ...]
    general_parameters: tuple[GeneralParameterResult, ...]
    numeric_model: dict | None = None
    problems: tuple[str, ...] = field(default=())

    @property
    def feedback_linearizable(self) -> bool | None:
        """The methods' common verdict (None if they differ or none decided)."""
        verdicts = set(self.feedback_linearizable_by_method.values())
        return verdicts.pop() if len(verdicts) == 1 else None

    @property
    def self_consistent(self) -> bool:
        """No disagreement between the engines, nor between the symbolic exact and sample decisions."""
        return not self.problems

    def to_json_dict(self) -> dict:
        """The JSON object of ``qtoolkit involutivity --json``."""
        return {
            "system": self.system,
            "title": self.title,
            "urdf": self.urdf,
            "methods": list(self.methods),
            "samples": self.samples,
            "seed": self.seed,
            "sampling": "angles uniform in [-pi, pi], positions uniform in [-1, 1] m, rates normal "
            "with standard deviation 1 (rad/s or m/s)",
            "state_kinds": list(self.state_kinds),
            "rank_tolerance": self.rank_tolerance,
            "rank_rule": "singular values <= rank_tolerance * largest singular value count as zero",
            "distributions": [result.to_json() for result in self.distributions],
            "feedback_linearizable": self.feedback_linearizable,
            "feedback_linearizable_by_method": self.feedback_linearizable_by_method,
            "feedback_linearizability_test": "rank Delta3 = 4 and Delta2 involutive",
            "agreement": None if self.agreement is None else self.agreement.to_json(),
            "claims": [verdict.to_json() for verdict in self.claims],
            "general_parameters": [result.to_json() for result in self.general_parameters],
            "numeric_model": self.numeric_model,
            "self_consistent": self.self_consistent,
            "problems": list(self.problems),
        }


# -- the computation -------------------------------------------------------------------------------


@lru_cache(maxsize=None)
def symbolic_engine(name: str) -> lie.SymbolicLieEngine:
    """The exact engine on a named system's model (cached per process)."""
    model = systems.named_system(name)
    return lie.SymbolicLieEngine(model.drift, model.input_field, model.states, angle_states=model.angle_states)


@lru_cache(maxsize=None)
def general_parameter_results(name: str) -> tuple[GeneralParameterResult, ...]:
    """Δ0 and Δ1 of a named system with its parameters as symbols (cached per process and on disk,
    like the derivations: 1-2 s of exact algebra per system, measured, that depend on the code alone)."""
    if name not in systems.SYSTEM_NAMES:  # also keeps the cache entry's name one of three
        raise InputError(f"unknown system {name!r} (choose from {', '.join(systems.SYSTEM_NAMES)})")
    return persistent(f"involutivity_general_{name}")(lambda: _general_parameter_results(name))()


def _general_parameter_results(name: str) -> tuple[GeneralParameterResult, ...]:
    model = systems.named_system(name, parameters="symbols")
    parameters = model.parameter_symbols
    engine = lie.SymbolicLieEngine(
        model.drift, model.input_field, model.states, angle_states=model.angle_states, parameters=parameters
    )
    results = []
    for k in (0, 1):
        exact = engine.exact_distribution(k)
        span = []
        for (i, j), coefficients in exact.span_coefficients.items():
            terms = " + ".join(
                f"({expression})·{lie.ad_label(index)}"
                for index, expression in enumerate(engine.describe_coefficients(coefficients))
                if expression != 0
            )
            span.append(f"{lie.bracket_label(i, j)} = {terms or '0'}")
        results.append(GeneralParameterResult(
            name=f"Delta{k}", k=k, parameters=tuple(map(str, parameters)), rank=exact.rank,
            involutive=bool(exact.involutive), span=tuple(span),
        ))
    return tuple(results)


def _distribution_result(
    k: int, method: Method, *, rank: int, involutive: bool | None, augmented_rank: int | None,
    assessment: lie.DistributionAssessment, samples_agree: bool | None,
    bracket_in_span: dict[tuple[int, int], bool],
) -> DistributionResult:
    """Δ_k by one method, named; beyond :data:`INVOLUTIVITY_DEPTH` (no brackets computed) Δ_k
    counts as involutive when it is the whole tangent space."""
    if k > INVOLUTIVITY_DEPTH:
        involutive = True if rank == STATE_DIMENSION else None
    return DistributionResult(
        name=f"Delta{k}",
        k=k,
        method=method,
        generators=tuple(lie.ad_label(index) for index in range(k + 1)),
        brackets=tuple(lie.bracket_label(i, j) for i, j in lie.bracket_pairs(k)) if k <= INVOLUTIVITY_DEPTH else (),
        rank=rank,
        involutive=involutive,
        exact=method == "symbolic",
        constant_rank=assessment.constant_rank,
        augmented_rank=augmented_rank,
        assessment=assessment,
        samples_agree=samples_agree,
        bracket_in_span={lie.bracket_label(*pair): value for pair, value in bracket_in_span.items()},
    )


def _require_finite(values: lie.FieldValues, method: str) -> None:
    arrays = [values.generators, *values.brackets.values()]
    if not all(np.all(np.isfinite(array)) for array in arrays):
        rows = sorted({int(row) for array in arrays for row in np.nonzero(~np.isfinite(array))[0]})
        raise ComputationFailed(
            f"{method}: the vector fields are singular at sample state(s) {rows}; change --seed"
        )


def _symbolic_results(
    name: str, states: NDArray[np.float64], rank_tolerance: float
) -> tuple[list[DistributionResult], lie.FieldValues, list[str]]:
    """The exact engine's decisions and values at ``states`` (cached on disk per system, states and
    tolerance, like the derivations: exact arithmetic that depends on the code and its inputs
    alone; measured 2.9 s for the acrobot at 100 states)."""
    states = np.ascontiguousarray(states, dtype=float)
    variant = variant_of(name, states.shape, states.tobytes(), float(rank_tolerance), DISTRIBUTION_DEPTH,
                         INVOLUTIVITY_DEPTH)
    return persistent(f"involutivity_symbolic_{name}", variant=variant)(
        lambda: _computed_symbolic_results(name, states, rank_tolerance))()


def _computed_symbolic_results(
    name: str, states: NDArray[np.float64], rank_tolerance: float
) -> tuple[list[DistributionResult], lie.FieldValues, list[str]]:
    engine = symbolic_engine(name)
    values = engine.values(states, depth=DISTRIBUTION_DEPTH, involutivity_depth=INVOLUTIVITY_DEPTH)
    _require_finite(values, "symbolic")
    results, problems = [], []
    for k in range(DISTRIBUTION_DEPTH + 1):
        test_involutivity = k <= INVOLUTIVITY_DEPTH
        exact = engine.exact_distribution(k, involutivity=test_involutivity)
        assessment = lie.assess_distribution(values, k, rank_tolerance=rank_tolerance, involutivity=test_involutivity)
        samples_agree = bool(
            np.all(assessment.ranks == exact.rank)
            and (not test_involutivity or assessment.involutive == exact.involutive)
            and assessment.bracket_in_span == exact.bracket_in_span
        )
        if not samples_agree:
            problems.append(
                f"symbolic Δ{k}: the decisions at the samples differ from the exact ones "
                f"(ranks {sorted(set(assessment.ranks.tolist()))} vs {exact.rank})"
            )
        results.append(_distribution_result(
            k, "symbolic", rank=exact.rank, involutive=exact.involutive, augmented_rank=exact.augmented_rank,
            assessment=assessment, samples_agree=samples_agree, bracket_in_span=exact.bracket_in_span,
        ))
    return results, values, problems


def _numeric_results(
    body, states: NDArray[np.float64], rank_tolerance: float
) -> tuple[list[DistributionResult], lie.FieldValues]:
    engine = lie.NumericLieEngine(body.taylor_jets)
    values = engine.values(states, depth=DISTRIBUTION_DEPTH, involutivity_depth=INVOLUTIVITY_DEPTH)
    _require_finite(values, "numeric")
    results = []
    for k in range(DISTRIBUTION_DEPTH + 1):
        test_involutivity = k <= INVOLUTIVITY_DEPTH
        assessment = lie.assess_distribution(values, k, rank_tolerance=rank_tolerance, involutivity=test_involutivity)
        augmented = None if assessment.augmented_ranks is None else int(assessment.augmented_ranks.max())
        results.append(_distribution_result(
            k, "numeric", rank=assessment.rank, involutive=assessment.involutive, augmented_rank=augmented,
            assessment=assessment, samples_agree=None, bracket_in_span=assessment.bracket_in_span,
        ))
    return results, values


def compare_engines(symbolic: lie.FieldValues, numeric: lie.FieldValues, *, tolerance: float) -> EngineAgreement:
    """Relative differences of every vector (see :class:`EngineAgreement`)."""
    differences: dict[str, float] = {}

    def relative(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
        return float(np.abs(a - b).max() / max(np.abs(b).max(), np.finfo(float).tiny))

    for k in range(symbolic.generators.shape[-1]):
        differences[lie.ad_label(k)] = relative(numeric.generators[..., k], symbolic.generators[..., k])
    for (i, j), value in symbolic.brackets.items():
        differences[lie.bracket_label(i, j)] = relative(numeric.brackets[(i, j)], value)
    return EngineAgreement(tolerance=tolerance, differences=differences)


def _claim_verdicts(name: str, results: list[DistributionResult], linearizable: dict[str, bool | None]) -> list[ClaimVerdict]:
    verdicts = []
    for claim in PAPER_CLAIMS:
        if claim.system != name:
            continue
        found: dict[str, bool | None] = {}
        for method in linearizable:
            if claim.property == "feedback_linearizable":
                found[method] = linearizable[method]
            else:
                found[method] = next(
                    result.involutive for result in results if result.method == method and result.k == claim.distribution
                )
        values = set(found.values())
        if None in values:
            verdict = "undecided"
        elif len(values) > 1:
            verdict = "engines disagree"
        else:
            verdict = "holds" if values.pop() == claim.expected else "fails"
        verdicts.append(ClaimVerdict(claim=claim, found=found, verdict=verdict))
    return verdicts


def _methods(system: str | None, urdf: Path | None, methods: tuple[str, ...] | None) -> tuple[str, ...]:
    if methods is None:
        return ("numeric",) if urdf is not None else METHODS
    unknown = [method for method in methods if method not in METHODS]
    if unknown or not methods:
        raise InputError(f"unknown method(s) {unknown or list(methods)} (choose from {', '.join(METHODS)})")
    if urdf is not None and "symbolic" in methods:
        raise InputError("the symbolic method needs a named system (--system); a URDF is analysed numerically")
    return tuple(method for method in METHODS if method in methods)


def run_study(
    system: str | None = None, *, urdf: str | Path | None = None, methods: tuple[str, ...] | None = None,
    samples: int = 20, seed: int = 0, rank_tolerance: float = lie.RANK_TOLERANCE,
    include_damping: bool = True, general_parameters: bool = True,
    progress: Callable[[str], None] | None = None,
) -> InvolutivityStudy:
    """The involutivity study of a named system (both methods) or of a URDF (numeric).

    Parameters
    ----------
    system : {"acrobot", "pendubot", "cartpole"}, optional
        A named system: its symbolic model (:mod:`qtoolkit.model.systems`) and its bundled URDF.
    urdf : path, optional
        Any URDF accepted by :class:`~qtoolkit.robots.rigid_body_fields.RigidBodyInputAffineSystem`
        instead (numeric only). Exactly one of ``system`` and ``urdf``.
    methods : tuple of {"symbolic", "numeric"}, optional
        Default: both for a named system, numeric for a URDF.
    samples, seed : int
        Number of seeded sample states (see :func:`qtoolkit.lie.brackets.sample_states`).
    rank_tolerance : float
        Relative singular-value threshold (default :data:`qtoolkit.lie.brackets.RANK_TOLERANCE`).
    include_damping : bool
        Whether a URDF's joint damping enters f (the bundled URDFs have none).
    general_parameters : bool
        Whether to decide Δ0 and Δ1 also with the parameters as symbols (named systems,
        symbolic method; seconds of exact algebra).
    progress : callable, optional
        Receives one line as each engine starts.
    """
    say = progress or (lambda _line: None)
    if (system is None) == (urdf is None):
        raise InputError("give exactly one of a system name and a URDF path")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples must be a positive integer, got {samples!r}")
    if not 0.0 < rank_tolerance < 1.0:
        raise InputError(f"rank_tolerance must lie in (0, 1), got {rank_tolerance!r}")
    urdf_path = None if urdf is None else Path(urdf)
    chosen = _methods(system, urdf_path, methods)

    from qtoolkit.robots.rigid_body_fields import RigidBodyInputAffineSystem
    from qtoolkit.robots.registry import bundled_urdf_path

    body = None
    if system is not None:
        model = systems.named_system(system)
        title, kinds = model.title, model.state_kinds
        if "numeric" in chosen:
            urdf_path = bundled_urdf_path(system)
            body = RigidBodyInputAffineSystem(urdf_path, include_damping=include_damping)
    else:
        body = RigidBodyInputAffineSystem(urdf_path, include_damping=include_damping)
        title, kinds = body.description, body.state_kinds
    states = lie.sample_states(kinds, samples, seed=seed)

    results: list[DistributionResult] = []
    problems: list[str] = []
    symbolic_values = numeric_values = None
    if "symbolic" in chosen:
        say(f"involutivity: the symbolic Lie brackets at {samples} states")
        symbolic_results, symbolic_values, symbolic_problems = _symbolic_results(system, states, rank_tolerance)
        results += symbolic_results
        problems += symbolic_problems
    numeric_model = None
    if body is not None:
        say(f"involutivity: the numeric Lie brackets (Pinocchio) at {samples} states")
        numeric_results, numeric_values = _numeric_results(body, states, rank_tolerance)
        results += numeric_results
        numeric_model = {
            "description": body.description,
            "joints": list(body.joint_names),
            "joint_kinds": list(body.joint_kinds),
            "actuated_joint": body.actuated_joint,
            "damping": body.damping.tolist(),
            "gravity": body.gravity,
            "interpolation_residual": body.interpolation_residual,
            "first_order_consistency": body.first_order_consistency,
        }

    linearizable: dict[str, bool | None] = {}
    for method in chosen:
        ranks = {result.k: result.rank for result in results if result.method == method}
        involutive = {result.k: result.involutive for result in results if result.method == method}
        linearizable[method] = lie.feedback_linearizable(STATE_DIMENSION, ranks, involutive)

    agreement = None
    if symbolic_values is not None and numeric_values is not None:
        agreement = compare_engines(symbolic_values, numeric_values, tolerance=AGREEMENT_TOLERANCE)
        if not agreement.agree:
            problems.append(
                f"the symbolic and numeric brackets differ by {agreement.max_relative_difference:.2e} "
                f"(relative) > {AGREEMENT_TOLERANCE:.0e}"
            )
        for k in range(DISTRIBUTION_DEPTH + 1):
            a, b = (next(r for r in results if r.method == m and r.k == k) for m in METHODS)
            if (a.rank, a.involutive, a.bracket_in_span) != (b.rank, b.involutive, b.bracket_in_span):
                problems.append(
                    f"Δ{k}: symbolic (rank {a.rank}, involutive {a.involutive}) and numeric "
                    f"(rank {b.rank}, involutive {b.involutive}) disagree"
                )
    if len(set(linearizable.values())) > 1:
        problems.append(f"the methods disagree on feedback linearizability: {linearizable}")

    general = general_parameter_results(system) if (system and "symbolic" in chosen and general_parameters) else ()
    return InvolutivityStudy(
        system=system if system is not None else "urdf", title=title,
        urdf=None if urdf_path is None else str(urdf_path), methods=chosen, samples=samples, seed=seed,
        rank_tolerance=rank_tolerance, state_kinds=tuple(kinds), states=states, distributions=tuple(results),
        feedback_linearizable_by_method=linearizable, agreement=agreement,
        claims=tuple(_claim_verdicts(system, results, linearizable)) if system else (),
        general_parameters=tuple(general), numeric_model=numeric_model, problems=tuple(problems),
    )

r"""``qtoolkit check``: a derivation file's equations of motion against Pinocchio, Drake and MuJoCo.

1. **Robot.** The file's ``[robot]`` is loaded (a URDF, a named robot, or a URDF generated
   from ``[parameters]`` for a kind) as a serial chain (:class:`qtoolkit.robots.joint_space.ChainRobot`).
2. **Truth.** At N seeded joint states (:mod:`qtoolkit.checks.derivation_truth`) the three
   engines compute M, bias, gravity, accelerations, T and V. They must agree with each other to
   :data:`ENGINE_AGREEMENT_TOLERANCE` first: a disagreement among engines is the toolkit's
   fault (exit code 1). For kinds (and the bundled URDFs generated from them) the truth is also
   computed at other seeded parameter points, and the toolkit's own symbolic Lagrangian is a
   fourth reference (:mod:`qtoolkit.checks.symbolic_reference`).
3. **Coordinates** (:mod:`qtoolkit.checks.joint_map_identification`). The map
   q_joint = A q + o is the file's ``joints`` when given; otherwise it is *identified* among the
   signs and offsets 0, ±π/2, π per revolute joint: the map under which most entries agree (ties:
   the best correlated with the truth). A given map under which fewer entries agree than under
   another is reported as wrong, with the map that fits, and the check goes on with that one.
4. **Entries** (:mod:`qtoolkit.checks.derivation_values`). Every entry of every given group
   (``M[1][2]``, ``bias[2]``, …) is compared with the truth: maximum absolute and relative error
   (:data:`RELATIVE_ERROR_DEFINITION`) and ``agrees`` when the relative error is at most
   :data:`TOLERANCE` (wider, and said so, where a real URDF departs from the textbook model class:
   :mod:`qtoolkit.checks.model_class_departure`).
5. **Location** (:mod:`qtoolkit.checks.mistake_search`, edits from
   :mod:`qtoolkit.checks.mistake_location`). Definitions first: an edit of one definition that
   makes disagreeing entries agree (and breaks none) names that definition once, instead of every
   entry that uses it. Then each entry still disagreeing: an edit of the entry itself, or, with
   the symbolic reference, the missing terms (truth − printed, simplified). Residuals are split
   at position-only, velocity-only and input-only states.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from qtoolkit.core.errors import InputError
from qtoolkit.core.jsonable import json_ready
from qtoolkit.core.sampling import check_sample_request
from qtoolkit.checks.crosscheck import error_statistics
from qtoolkit.checks.derivation_truth import (
    PARAMETER_POINTS, PERTURBATION_RANGE, POINT_SAMPLES, SAMPLING, collect_evidence, input_sign,
    perturbed_parameters, truth_in_derivation_coordinates,
)
from qtoolkit.checks.derivation_values import RELATIVE_ERROR_DEFINITION, TOLERANCE, Stage, stage_at
from qtoolkit.checks.joint_map_identification import CandidateMap, candidate_maps, given_map, given_map_fits, map_score
from qtoolkit.checks.mistake_search import Location, depends_on, expression_text, locate_mistakes, residual_probes
from qtoolkit.checks.model_class_departure import DEPARTURE_MARGIN
from qtoolkit.checks.symbolic_reference import SYMBOLIC_BUDGET_SECONDS, OutOfTime, simplified_within_budget, time_budget

__all__ = [
    "DEFAULT_SAMPLES", "DEFAULT_SEED", "ENGINE_AGREEMENT_TOLERANCE", "MAX_SAMPLES", "SYMBOLIC_BUDGET_SECONDS",
    "TOLERANCE", "CheckResult", "TermResult", "run_check",
]

#: The engines must agree with each other to this (relative): otherwise the toolkit is at fault.
ENGINE_AGREEMENT_TOLERANCE = 1e-9
DEFAULT_SAMPLES = 200
DEFAULT_SEED = 0
#: Larger requests are refused before any work: each sample costs four evaluations by each of
#: three engines plus its share of the location search. Measured (Intel Xeon, 2 cores, with a
#: test run beside it), the paper's file: 200 samples 2.6 s, 2 000 3.9 s, 20 000 17.7 s and 0.33 GB.
MAX_SAMPLES = 20_000
#: Truths larger than this many operations are not simplified against the printed entry (the
#: acrobot's accelerations in its physical parameters have thousands; simplifying a difference
#: with them takes minutes and would not be read).
SYMBOLIC_MAX_OPERATIONS = 600
#: A simplified missing part with at most this many operations is offered as "add …".
MISSING_TERM_MAX_OPERATIONS = 12
#: Default gravity [m/s²] when the derivation declares no parameter named ``g``.
DEFAULT_GRAVITY = 9.81


# -- results -----------------------------------------------------------------------------------


@dataclass
class TermResult:
    """One entry (or definition) of the derivation against the reference."""

    name: str
    group: str
    reference: str
    max_abs_error: float | None
    max_rel_error: float | None
    verdict: str
    residual: str | None = None
    located: list[str] | None = None
    suggestion: str | None = None
    probes: dict[str, float] | None = None
    expression: str = ""
    qualification: str | None = None
    #: The corrected expression and the residual typeset (LaTeX, for the PDF report).
    suggestion_math: str | None = None
    residual_math: str | None = None
    expression_math: str | None = None

    def to_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


@dataclass
class CheckResult:
    """Everything :func:`run_check` found; :meth:`to_dict` is the ``--json`` object."""

    derivation: dict[str, object]
    robot: dict[str, object]
    coordinates: dict[str, object]
    references: dict[str, object]
    terms: list[TermResult]
    samples: int
    seed: int
    notes: list[str] = field(default_factory=list)
    claims: list = field(default_factory=list)

    @property
    def references_agree(self) -> bool:
        return bool(self.references["agree"])

    @property
    def exit_code(self) -> int:
        """0 when the check ran (a wrong derivation, a claim that fails: findings), 1 when the
        references disagree or a claim's run diverged."""
        if not self.references_agree or any(getattr(claim, "diverged", False) for claim in self.claims):
            return 1
        return 0

    @property
    def summary(self) -> dict[str, int]:
        entries = [term for term in self.terms if term.group != "definitions"]
        return {
            "entries": len(entries),
            "agree": sum(term.verdict == "agrees" for term in entries),
            "disagree": sum(term.verdict == "disagrees" for term in entries),
            "located": sum(term.verdict == "disagrees" and bool(term.located) for term in self.terms),
            "definitions_blamed": sum(term.group == "definitions" and term.verdict == "disagrees" for term in self.terms),
            "claims": len(self.claims),
            "claims_hold": sum(claim.verdict == "holds" for claim in self.claims),
            "claims_fail": sum(claim.verdict == "fails" for claim in self.claims),
            "claims_qualified": sum(claim.verdict == "holds with qualification" for claim in self.claims),
        }

    def to_dict(self) -> dict[str, object]:
        return {
            "derivation": self.derivation, "robot": self.robot, "coordinates": self.coordinates,
            "references": self.references, "samples": self.samples, "seed": self.seed, "sampling": SAMPLING,
            "tolerance": TOLERANCE, "relative_error": RELATIVE_ERROR_DEFINITION,
            "terms": [term.to_dict() for term in self.terms], "summary": self.summary, "notes": list(self.notes),
            "claims": [claim.to_dict() for claim in self.claims],
            "exit_code": self.exit_code,
        }

    def json_ready(self) -> dict[str, object]:
        return json_ready(self.to_dict())


# -- the robot ---------------------------------------------------------------------------------


def _gravity(derivation) -> tuple[float, str]:
    if "g" in derivation.parameters:
        return float(derivation.parameters["g"]), "the derivation's parameter g"
    return DEFAULT_GRAVITY, f"{DEFAULT_GRAVITY} m/s² (the derivation declares no parameter g)"


def _resolve_robot(derivation, workdir: Path):
    """(ChainRobot, robot description, kind or None, the kind's parameter values by the kind's names)."""
    from qtoolkit.robots.joint_space import ChainRobot
    from qtoolkit.robots.registry import bundled_system_of, robot_urdf_path

    source = derivation.robot
    gravity, gravity_source = _gravity(derivation)
    where = f"{_file_name(derivation)}: robot.{source.kind}"
    if source.kind == "urdf":
        from qtoolkit.robots.urdf_io import check_urdf_path

        path = check_urdf_path(source.path)  # a folder, a FIFO or a looping link is named as such
        kind = bundled_system_of(path)
    elif source.kind == "named":
        try:
            path = robot_urdf_path(source.value, any_robot=True)
        except InputError as error:
            raise InputError(f"{where}: {error}") from None
        kind = bundled_system_of(path)
    else:
        kind = source.value
        path = workdir / f"{kind}.urdf"
        path.write_text(_generated_urdf(kind, derivation.parameters), encoding="utf-8")
    kind_values = _kind_values(kind, derivation) if kind is not None else {}
    robot = ChainRobot.from_urdf(path, gravity=gravity)
    if robot.n != derivation.n:
        raise InputError(f"{where}: the robot has {robot.n} moving joints ({', '.join(robot.joint_names)}); "
                         f"the derivation has {derivation.n} coordinates")
    description = {
        "source": source.kind, "value": source.value, "urdf": None if source.kind == "kind" else str(path),
        "kind": kind, "joints": list(robot.joint_names), "joint_kinds": list(robot.joint_kinds),
        "actuated_joint": robot.joint_names[robot.actuated], "actuation": robot.actuation,
        "gravity": gravity, "gravity_source": gravity_source,
    }
    return robot, description, kind, kind_values


def _file_name(derivation) -> str:
    return derivation.path.name if derivation.path is not None else "<derivation>"


def _generated_urdf(kind: str, parameters: dict[str, float]) -> str:
    """The kind's URDF generated from the derivation's parameters."""
    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.derivations.kinds import kind_field_values
    from qtoolkit.model.systems import CartPoleParams
    from qtoolkit.robots import urdf_gen

    fields = kind_field_values(kind, parameters)
    if kind == "cartpole":
        return urdf_gen.cartpole_urdf_text(CartPoleParams(**fields))
    params = AcrobotParams(**fields)
    return urdf_gen.acrobot_urdf_text(params) if kind == "acrobot" else urdf_gen.pendubot_urdf_text(params)


def _kind_values(kind: str, derivation) -> dict[str, float]:
    """The physical parameters the robot's URDF was generated from, by the kind's names."""
    from qtoolkit.derivations.kinds import KINDS, kind_field_values
    from qtoolkit.robots.urdf_gen import GENERATOR_PARAMETERS

    spec = KINDS[kind]
    if derivation.robot.kind == "kind":
        fields = kind_field_values(kind, derivation.parameters)
    else:
        params = GENERATOR_PARAMETERS[kind]()
        fields = {field_name: getattr(params, field_name) for field_name in spec.field_of.values()}
    return {name: float(fields[field_name]) for name, field_name in spec.field_of.items() if field_name in fields}


# -- the check ----------------------------------------------------------------------------------


def _engine_agreement(terms_by_set) -> dict[str, dict[str, float]]:
    from qtoolkit.robots.joint_space import engine_agreement

    worst: dict[str, dict[str, float]] = {}
    for terms in terms_by_set.values():
        for engine, row in engine_agreement(terms, error_statistics).items():
            target = worst.setdefault(engine, {})
            for name, value in row.items():
                target[name] = max(target.get(name, 0.0), value)
    return worst


def _symbolic(derivation, kind, kind_values, joint_map: CandidateMap, robot):
    from qtoolkit.checks.symbolic_reference import symbolic_reference

    sigma = int(input_sign(joint_map.numeric, robot.actuated))
    return symbolic_reference(
        kind, q=derivation.q, v=derivation.v, u=derivation.u, matrix=joint_map.matrix, offset=joint_map.offset,
        sigma=sigma, parameters=derivation.parameter_symbols, values=kind_values,
    )


def _symbolic_agreement(reference, derivation, stage: Stage) -> float:
    """Max relative error of the symbolic reference (at the file's parameter values) against the engines."""
    values = stage.values["full"]
    worst = 0.0
    for entry in _all_entries(derivation.n):
        worst = max(worst, stage.errors(entry, values(reference.entry(entry.group, entry.index)))[1])
    return worst


def _parameter_points(derivation, robot, kind, engines, samples: int, seed: int, workdir: Path):
    """The file's own point, then :data:`PARAMETER_POINTS` perturbed ones when the robot is generated."""
    points = [("the file's parameters", dict(derivation.parameters), robot, engines, samples)]
    if kind is None:
        return points
    from qtoolkit.derivations.kinds import KINDS
    from qtoolkit.robots.joint_space import ChainRobot, create_engines

    names = tuple(name for name in KINDS[kind].parameter_names if name in derivation.parameters
                  and derivation.parameters[name] != 0.0)

    def valid(parameters) -> bool:
        try:
            _generated_urdf(kind, parameters)
        except InputError:
            return False
        return True

    for index in range(1, PARAMETER_POINTS + 1):
        parameters = perturbed_parameters(derivation.parameters, names, seed=seed, index=index, valid=valid)
        if parameters is None:
            continue
        path = workdir / f"{kind}_point{index}.urdf"
        path.write_text(_generated_urdf(kind, parameters), encoding="utf-8")
        gravity = parameters.get("g", DEFAULT_GRAVITY)
        other = ChainRobot.from_urdf(path, gravity=gravity)
        points.append((f"parameters perturbed ({index})", parameters, other, create_engines(other), POINT_SAMPLES))
    return points


@dataclass(frozen=True)
class CheckContext:
    """What the claims of a derivation file are checked with, once its model is checked: the
    robot (its files alive while the claims run), the joint map used, the input's sign σ, the
    kind and its parameter values, and the symbolic reference when it agrees with the engines."""

    robot: object
    joint_map: CandidateMap
    sigma: float
    kind: str | None
    kind_values: dict[str, float]
    symbolic: object | None
    engines_agree: bool


def run_check(
    derivation, *, samples: int = DEFAULT_SAMPLES, seed: int = DEFAULT_SEED, claims: bool = True, allow_python: bool = False,
    then: Callable[[CheckResult, CheckContext], None] | None = None, claim_kinds: tuple[str, ...] | None = None,
) -> CheckResult:
    """Check ``derivation`` (:func:`qtoolkit.derivations.document.load_derivation`); see the module docstring.

    With ``claims`` (and a file that has ``[[claims]]``), its claims are checked too
    (:mod:`qtoolkit.checks.claims_check`); a ``python`` controller is imported only with
    ``allow_python`` (the CLI sets it: the user named the file); ``claim_kinds`` keeps only the
    claims of those kinds. ``then(result, context)`` runs
    last, while the robot's files exist (a later stage's work on the same robot: ``--doa``).
    Raises :class:`InputError` for a bad request or a robot that cannot be loaded.
    """
    check_sample_request(samples, seed)
    if samples > MAX_SAMPLES:
        raise InputError(f"--samples {samples} exceeds the limit of {MAX_SAMPLES} for `qtoolkit check`")
    with tempfile.TemporaryDirectory(prefix="qtoolkit-check-") as workdir:
        result, context = _check_model(derivation, samples, seed, Path(workdir))
        if claims:
            from qtoolkit.checks.claims_check import check_claims

            result.claims = check_claims(derivation, context, seed=seed, allow_python=allow_python, kinds=claim_kinds)
        if then is not None:
            then(result, context)
    return result


def _check_model(derivation, samples: int, seed: int, workdir: Path) -> tuple[CheckResult, CheckContext]:
    from qtoolkit.robots.joint_space import ENGINES, create_engines, engine_versions

    notes: list[str] = []
    robot, robot_info, kind, kind_values = _resolve_robot(derivation, workdir)
    engines = create_engines(robot)
    perturbable = kind if _parameters_describe_robot(derivation, kind, kind_values) else None
    points = _parameter_points(derivation, robot, perturbable, engines, samples, seed, workdir)
    evidence = collect_evidence(points, seed=seed)
    if robot.actuation == "assumed":
        notes.append(f"the URDF declares no actuator: the last joint ({robot.joint_names[-1]}) is taken as actuated")
    if len(points) > 1:
        notes.append(f"besides the file's parameters, the truth is computed at {len(points) - 1} other parameter "
                     f"point(s) ({POINT_SAMPLES} states each, every parameter scaled by a seeded factor in "
                     f"{PERTURBATION_RANGE}), so that a formula right only at the file's values is caught")
    agreement = _engine_agreement(evidence.terms)
    engines_agree = all(value <= ENGINE_AGREEMENT_TOLERANCE for row in agreement.values() for value in row.values())
    reference_name = ENGINES[0]
    entries = [entry for group in derivation.groups.values() for entry in group]

    # The joint map: given, or identified on the screening states.
    screening = evidence.screen()
    scored = [(map_score(derivation, entries, screening, robot, candidate, reference_name), index, candidate)
              for index, candidate in enumerate(candidate_maps(robot))]
    best_score, _, best = max(scored, key=lambda item: (item[0], -item[1]))
    given = given_map(derivation)
    names = tuple(str(symbol) for symbol in derivation.q)
    coordinates: dict[str, object] = {
        "q": list(names), "v": [str(symbol) for symbol in derivation.v],
        "u": str(derivation.u), "identified": given is None, "given": None, "given_fits": None,
    }
    joint_map = best
    equally = [candidate for score, _, candidate in scored if score[0] == best_score[0] and candidate is not best]
    if given is None:
        coordinates["equally_fitting"] = [candidate.numeric.describe(names, robot.joint_names) for candidate in equally]
    if given is not None:
        given_score = map_score(derivation, entries, screening, robot, given, reference_name)
        coordinates["given"] = [parsed.text for parsed in derivation.joints]
        coordinates["given_fits"] = given_map_fits(given_score, best_score)
        if coordinates["given_fits"]:
            joint_map = given
        else:
            notes.append(
                f"coordinates.joints is wrong: with it {given_score[0]} of {len(entries)} entries agree; with "
                + "; ".join(best.numeric.describe(names, robot.joint_names)) + f" {best_score[0]} agree (used below)"
            )
    coordinates["map"] = joint_map.numeric.describe(names, robot.joint_names)
    coordinates["matrix"] = [list(row) for row in joint_map.numeric.matrix]
    coordinates["offset"] = list(joint_map.numeric.offset)
    coordinates["input_sign"] = input_sign(joint_map.numeric, robot.actuated)
    coordinates["input_joint_torque"] = (f"{robot.joint_names[robot.actuated]} generalized force = "
                                         f"{coordinates['input_sign']:+g} {derivation.u}")

    full = stage_at(derivation, evidence, joint_map, robot, reference_name)
    screen = stage_at(derivation, screening, joint_map, robot, reference_name)
    references: dict[str, object] = {
        "engines": list(ENGINES), "versions": engine_versions(), "reference": reference_name,
        "agreement": agreement, "agreement_tolerance": ENGINE_AGREEMENT_TOLERANCE, "engines_agree": engines_agree,
        "symbolic": None, "parameter_points": list(evidence.labels),
    }
    symbolic = None
    if kind is not None:
        symbolic = _symbolic(derivation, kind, kind_values, joint_map, robot)
        symbolic_error = _symbolic_agreement(symbolic, derivation, full)
        references["symbolic"] = {"kind": kind, "max_rel_error": symbolic_error,
                                  "agrees": symbolic_error <= ENGINE_AGREEMENT_TOLERANCE}
        if symbolic_error > ENGINE_AGREEMENT_TOLERANCE:
            if perturbable is not None:
                engines_agree = False
            else:
                notes.append(f"the file's [parameters] do not describe the robot: the toolkit's {kind} model with them "
                             f"differs from the engines by {symbolic_error:.3g} (relative); residuals are not simplified")
            symbolic = None
    references["agree"] = engines_agree

    if kind is None:
        departure = _departure(derivation, entries, evidence, joint_map, robot, full)
        if departure is not None:
            references["model_class_departure"] = departure
            full.tolerances.update(departure["tolerances"])
            screen.tolerances.update(departure["tolerances"])
            if departure["tolerances"]:
                notes.append(
                    "the URDF departs from the textbook model class ("
                    + ", ".join(f"{key} {value:.3g}" for key, value in departure["departure"].items())
                    + f"): entries within {DEPARTURE_MARGIN:g}x the departure's effect on them agree 'within the departure'"
                )

    location = locate_mistakes(derivation, entries, full, screen)
    terms = _term_results(derivation, entries, full, location, symbolic, reference_name)
    if given is None and equally:
        if all(term.verdict != "disagrees" for term in terms if term.group != "definitions"):
            notes.append(f"{len(equally)} other joint map(s) fit as well (the robot's mirror image); the first is used")
        else:
            coordinates["identified"] = "ambiguous"
            notes.append(
                f"the joint map is ambiguous: {len(equally) + 1} maps make the same {best_score[0]} of {len(entries)} "
                "entries fit, and the derivation disagrees under the one used (the best correlated with the truth): "
                "the findings below may come from a wrong map; give [coordinates] joints"
            )
    result = CheckResult(
        derivation={"title": derivation.title, "source": derivation.source,
                    "file": str(derivation.path) if derivation.path else None},
        robot=robot_info, coordinates=coordinates, references=references, terms=terms, samples=samples, seed=seed,
        notes=notes,
    )
    context = CheckContext(robot, joint_map, float(coordinates["input_sign"]), kind, kind_values, symbolic, engines_agree)
    return result, context


def _departure(derivation, entries, evidence, joint_map, robot, full: Stage) -> dict[str, object] | None:
    """The model class's distance from the engines, entry by entry, and the tolerances it implies."""
    from qtoolkit.checks.derivation_truth import joint_state_sets
    from qtoolkit.checks.model_class_departure import class_model_terms

    found = class_model_terms(robot, joint_state_sets(robot, evidence.samples))
    if found is None:
        return None
    terms, info = found
    class_truth = truth_in_derivation_coordinates(terms, evidence.samples, joint_map.numeric, robot.actuated)
    effects, tolerances = {}, {}
    for entry in entries:
        class_stage = Stage(full.values, class_truth, full.point)
        effect = full.errors(entry, class_stage.truth_of(entry))[1]
        effects[entry.name] = effect
        if effect > TOLERANCE / DEPARTURE_MARGIN:
            tolerances[entry.name] = TOLERANCE + DEPARTURE_MARGIN * effect
    return {**info, "effect_on_each_entry": effects, "tolerances": tolerances}


def _parameters_describe_robot(derivation, kind, kind_values) -> bool:
    """For a kind robot: do the file's values of the kind's parameters equal the robot's?"""
    if kind is None:
        return False
    return all(math.isclose(derivation.parameters[name], value, rel_tol=1e-12, abs_tol=0.0)
               for name, value in kind_values.items() if name in derivation.parameters)


@dataclass(frozen=True)
class _PseudoEntry:
    group: str
    index: tuple[int, ...]
    name: str


def _all_entries(n: int) -> list[_PseudoEntry]:
    entries = [_PseudoEntry("M", (i, j), f"M[{i + 1}][{j + 1}]") for i in range(n) for j in range(n)]
    for group in ("bias", "gravity", "accelerations"):
        entries += [_PseudoEntry(group, (i,), f"{group}[{i + 1}]") for i in range(n)]
    for group in ("f", "g"):
        entries += [_PseudoEntry(group, (i,), f"{group}[{i + 1}]") for i in range(2 * n)]
    entries += [_PseudoEntry(group, (), group) for group in ("kinetic_energy", "potential_energy")]
    return entries


def _alternatives(location: Location, name: str) -> str:
    others = location.alternatives.get(name) or []
    return "" if not others else "; as consistent with the samples: " + "; ".join(edit.description for edit in others)


def _term_results(derivation, entries, full: Stage, location: Location, symbolic, reference_name) -> list[TermResult]:
    fixed = full
    for name, edit in location.definitions.items():
        fixed = fixed.with_definition(name, edit.expression)
    results = []
    for name, parsed in derivation.definitions.items():
        edit = location.definitions.get(name)
        if edit is not None:
            symbol = derivation.definition_symbols[name]
            max_abs, max_rel = error_statistics(full.value(symbol), fixed.value(symbol))
            difference = simplified_within_budget(parsed.expr - edit.expression)
            results.append(TermResult(
                name=name, group="definitions", reference="the entries that use it", max_abs_error=max_abs,
                max_rel_error=max_rel, verdict="disagrees", residual=None if difference is None else expression_text(difference),
                residual_math=None if difference is None else sp.latex(difference),
                suggestion_math=f"{sp.latex(derivation.definition_symbols[name])} = {sp.latex(edit.expression)}",
                located=[f"definition {name}"], expression=parsed.text, expression_math=sp.latex(parsed.expr),
                suggestion=f"did you mean {name} = {expression_text(edit.expression)}? ({edit.description}){_alternatives(location, name)}",
            ))
            continue
        # Judged through the entries that use it: right when each of them agrees once the
        # located mistakes (other definitions, the entries' own edits) are corrected.
        dependents = [entry for entry in entries if depends_on(derivation, entry, name)]
        if not dependents:
            verdict = "unused"
        elif all(entry.name in location.entries or fixed.agrees(entry, entry.expression.expr) for entry in dependents):
            verdict = "agrees"
        else:
            verdict = "not judged"
        results.append(TermResult(name=name, group="definitions", reference="the entries that use it",
                                  max_abs_error=None, max_rel_error=None, verdict=verdict, expression=parsed.text,
                                  expression_math=sp.latex(parsed.expr)))
    for entry in entries:
        max_abs, max_rel = full.errors(entry, full.value(entry.expression.expr))
        verdict = "agrees" if max_rel <= full.tolerance(entry) else "disagrees"
        result = TermResult(entry.name, entry.group, reference_name, max_abs, max_rel, verdict,
                            expression=entry.expression.text, expression_math=sp.latex(entry.expression.expr))
        if verdict == "agrees" and max_rel > TOLERANCE:
            result.qualification = (f"within the URDF's departure from the model class (tolerance "
                                    f"{full.tolerance(entry):.3g} here)")
        if verdict == "disagrees":
            result.probes = residual_probes(entry, full)
            blamed = [name for name in location.definitions if depends_on(derivation, entry, name)]
            own = location.entries.get(entry.name)
            if own is not None:
                difference = simplified_within_budget(entry.expression.expr - own.expression)
                result.located = [*(f"definition {name}" for name in blamed), own.located]
                result.suggestion = (f"did you mean {expression_text(own.expression)}? ({own.description})"
                                     f"{_alternatives(location, entry.name)}")
                result.residual = None if difference is None else expression_text(difference)
                result.residual_math = None if difference is None else sp.latex(difference)
                result.suggestion_math = sp.latex(own.expression)
            elif blamed and fixed.agrees(entry, entry.expression.expr):
                result.located = [f"definition {name}" for name in blamed]
            elif symbolic is not None:
                _missing_terms(derivation, entry, fixed, symbolic, result, blamed)
        results.append(result)
    return results


def _missing_terms(derivation, entry, fixed: Stage, symbolic, result: TermResult, blamed) -> None:
    """With the symbolic truth: printed − truth simplified, and "add …" when the difference is small."""
    overrides = fixed.values["full"].overrides
    printed = derivation.expanded(entry.expression.expr.xreplace(
        {derivation.definition_symbols[name]: expression for name, expression in overrides.items()}))
    truth = symbolic.entry(entry.group, entry.index)
    if sp.count_ops(truth) > SYMBOLIC_MAX_OPERATIONS:
        return
    missing = simplified_within_budget(truth - printed)
    if missing is None:
        return
    if entry.group == "potential_energy":
        missing = missing - missing.as_independent(*derivation.q, *derivation.v)[0]
    if sp.count_ops(missing) <= 4 * MISSING_TERM_MAX_OPERATIONS:
        missing = _in_definitions(derivation, missing)
    result.residual = expression_text(-missing)
    result.residual_math = sp.latex(-missing)
    result.located = [f"definition {name}" for name in blamed] or None
    if sp.count_ops(missing) <= MISSING_TERM_MAX_OPERATIONS:
        candidate = entry.expression.expr + missing
        if fixed.agrees(entry, candidate):
            result.suggestion = f"did you mean {expression_text(candidate)}? (add the missing term {expression_text(missing)})"
            result.suggestion_math = sp.latex(candidate)
            result.located = [*(result.located or []), f"a missing term {expression_text(missing)}"]


def _in_definitions(derivation, missing: sp.Expr) -> sp.Expr:
    """``missing`` as a definition times a factor of coordinates and numbers only, when it is one
    (a dropped θ2 reads "add theta2", not its expansion); otherwise unchanged."""
    kinematic = set(derivation.q) | set(derivation.v) | {derivation.u}
    best = missing
    for name, symbol in derivation.definition_symbols.items():
        expansion = derivation.expanded(symbol)
        if expansion == 0:
            continue
        try:
            with time_budget(SYMBOLIC_BUDGET_SECONDS / 10):
                ratio = sp.cancel(sp.expand_trig(missing) / sp.expand_trig(expansion))
        except OutOfTime:
            continue
        if ratio.free_symbols <= kinematic and sp.count_ops(ratio * symbol) < sp.count_ops(best):
            best = ratio * symbol
    return best



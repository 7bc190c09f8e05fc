r"""Robustness in the manner of the RealAIGym acrobot robustness benchmark.

Each controller is designed on the nominal Table I model (:meth:`AcrobotParams.table1`) and the
*plant* is perturbed, one perturbation at a time (:data:`DEFAULT_PERTURBATIONS`):

* model: each of m1, m2, l1, l2, lc1, lc2, I1, I2 scaled by a factor (the design keeps the
  nominal value; l2 does not enter the equations of motion, so its rows repeat the nominal runs
  — shown, not assumed);
* unmodelled viscous damping b1 = b2 = b [N·m·s/rad];
* Gaussian measurement noise on the positions x1, x2 [rad], on the velocities x3, x4 [rad/s];
* Gaussian torque noise [N·m], a control delay [s] (a whole number of steps), a torque limit [N·m].

All runs use zero-order-hold control at the integration step (the controller samples the
measured state once per step), so that noise and delay have their meaning; the nominal level of
every perturbation is therefore the same sampled-data closed loop. Each level is run from
``repeats`` initial states: the hanging state (π, 0, 0, 0) itself and ``repeats − 1`` seeded
draws around it (each component N(0, 0.05²) [rad, rad/s]), the same draws for every level and
controller (common random numbers); noise streams differ per run (seeded from (seed, run index)).
The success rate of a level is the fraction of its runs that meet the study's criterion; the
*robustness score* of a controller is the mean success rate over the levels that change the
closed loop. Every run is also classified (:mod:`qtoolkit.studies.batch.outcomes`): an offset
equilibrium with its offset and holding torque, a spurious one, a run still moving, a divergence.
Runs still moving near the upright at the horizon are run again over
:data:`~qtoolkit.studies.batch.outcomes.EXTENSION_FACTOR` times it, so that a slow decay is told
from a failure to stabilise (the success rate stays the horizon's).

The study also linearises the quotient law with the paper's gains, designed on the nominal
model, on each scaled plant (:func:`mismatch_eigenvalues`): the paper guarantees local stability
on the design model only.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.conventions import PAPER_HANGING
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.sim.outcomes import DIVERGED, LINEAR_RADIUS, NO_EQUILIBRIUM, OFFSET_EQUILIBRIUM, SPURIOUS_EQUILIBRIUM, UPRIGHT
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.outcomes import (
    CLASS_LABELS, BatchOutcomes, classify_batch, extend_moving_runs, extension_allowance,
)
from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, plant_parameter_row
from qtoolkit.studies.batch.study import (
    DEFAULT_BUDGET, DEFAULT_DURATION, DEFAULT_STEP, STUDIED_CONTROLLERS, Budget, Progress, WorkEstimate, announce,
    check_grid_size, steps_per_run, study_runner,
)
from qtoolkit.studies.batch.tune import upright_eigenvalues

__all__ = [
    "DEFAULT_SCALES", "INITIAL_OFFSET_STD", "INITIAL_STATE_STREAM", "MODEL_PARAMETERS", "Perturbation",
    "RobustnessStudy", "default_perturbations", "initial_states", "mismatch_eigenvalues", "robustness_estimate",
    "run_robustness_study"
]

#: Standard deviation of the initial-state offsets of the repeats [rad, rad/s].
INITIAL_OFFSET_STD = 0.05
#: Second word of the seed of the repeats' initial offsets, ``default_rng([seed, INITIAL_STATE_STREAM])``:
#: the noise of run i is seeded by ``SeedSequence([seed, i])``
#: (:func:`qtoolkit.studies.batch.simulator.noise_keys`), so this word keeps the initial states a
#: stream of their own, unrelated to every run's noise, as long as a study has fewer runs than
#: 0x0B057 = 45 143 (the default sizes have about a thousand).
INITIAL_STATE_STREAM = 0x0B057
MODEL_PARAMETERS = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2")
#: Scale factors of the model parameters: 0.5 … 1.5, denser near 1 (where the quotient law's
#: success changes: a 10 % error in a gravity parameter already destabilises its upright).
DEFAULT_SCALES = (0.5, 0.75, 0.9, 0.95, 0.98, 0.99, 1.0, 1.01, 1.02, 1.05, 1.1, 1.25, 1.5)


@dataclass(frozen=True)
class Perturbation:
    """One perturbation family and its levels.

    ``kind`` is ``"scale"`` (a model parameter multiplied by the level), ``"damping"``,
    ``"position_noise"``, ``"velocity_noise"``, ``"torque_noise"``, ``"delay"`` or
    ``"torque_limit"``; ``nominal`` is the level that leaves the plant unchanged.
    """

    name: str
    kind: str
    levels: tuple[float, ...]
    unit: str
    nominal: float

    def __post_init__(self) -> None:
        levels = tuple(float(level) for level in self.levels)
        if not levels:
            raise InputError(f"perturbation {self.name}: the list of levels is empty")
        if any(np.isnan(level) for level in levels):
            raise InputError(f"perturbation {self.name}: levels must be numbers")
        object.__setattr__(self, "levels", levels)

    def label(self) -> str:
        return f"{self.name} [{self.unit}]" if self.unit else self.name


def default_perturbations(*, quick: bool = False) -> tuple[Perturbation, ...]:
    """The study's perturbations (quick: the nominal level and one perturbed level each)."""

    def family(name: str, kind: str, unit: str, quick_levels, levels, nominal: float = 0.0) -> Perturbation:
        return Perturbation(name, kind, quick_levels if quick else levels, unit, nominal)

    return (
        *(family(name, "scale", "× nominal", (1.0, 0.9), DEFAULT_SCALES, 1.0) for name in MODEL_PARAMETERS),
        family("damping b1 = b2", "damping", "N·m·s/rad", (0.0, 0.1), (0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)),
        family("position noise", "position_noise", "rad", (0.0, 0.01), (0.0, 0.001, 0.003, 0.01, 0.03, 0.1)),
        family("velocity noise", "velocity_noise", "rad/s", (0.0, 0.1), (0.0, 0.01, 0.03, 0.1, 0.3, 1.0)),
        family("torque noise", "torque_noise", "N·m", (0.0, 1.0), (0.0, 0.1, 0.3, 1.0, 3.0, 10.0)),
        family("control delay", "delay", "s", (0.0, 0.01), (0.0, 0.002, 0.004, 0.01, 0.02, 0.05, 0.1)),
        family("torque limit", "torque_limit", "N·m", (np.inf, 20.0),
               (np.inf, 1e4, 3e3, 1e3, 300.0, 100.0, 50.0, 20.0, 10.0), np.inf),
    )


def robustness_estimate(*, repeats: int, levels: int, controllers: int = len(STUDIED_CONTROLLERS), step: float,
                        duration: float) -> WorkEstimate:
    """The work and memory of :func:`run_robustness_study`: ``levels`` perturbation levels in all (summed
    over the perturbations) × ``repeats`` runs, one batch per controller, from the numbers alone."""
    runs_per_controller = float(levels) * float(repeats)
    steps = steps_per_run(step, duration)
    return WorkEstimate(f"{controllers}×{levels}×{repeats} runs over {duration:g} s at h = {step:g} s (and the "
                        f"runs still moving near the upright again, longer)",
                        controllers * (runs_per_controller * steps + extension_allowance(runs_per_controller, steps)),
                        runs_per_controller)


def initial_states(repeats: int, *, seed: int) -> NDArray[np.float64]:
    """The hanging state and ``repeats − 1`` seeded offsets around it, shape (repeats, 4)."""
    repeats = check_grid_size("repeats", repeats)
    rng = np.random.default_rng([seed, INITIAL_STATE_STREAM])
    return np.vstack([PAPER_HANGING, PAPER_HANGING + rng.normal(0.0, INITIAL_OFFSET_STD, size=(repeats - 1, 4))])


def _inputs(plant: AcrobotParams, limit=np.inf, measurement=(0.0,) * 4, torque_noise=0.0, delay=0.0) -> dict:
    """One level's per-run inputs, keyed as :func:`~qtoolkit.studies.batch.simulator.make_problem`'s arguments."""
    return {"plant_parameters": plant_parameter_row(plant), "torque_limits": np.array(limit),
            "measurement_std": np.array(measurement, dtype=float), "torque_std": np.array(torque_noise),
            "delays": np.array(delay)}


def _rows_for(perturbation: Perturbation, level: float, nominal: AcrobotParams) -> dict:
    plant = nominal
    limit, measurement, torque_noise, delay = np.inf, (0.0,) * 4, 0.0, 0.0
    if perturbation.kind == "scale":
        if level <= 0:
            raise InputError(f"{perturbation.name}: scale factors must be positive, got {level:g}")
        try:
            plant = nominal.replace(**{perturbation.name: getattr(nominal, perturbation.name) * level})
        except InputError as error:
            raise InputError(f"{perturbation.name} × {level:g} is not a valid acrobot: {error}") from None
    elif perturbation.kind == "damping":
        plant = nominal.replace(b1=level, b2=level)
    elif perturbation.kind == "position_noise":
        measurement = (level, level, 0.0, 0.0)
    elif perturbation.kind == "velocity_noise":
        measurement = (0.0, 0.0, level, level)
    elif perturbation.kind == "torque_noise":
        torque_noise = level
    elif perturbation.kind == "delay":
        delay = level
    elif perturbation.kind == "torque_limit":
        limit = level
    else:
        raise InputError(f"unknown perturbation kind {perturbation.kind!r}")
    if perturbation.kind in ("position_noise", "velocity_noise", "torque_noise", "delay", "damping") and level < 0:
        raise InputError(f"{perturbation.name}: levels must be non-negative, got {level:g}")
    if perturbation.kind == "torque_limit" and level <= 0:
        raise InputError(f"{perturbation.name}: limits must be positive, got {level:g}")
    return _inputs(plant, limit, measurement, torque_noise, delay)


@dataclass(frozen=True)
class RobustnessStudy:
    """Success rates per controller, perturbation and level.

    ``success_rate[c][p]`` is an array over the levels of perturbation p for controller c;
    ``changes[p][l]`` whether level l of perturbation p changes the closed loop at all (a scale of
    l2, which does not enter the dynamics, does not); ``upright_largest_real_part[p]`` the largest
    real part of the upright's eigenvalues at each level of a model-scale perturbation p
    (:func:`mismatch_eigenvalues`; NaN for the other perturbations). ``outcomes[c]`` is controller
    c's classes, its runs in ``level_keys`` order (level k's runs are k·repeats … (k + 1)·repeats − 1),
    ``level_keys`` the (perturbation, level) of each level.
    """

    controllers: tuple[ControllerChoice, ...]
    perturbations: tuple[Perturbation, ...]
    success_rate: tuple[tuple[NDArray[np.float64], ...], ...]
    repeats: int
    seed: int
    settings: IntegrationSettings
    changes: tuple[NDArray[np.bool_], ...] = field(default=())
    upright_largest_real_part: tuple[NDArray[np.float64], ...] = field(default=())
    outcomes: tuple[BatchOutcomes, ...] = field(default=())
    level_keys: tuple[tuple[int, int], ...] = field(default=())

    def level_runs(self, p: int, l: int) -> NDArray[np.int64]:
        """Indices (into ``outcomes[c]``) of the runs of level l of perturbation p."""
        k = self.level_keys.index((p, l))
        return np.arange(k * self.repeats, (k + 1) * self.repeats)

    def outcome_counts(self, c: int, p: int, l: int) -> dict[str, int]:
        """Controller c's runs of level l of perturbation p, per outcome class."""
        mask = np.zeros(self.outcomes[c].size, bool)
        mask[self.level_runs(p, l)] = True
        return self.outcomes[c].counts(mask)

    def level_note(self, c: int, p: int, l: int) -> str:
        """How controller c's runs of a level that are not upright end, in words ('' when all are upright)."""
        outcomes, runs = self.outcomes[c], self.level_runs(p, l)
        parts = []
        for code, where in ((OFFSET_EQUILIBRIUM, "an offset"), (SPURIOUS_EQUILIBRIUM, "a spurious")):
            members = runs[outcomes.codes[runs] == code]
            if len(members):
                offset = outcomes.deviations[members, :2].mean(axis=0)
                torque = float(np.mean(outcomes.final_torque[members]))
                parts.append(f"{len(members)} at {where} equilibrium (x1, x2) ≈ ({offset[0]:.3g}, {offset[1]:.3g}) "
                             f"rad, held by u ≈ {torque:.3g} N·m")
        moving = runs[outcomes.codes[runs] == NO_EQUILIBRIUM]
        near = moving[outcomes.near_moving[moving]]
        if len(near):
            parts.append(f"{len(near)} still moving near the upright" + self._extension_note(c, near))
        if len(moving) - len(near):
            parts.append(f"{len(moving) - len(near)} still moving farther than {LINEAR_RADIUS:g} from it")
        diverged = int(np.sum(outcomes.codes[runs] == DIVERGED))
        if diverged:
            parts.append(f"{diverged} diverged")
        return "; ".join(parts)

    def _extension_note(self, c: int, near: NDArray[np.int64]) -> str:
        extension = self.outcomes[c].extension
        if extension is None:
            return ""
        positions = [position for position in (extension.lookup(int(index)) for index in near) if position is not None]
        skipped = len(near) - len(positions)
        if not positions:
            return f" ({skipped} not run longer: past the share rerun)" if skipped else ""
        codes = extension.outcomes.codes[positions]
        upright = np.asarray(positions)[codes == UPRIGHT]
        text = f" (run over {extension.duration:g} s: "
        if len(upright):
            last = float(np.max(extension.time_to_upright[upright]))
            text += (f"{len(upright)} of {len(positions)} upright, " + ("" if len(upright) == 1 else "the last ")
                     + f"from t = {last:.3g} s")
        else:
            text += f"none of {len(positions)} upright"
        others = {name: count for name, count in extension.outcomes.counts(np.isin(
            np.arange(extension.outcomes.size), positions) & (extension.outcomes.codes != UPRIGHT)).items() if count}
        if others:
            labels = dict(zip(extension.outcomes.counts(), CLASS_LABELS))
            text += "; " + ", ".join(f"{count} {labels[name]}" for name, count in others.items())
        if skipped:
            text += f"; {skipped} not run longer: past the share rerun"
        return text + ")"

    def margins(self, c: int) -> list[tuple[float, float] | None]:
        """Per perturbation: the widest contiguous range of levels around the nominal one, in level
        order, over which every run of controller c meets the criterion (None when the nominal
        level itself does not)."""
        found = []
        for p, perturbation in enumerate(self.perturbations):
            levels = np.asarray(perturbation.levels)
            order = np.argsort(levels)
            rates = self.success_rate[c][p][order]
            nominal = np.flatnonzero(levels[order] == perturbation.nominal)
            if len(nominal) == 0 or rates[nominal[0]] < 1.0:
                found.append(None)
                continue
            low = high = int(nominal[0])
            while low > 0 and rates[low - 1] == 1.0:
                low -= 1
            while high < len(rates) - 1 and rates[high + 1] == 1.0:
                high += 1
            found.append((float(levels[order][low]), float(levels[order][high])))
        return found

    def score(self) -> NDArray[np.float64]:
        """Per controller: the mean success rate over the levels that change the closed loop."""
        scores = []
        for rates in self.success_rate:
            values = [rate for p, family in enumerate(rates) for l, rate in enumerate(family) if self.changes[p][l]]
            scores.append(float(np.mean(values)) if values else float("nan"))
        return np.array(scores)

    def arrays(self) -> dict[str, NDArray]:
        arrays = {}
        for p, perturbation in enumerate(self.perturbations):
            key = perturbation.name.replace(" ", "_").replace("=", "").replace("__", "_")
            arrays[f"levels_{key}"] = np.asarray(perturbation.levels)
            arrays[f"success_rate_{key}"] = np.array([self.success_rate[c][p] for c in range(len(self.controllers))])
        arrays["score"] = self.score()
        for c, controller in enumerate(self.controllers):
            if c < len(self.outcomes):
                for name, values in self.outcomes[c].arrays().items():
                    arrays[f"{name}_{controller.family}"] = values
        return arrays

    def as_dict(self) -> dict:
        """JSON-ready (the claims are judged separately: :func:`qtoolkit.studies.batch.claims.robustness_claims`)."""
        return {
            "controllers": [controller.long_label for controller in self.controllers], "repeats": self.repeats,
            "seed": self.seed, "criterion": self.settings.criterion(),
            "score": dict(zip((controller.long_label for controller in self.controllers), self.score().tolist())),
            "score_definition": "mean success rate over the levels that change the closed loop",
            "perturbations": [
                {"name": perturbation.name, "unit": perturbation.unit, "changes_closed_loop": self.changes[p].tolist(),
                 "levels": [None if not np.isfinite(level) else level for level in perturbation.levels],
                 "success_rate": {controller.long_label: self.success_rate[c][p].tolist()
                                  for c, controller in enumerate(self.controllers)},
                 "outcomes": {controller.long_label: [self.outcome_counts(c, p, l) for l in range(len(perturbation.levels))]
                              for c, controller in enumerate(self.controllers) if self.outcomes},
                 "notes": {controller.long_label: [self.level_note(c, p, l) for l in range(len(perturbation.levels))]
                           for c, controller in enumerate(self.controllers) if self.outcomes}}
                for p, perturbation in enumerate(self.perturbations)
            ],
            "margins": {controller.long_label: {perturbation.name: None if margin is None else list(margin)
                                                for perturbation, margin in zip(self.perturbations, self.margins(c))}
                        for c, controller in enumerate(self.controllers)},
            "margin_definition": "widest contiguous range of levels around the nominal one over which every run "
                                 "meets the criterion",
            "extension": {controller.long_label: (self.outcomes[c].extension.as_dict()
                                                  if self.outcomes and self.outcomes[c].extension else None)
                          for c, controller in enumerate(self.controllers)},
        }


def run_robustness_study(
    *, repeats: int, seed: int, perturbations: tuple[Perturbation, ...] | None = None,
    controllers: tuple[ControllerChoice, ...] = STUDIED_CONTROLLERS, params: AcrobotParams | None = None,
    step: float = DEFAULT_STEP, duration: float = DEFAULT_DURATION, runner: Runner | None = None,
    progress: Progress = False, budget: Budget = DEFAULT_BUDGET,
) -> RobustnessStudy:
    """Every (perturbation, level, repeat) for each controller, one batch per controller; the work and
    memory (:func:`robustness_estimate`) are checked against ``budget`` before any run is set up."""
    nominal = params or AcrobotParams.table1()
    perturbations = perturbations or default_perturbations()
    repeats = check_grid_size("repeats", repeats)
    budget.check(robustness_estimate(repeats=repeats, levels=sum(len(p.levels) for p in perturbations),
                                     controllers=len(controllers), step=step, duration=duration), "robustness study")
    settings = IntegrationSettings(step=step, duration=duration, control="zero_order_hold", seed=seed)
    starts = initial_states(repeats, seed=seed)
    levels = [(p, l, _rows_for(perturbation, level, nominal))
              for p, perturbation in enumerate(perturbations) for l, level in enumerate(perturbation.levels)]
    unperturbed = _inputs(nominal)
    changes = [np.zeros(len(perturbation.levels), bool) for perturbation in perturbations]
    for p, l, rows in levels:
        changes[p][l] = not all(np.array_equal(rows[name], unperturbed[name]) for name in unperturbed)
    count = len(levels) * repeats
    inputs = {name: np.repeat(np.array([rows[name] for _, _, rows in levels]), repeats, axis=0) for name in unperturbed}
    inputs["initial_states"] = np.tile(starts, (len(levels), 1))
    rates, outcomes = [], []
    with study_runner(runner, progress) as batch_runner:
        for controller in controllers:
            announce(progress, f"robustness: {controller.long_label}, {count} runs")
            problem = choice_problem(controller, design=nominal, settings=settings, **inputs)
            result = batch_runner.run(problem, description=f"robustness {controller.family}")
            classes = classify_batch(problem, result)
            announce(progress, f"robustness: {controller.long_label}, {int(np.sum(classes.near_moving))} runs still "
                               f"moving near the upright, again over a longer horizon")
            outcomes.append(extend_moving_runs(problem, result, classes, runner=batch_runner,
                                               description=f"robustness {controller.family}, longer"))
            success = result.converged.reshape(len(levels), repeats).mean(axis=1)
            per_family = [np.zeros(len(perturbation.levels)) for perturbation in perturbations]
            for (p, l, _), rate in zip(levels, success):
                per_family[p][l] = rate
            rates.append(tuple(per_family))
    largest = tuple(mismatch_eigenvalues(perturbation, nominal) if perturbation.kind == "scale"
                    else np.full(len(perturbation.levels), np.nan) for perturbation in perturbations)
    return RobustnessStudy(controllers=tuple(controllers), perturbations=tuple(perturbations),
                           success_rate=tuple(rates), repeats=repeats, seed=seed, settings=settings,
                           changes=tuple(changes), upright_largest_real_part=largest, outcomes=tuple(outcomes),
                           level_keys=tuple((p, l) for p, l, _ in levels))


def mismatch_eigenvalues(perturbation: Perturbation, nominal: AcrobotParams, gains=GAINS_AS_PRINTED):
    """Per level of a model-scale perturbation: the largest real part of the quotient closed loop's
    eigenvalues at the upright, law designed on ``nominal``, plant perturbed (complex-step Jacobian)."""
    values = []
    for level in perturbation.levels:
        plant = nominal.replace(**{perturbation.name: getattr(nominal, perturbation.name) * level})
        values.append(float(np.max(upright_eigenvalues(nominal, np.asarray(gains), plant=plant).real)))
    return np.array(values)

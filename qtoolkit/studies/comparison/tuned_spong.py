r"""A Spong controller tuned for one arm: a seeded search of its gains on the batch simulator.

Drake's ``AcrobotSpongController`` keeps its gains, its LQR weights and its ±20 N·m bound
whatever arm it drives. :func:`run_spong_tuning` chooses them for a given plant (the paper's
Table I arm by default), with the batch machinery the gain tuning of the quotient law uses
(:mod:`qtoolkit.studies.batch.tune`: seeded log-uniform samples, the sample count as a batch
dimension of one problem, a stated criterion, the work checked against a budget first):

1. **Scaled to the arm** (:func:`scaled_parameters`): the torque bound by the ratio of the
   largest gravity torque on the elbow, m2 g lc2 (link 2 horizontal), of the plant to that of
   Drake's default arm; the LQR input weight R by the inverse square of that ratio (Bryson's
   rule: the same cost for the same fraction of the bound); the energy gain k_e by the torque
   ratio over the ratio of the energy the swing-up must add, V(upright) − V(hanging) (so that
   the same fractional energy error asks for the same fraction of the bound). The PD gains
   k_p, k_d (a desired elbow acceleration per rad and per rad/s) and the LQR state weights do not
   depend on the masses and stay Drake's. The torque bound is not searched: it is the actuator.
2. **Searched**: k_e, k_p, k_d, the LQR weights (angles, rates, input: Q = diag(q_θ, q_θ, q_ω,
   q_ω), R) and the balancing threshold, each log-uniform over
   [scaled / :data:`RANGE_FACTOR`, scaled × :data:`RANGE_FACTOR`] (``default_rng(seed)``; the
   scaled set is sample 0), every set simulated from the same seeded criterion states
   (:func:`criterion_states`) over the studies' horizon and step.
3. **Criterion** (:attr:`SpongTuning.criterion`): the most criterion states swung up, then
   the shortest median time to upright; the :data:`CONFIRM_CANDIDATES` best sets by that rule
   run again at half the step, and the chosen set is the best by (the smaller of its two
   success counts, its median time). The Spong swing-up is chaotic over 30 s (a change of step
   changes verdicts), so a set whose count holds at h/2 is preferred to one whose count was luck.

Drake's own gains and bound, and the scaled set, are judged by the same criterion, so the
report can say what the search gained. The tuned law is then run like every other controller
of the comparison, in a Drake diagram cross-validated by ``solve_ivp``
(:func:`tuned_spong_choice`: a :class:`~qtoolkit.control.registry.ControllerChoice` that carries
the parameters and the plant they were tuned for), and :func:`batch_verdicts` gives the batch simulator's verdicts
for the same states, to check the one against the other.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.control.spong import SpongControllerParameters
from qtoolkit.core.conventions import PAPER_HANGING
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.studies.batch.simulator import (
    IntegrationSettings, make_problem, plant_parameter_row, spong_controller_parameters,
)
from qtoolkit.studies.batch.study import (
    DEFAULT_BUDGET, Budget, Progress, WorkEstimate, announce, check_grid_size, default_settings, steps_per_run,
    study_runner,
)

__all__ = [
    "CONFIRM_CANDIDATES", "NEAR_HANGING_SPREAD", "RANGE_FACTOR", "SEARCHED_PARAMETERS", "SPREAD_RATE",
    "TUNING_SAMPLES", "TUNING_SEED", "TUNING_STATES", "ArmScaling", "SpongTuning",
    "arm_scaling", "batch_verdicts", "criterion_states", "run_spong_tuning", "scaled_parameters",
    "spong_tuning_estimate", "tuned_spong_choice",
]

#: Seed of the search (samples and criterion states): fixed so that the report repeats exactly.
TUNING_SEED = 13
#: Parameter sets sampled (the scaled set is sample 0): 96 × 20 runs of 30 s at h = 2 ms take a
#: few seconds on this project's 2-core machine.
TUNING_SAMPLES = 96
#: Criterion states per set: half near hanging (the swing-up task), half anywhere.
TUNING_STATES = 20
#: Each searched parameter is drawn log-uniformly within this factor of its scaled value either way.
RANGE_FACTOR = 4.0
#: How many of the best sets are run again at half the step.
CONFIRM_CANDIDATES = 8
#: Half-width of the uniform box around hanging of the first half of the criterion states
#: [rad, rad, rad/s, rad/s]: off the hanging equilibrium (where the Spong law is zero and
#: rounding decides the start) by up to a tenth of a radian.
NEAR_HANGING_SPREAD = 0.1
#: Half-width of the rates of the other half [rad/s] (their angles are uniform over the circle).
SPREAD_RATE = 1.0
#: The searched parameters, in the order of :attr:`SpongTuning.samples`' columns.
SEARCHED_PARAMETERS: tuple[str, ...] = ("k_e", "k_p", "k_d", "q_angle", "q_rate", "r", "balancing_threshold")


@dataclass(frozen=True)
class ArmScaling:
    """How Drake's Spong parameters are scaled from Drake's default arm to a plant (:func:`arm_scaling`).

    Attributes
    ----------
    gravity_torque, reference_gravity_torque : float
        m2 g lc2 of the plant and of Drake's default arm [N·m]: the largest gravity torque on the elbow.
    energy_gain, reference_energy_gain : float
        V(upright) − V(hanging) of each [J]: the energy a swing-up from hanging must add.
    """

    gravity_torque: float
    reference_gravity_torque: float
    energy_gain: float
    reference_energy_gain: float

    @property
    def torque_ratio(self) -> float:
        return self.gravity_torque / self.reference_gravity_torque

    @property
    def energy_ratio(self) -> float:
        return self.energy_gain / self.reference_energy_gain


def _swing_energy(params: AcrobotParams) -> float:
    from qtoolkit.model.dynamics import AcrobotModel

    model = AcrobotModel(params)
    return float(model.potential_energy(np.zeros(2)) - model.potential_energy(np.asarray(PAPER_HANGING[:2])))


def arm_scaling(plant: AcrobotParams, reference: AcrobotParams | None = None) -> ArmScaling:
    """The ratios of :func:`scaled_parameters` between ``plant`` and ``reference`` (Drake's default arm)."""
    reference = reference or AcrobotParams.drake_default()
    return ArmScaling(gravity_torque=plant.m2 * plant.g * plant.lc2,
                      reference_gravity_torque=reference.m2 * reference.g * reference.lc2,
                      energy_gain=_swing_energy(plant), reference_energy_gain=_swing_energy(reference))


def scaled_parameters(plant: AcrobotParams, base: SpongControllerParameters | None = None) -> SpongControllerParameters:
    """Drake's Spong parameters (or ``base``) scaled from Drake's default arm to ``plant`` (module docstring, step 1)."""
    base = base or SpongControllerParameters.drake_default()
    scaling = arm_scaling(plant)
    return SpongControllerParameters(
        k_e=base.k_e * scaling.torque_ratio / scaling.energy_ratio, k_p=base.k_p, k_d=base.k_d,
        balancing_threshold=base.balancing_threshold, lqr_state_weights=base.lqr_state_weights,
        lqr_input_weight=base.lqr_input_weight / scaling.torque_ratio**2,
        torque_bound=base.torque_bound * scaling.torque_ratio,
    )


def _as_vector(parameters: SpongControllerParameters) -> NDArray[np.float64]:
    """The searched values of ``parameters`` (:data:`SEARCHED_PARAMETERS` order)."""
    weights = parameters.lqr_state_weights
    if weights[0] != weights[1] or weights[2] != weights[3]:
        raise InputError(f"the search varies one weight for both angles and one for both rates, got Q = {weights}")
    return np.array([parameters.k_e, parameters.k_p, parameters.k_d, weights[0], weights[2],
                     parameters.lqr_input_weight, parameters.balancing_threshold])


def _from_vector(values: NDArray[np.float64], torque_bound: float) -> SpongControllerParameters:
    k_e, k_p, k_d, q_angle, q_rate, r, threshold = (float(value) for value in values)
    return SpongControllerParameters(k_e=k_e, k_p=k_p, k_d=k_d, balancing_threshold=threshold,
                                     lqr_state_weights=(q_angle, q_angle, q_rate, q_rate), lqr_input_weight=r,
                                     torque_bound=torque_bound)


def criterion_states(count: int = TUNING_STATES, *, seed: int = TUNING_SEED) -> NDArray[np.float64]:
    """The criterion's initial paper states, shape (count, 4), from ``default_rng(seed + 1)`` (a
    stream other than the samples'): the first ⌈count/2⌉ uniform within ±:data:`NEAR_HANGING_SPREAD`
    of hanging, the rest with angles uniform over (−π, π] and rates within ±:data:`SPREAD_RATE`."""
    count = check_grid_size("number of criterion states", count)
    rng = np.random.default_rng(seed + 1)
    near = (count + 1) // 2
    hanging = np.asarray(PAPER_HANGING, dtype=float) + rng.uniform(-NEAR_HANGING_SPREAD, NEAR_HANGING_SPREAD, (near, 4))
    anywhere = np.column_stack([rng.uniform(-np.pi, np.pi, (count - near, 2)),
                                rng.uniform(-SPREAD_RATE, SPREAD_RATE, (count - near, 2))])
    return np.vstack([hanging, anywhere])


def spong_tuning_estimate(*, samples: int, states: int, settings: IntegrationSettings) -> WorkEstimate:
    """The work and memory of :func:`run_spong_tuning`: every set (and Drake's) from every state at h,
    the confirmed candidates again at h/2."""
    runs = float(samples + 1) * states
    confirm = float(min(CONFIRM_CANDIDATES, samples)) * states
    steps = steps_per_run(settings.step, settings.duration)
    return WorkEstimate(f"{samples + 1} Spong parameter sets × {states} states over {settings.duration:g} s at "
                        f"h = {settings.step:g} s, {min(CONFIRM_CANDIDATES, samples)} of them again at h/2",
                        runs * steps + confirm * 2.0 * steps, runs)


@dataclass(frozen=True)
class SpongTuning:
    """The search and its choice (:func:`run_spong_tuning`).

    Attributes
    ----------
    plant : AcrobotParams
        The arm the controller is tuned for (its design model and the simulated plant).
    scaling : ArmScaling
    drake, scaled, chosen : SpongControllerParameters
        Drake's defaults, the scaled set (sample 0) and the chosen one.
    samples : (n, 7)
        The searched values of every set (:data:`SEARCHED_PARAMETERS` columns).
    successes : (n,) int
        Criterion states swung up at h.
    median_time : (n,)
        Median time to upright over the states swung up [s] (NaN: none).
    confirmed : (m,) int
        Indices of the sets run again at h/2, best first; ``confirmed_successes`` their counts there.
    chosen_index : int
    drake_successes, drake_median_time : Drake's defaults (gains and ±20 N·m) on the same states at h.
    states : (s, 4)
        The criterion states (paper convention).
    settings : IntegrationSettings
        The search's (h, horizon, ball and hold of the convergence criterion).
    seed : int
    wall_time : float
        How long the search took [s].
    """

    plant: AcrobotParams
    scaling: ArmScaling
    drake: SpongControllerParameters
    scaled: SpongControllerParameters
    chosen: SpongControllerParameters
    samples: NDArray[np.float64] = field(repr=False)
    successes: NDArray[np.int64] = field(repr=False)
    median_time: NDArray[np.float64] = field(repr=False)
    confirmed: NDArray[np.int64] = field(repr=False)
    confirmed_successes: NDArray[np.int64] = field(repr=False)
    chosen_index: int
    drake_successes: int
    drake_median_time: float
    states: NDArray[np.float64] = field(repr=False)
    settings: IntegrationSettings
    seed: int
    wall_time: float

    @property
    def state_count(self) -> int:
        return int(len(self.states))

    @property
    def chosen_successes(self) -> tuple[int, int]:
        """The chosen set's criterion states swung up at h and at h/2."""
        position = int(np.flatnonzero(self.confirmed == self.chosen_index)[0])
        return int(self.successes[self.chosen_index]), int(self.confirmed_successes[position])

    @property
    def criterion(self) -> str:
        """The criterion in words, with its numbers."""
        near = (self.state_count + 1) // 2
        return (
            f"most of {self.state_count} seeded initial states swung up ({near} within ±{NEAR_HANGING_SPREAD:g} of "
            f"hanging, {self.state_count - near} with any angles and rates within ±{SPREAD_RATE:g} rad/s; upright: "
            f"‖x‖₂ ≤ {self.settings.ball:g}, angles mod 2π, for the last {self.settings.hold:g} s of "
            f"{self.settings.duration:g} s, RK4 h = {self.settings.step:g} s), then the shortest median time to "
            f"upright; the {len(self.confirmed)} best sets again at h = {self.settings.step / 2:g} s, chosen by the "
            "smaller of the two counts, then the median time"
        )

    def as_dict(self) -> dict:
        """JSON-ready values."""
        def parameters(value: SpongControllerParameters) -> dict:
            return {name: (list(item) if isinstance(item, tuple) else item) for name, item in value.__dict__.items()}

        return {
            "plant": self.plant.as_dict(), "samples": int(len(self.samples)), "states": self.state_count,
            "seed": self.seed, "criterion": self.criterion, "drake": parameters(self.drake),
            "scaled": parameters(self.scaled), "chosen": parameters(self.chosen),
            "successes": {"drake": self.drake_successes, "scaled": int(self.successes[0]),
                          "chosen_h": self.chosen_successes[0], "chosen_half_h": self.chosen_successes[1]},
            "median_time_to_upright": {"drake": _finite_or_none(self.drake_median_time),
                                       "scaled": _finite_or_none(self.median_time[0]),
                                       "chosen": _finite_or_none(self.median_time[self.chosen_index])},
            "torque_ratio": self.scaling.torque_ratio, "energy_ratio": self.scaling.energy_ratio,
        }


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _batch(plant: AcrobotParams, parameter_sets: list[SpongControllerParameters], states: NDArray[np.float64],
           settings: IntegrationSettings, runner, description: str) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Every set from every state in one problem: (successes per set, median time to upright per set)."""
    rows = np.vstack([spong_controller_parameters(plant, parameters) for parameters in parameter_sets])
    problem = make_problem(family="spong", initial_states=np.tile(states, (len(parameter_sets), 1)),
                           plant_parameters=plant_parameter_row(plant),
                           controller_parameters=np.repeat(rows, len(states), axis=0), settings=settings)
    result = runner.run(problem, description=description)
    converged = result.converged.reshape(len(parameter_sets), len(states))
    times = result.time_to_upright.reshape(len(parameter_sets), len(states))
    medians = np.array([np.median(row[ok]) if ok.any() else np.nan for row, ok in zip(times, converged)])
    return converged.sum(axis=1).astype(np.int64), medians


def _rank(successes: NDArray[np.int64], medians: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices best first: most successes, then shortest median time (NaN last), then lowest index."""
    return np.lexsort((np.arange(len(successes)), np.where(np.isfinite(medians), medians, np.inf), -successes))


def run_spong_tuning(
    *, plant: AcrobotParams | None = None, samples: int = TUNING_SAMPLES, states: int = TUNING_STATES,
    seed: int = TUNING_SEED, settings: IntegrationSettings | None = None, runner=None, progress: Progress = None,
    budget: Budget = DEFAULT_BUDGET,
) -> SpongTuning:
    """Search Spong's gains, LQR weights and threshold for ``plant`` (default Table I); see the module docstring.

    The work (:func:`spong_tuning_estimate`) is checked against ``budget`` before any run.
    """
    started = time.perf_counter()
    plant = plant or AcrobotParams.table1()
    samples = check_grid_size("number of Spong parameter sets", samples)
    states = check_grid_size("number of criterion states", states)
    settings = settings or default_settings()
    budget.check(spong_tuning_estimate(samples=samples, states=states, settings=settings), "Spong tuning")
    initial = criterion_states(states, seed=seed)
    drake, scaled = SpongControllerParameters.drake_default(), scaled_parameters(plant)
    centre = _as_vector(scaled)
    rng = np.random.default_rng(seed)
    draws = centre * np.exp(rng.uniform(-math.log(RANGE_FACTOR), math.log(RANGE_FACTOR), (samples - 1, len(centre))))
    values = np.vstack([centre[None, :], draws])
    parameter_sets = [_from_vector(row, scaled.torque_bound) for row in values]
    with study_runner(runner, progress) as batch_runner:
        announce(progress, f"Spong tuning: {samples} parameter sets and Drake's × {states} states")
        successes, medians = _batch(plant, [*parameter_sets, drake], initial, settings, batch_runner, "Spong tuning")
        drake_successes, drake_median = int(successes[-1]), float(medians[-1])
        successes, medians = successes[:-1], medians[:-1]
        confirmed = _rank(successes, medians)[:CONFIRM_CANDIDATES]
        announce(progress, f"Spong tuning: the {len(confirmed)} best sets again at h/2")
        half = replace(settings, step=settings.step / 2)
        confirmed_successes, _ = _batch(plant, [parameter_sets[i] for i in confirmed], initial, half, batch_runner,
                                        "Spong tuning at h/2")
    robust = np.minimum(successes[confirmed], confirmed_successes)
    best = int(confirmed[_rank(robust, medians[confirmed])[0]])
    return SpongTuning(
        plant=plant, scaling=arm_scaling(plant), drake=drake, scaled=scaled, chosen=parameter_sets[best],
        samples=values, successes=successes, median_time=medians, confirmed=confirmed.astype(np.int64),
        confirmed_successes=confirmed_successes, chosen_index=best, drake_successes=drake_successes,
        drake_median_time=drake_median, states=initial, settings=settings, seed=int(seed),
        wall_time=time.perf_counter() - started,
    )


def batch_verdicts(parameters: SpongControllerParameters, plant: AcrobotParams, initial_states: dict[str, object], *,
                   settings: IntegrationSettings | None = None) -> dict[str, tuple[bool, float]]:
    """The batch simulator's verdict for the Spong law with ``parameters`` designed on and run on
    ``plant`` from each named paper state: name → (converged, time to upright [s], NaN if not)."""
    settings = settings or default_settings()
    names = list(initial_states)
    problem = make_problem(family="spong", initial_states=np.array([initial_states[name] for name in names], float),
                           plant_parameters=plant_parameter_row(plant),
                           controller_parameters=spong_controller_parameters(plant, parameters), settings=settings)
    with study_runner(None, None) as runner:
        result = runner.run(problem, description="tuned Spong, batch verdicts")
    return {name: (bool(result.converged[i]), float(result.time_to_upright[i])) for i, name in enumerate(names)}


@lru_cache(maxsize=8)
def _cached_tuning(plant: AcrobotParams, samples: int, states: int, seed: int) -> SpongTuning:
    return run_spong_tuning(plant=plant, samples=samples, states=states, seed=seed)


def tuned_spong_choice(plant_name: str = "table1", *, samples: int = TUNING_SAMPLES, states: int = TUNING_STATES,
                       seed: int = TUNING_SEED) -> tuple[ControllerChoice, SpongTuning]:
    """The tuned controller for the named plant (:func:`qtoolkit.robots.registry.named_plant`) and its
    search, computed once per process for the same arguments."""
    from qtoolkit.robots.registry import named_plant

    plant = named_plant(plant_name)
    tuning = _cached_tuning(plant.params, int(samples), int(states), int(seed))
    return ControllerChoice.spong(parameters=tuning.chosen, tuned_for=plant.name), tuning

r"""Gain tuning: the trade-off between peak torque, peak velocity and time to upright, and saturation.

The gain search (:func:`run_gain_search`) samples k1…k4 log-uniformly over stated ranges (seeded;
the paper's k = (10, 1, 1, 1) is always sample 0), keeps the sets whose closed loop linearised
at the upright is asymptotically stable, simulates each from the hanging state (π, 0, 0, 0) in
one batch (the gains are a batch dimension) and keeps those that swing up. Among them the Pareto
front of (peak |u|, peak max(|x3|, |x4|), time to upright) — all three minimised — is the
trade-off; a few sets are chosen from it (the extreme of each objective and a balanced one) and,
with the set of largest domain of attraction among sampled feasible sets, compared with the
paper's gains on the (x1, x2) map at rest. Each chosen set's fraction comes with its grid and
its step check at h/2 (:func:`qtoolkit.studies.batch.doa.halving_check`); every simulated run
is classified (:mod:`qtoolkit.studies.batch.outcomes`).

Linearised eigenvalues: the Jacobian of F(x) = f(x) + g(x) u(x) at x = 0 by complex-step
differentiation (:func:`upright_jacobian`), vectorised over the gain sets. Four eigenvalues near
−1 form a nearly defective cluster, so they are known only to ~√ε; stability needs only their
sign, which is far from in doubt for the sets kept.

The saturation study (:func:`run_saturation_study`) runs the paper's three initial states
(:data:`qtoolkit.paper.section4.INITIAL_STATES_AS_PRINTED`) against a list of torque limits for
the quotient law (both treatments) and the Spong controller. The limit is the actuator's: it
clips whatever the controller asks (Spong's own ±20 N·m bound stays part of its design).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.conventions import PAPER_HANGING
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED, INITIAL_STATES_AS_PRINTED
from qtoolkit.sim.outcomes import OUTCOME_CLASSES
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.doa import StateSlice, doa_map, halving_estimate
from qtoolkit.studies.batch.outcomes import BatchOutcomes, classify_batch
from qtoolkit.studies.batch.simulator import (
    IntegrationSettings, choice_problem, make_problem, plant_parameter_row, quotient_controller_parameters,
)
from qtoolkit.studies.batch.study import (
    DEFAULT_BUDGET, STUDIED_CONTROLLERS, Budget, Progress, WorkEstimate, announce, check_grid_size, check_range,
    default_settings, steps_per_run, study_runner,
)

__all__ = [
    "COMPLEX_STEP", "DEFAULT_DOA_CANDIDATES", "DEFAULT_DOA_GRID", "DEFAULT_DOA_HALVING_CELLS", "DEFAULT_DOA_SCREEN_GRID",
    "DEFAULT_GAIN_RANGES", "DEFAULT_TORQUE_LIMITS", "MAX_CHOSEN_SETS", "SCREENING_SEED_OFFSET", "ChosenGains",
    "GainSearch", "SaturationStudy", "TuneStudy", "gain_search_estimate", "pareto_front", "run_gain_search",
    "run_saturation_study", "sample_gains", "saturation_estimate", "upright_eigenvalues", "upright_jacobian"
]

#: Default sampling ranges of k1…k4 (log-uniform), around the paper's (10, 1, 1, 1).
DEFAULT_GAIN_RANGES: tuple[tuple[float, float], ...] = ((0.5, 50.0), (0.1, 10.0), (0.1, 10.0), (0.1, 10.0))
#: Default sizes of the domain-of-attraction comparison of the search: the grid of the chosen
#: sets' maps, how many other feasible sets are screened for a wide one, and the screening grid.
DEFAULT_DOA_GRID = 30
DEFAULT_DOA_CANDIDATES = 16
DEFAULT_DOA_SCREEN_GRID = 12
#: Cells of each chosen set's map run again at h/2 (its step check; every other cell of a 30 × 30
#: map): the chosen maps are compared with one another on their fractions, so their check asks
#: only whether the verdicts are reproducible (a change of 0.44 % is resolved), at a quarter of the
#: cells.
DEFAULT_DOA_HALVING_CELLS = 225
#: Torque limits of the saturation study [N·m] (inf: none).
DEFAULT_TORQUE_LIMITS = (5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, np.inf)
#: Imaginary step h [rad, rad/s] of the complex-step Jacobian: there is no subtraction, so h can
#: be far below any rounding of x and the O(h²) truncation vanishes.
COMPLEX_STEP = 1e-30
#: The order in which feasible sets are screened for a wide domain of attraction is drawn from
#: ``default_rng(seed + SCREENING_SEED_OFFSET)``: a stream other than the gain samples'
#: ``default_rng(seed)``, so that the screening order is independent of the samples.
SCREENING_SEED_OFFSET = 1
#: Most gain sets measured on the full DoA map (:func:`_choose`: the paper's, the best of each
#: of the three objectives and a balanced one; then the widest screened one).
MAX_CHOSEN_SETS = 6


def gain_search_estimate(*, samples: int, doa_grid: int, doa_candidates: int, doa_screen_grid: int, step: float,
                         duration: float, doa_halving_cells: int = DEFAULT_DOA_HALVING_CELLS) -> WorkEstimate:
    """The work and memory of :func:`run_gain_search`, every sampled set assumed stable (an upper bound):
    the runs from hanging, the screening maps and the chosen sets' maps with their step checks."""
    steps = steps_per_run(step, duration)
    screened = float(min(doa_candidates, max(samples - 1, 0))) * float(doa_screen_grid) ** 2
    maps = float(min(MAX_CHOSEN_SETS, samples))
    chosen = maps * float(doa_grid) ** 2
    runs = float(samples) + screened + chosen
    check = halving_estimate((doa_grid, doa_grid), step=step, duration=duration, cells=doa_halving_cells)
    return WorkEstimate(
        f"{samples} gain sets, {min(doa_candidates, max(samples - 1, 0))} screening maps of {doa_screen_grid}² and up "
        f"to {min(MAX_CHOSEN_SETS, samples)} maps of {doa_grid}² ({check.description}), over {duration:g} s at "
        f"h = {step:g} s",
        runs * steps + maps * check.state_steps, max(float(samples), float(doa_screen_grid) ** 2, float(doa_grid) ** 2))


def saturation_estimate(*, limits: int, controllers: int = len(STUDIED_CONTROLLERS), step: float,
                        duration: float) -> WorkEstimate:
    """The work and memory of :func:`run_saturation_study` with ``limits`` torque limits."""
    runs_per_controller = float(len(INITIAL_STATES_AS_PRINTED)) * float(limits)
    return WorkEstimate(f"{controllers}×{runs_per_controller:.0f} saturation runs over {duration:g} s at "
                        f"h = {step:g} s",
                        controllers * runs_per_controller * steps_per_run(step, duration), runs_per_controller)


@lru_cache(maxsize=None)
def _complex_fields():
    from qtoolkit.core import notation
    from qtoolkit.method.backward import raw_law
    from qtoolkit.model import derivation
    from qtoolkit.model.codegen import compile_plain

    symbolic = derivation.derive_physical()
    plant = compile_plain((*notation.STATE, notation.u, *derivation.PHYSICAL_PARAMETERS),
                          list(symbolic.f + symbolic.g * notation.u), backend="numpy", cse=True)
    return raw_law("unwrapped"), plant


def upright_jacobian(params: AcrobotParams, gains: NDArray[np.float64], *,
                     plant: AcrobotParams | None = None) -> NDArray[np.float64]:
    """∂F/∂x at the upright for gain sets (m, 4), shape (m, 4, 4), by complex-step differentiation:
    J e_j = Im F(i h e_j)/h with h = :data:`COMPLEX_STEP` (no subtraction, exact to rounding), of
    the symbolic law (:func:`qtoolkit.method.backward.raw_law`, which numpy evaluates on complex
    numbers) and plant (:func:`qtoolkit.model.derivation.derive_physical`).

    The law is designed on ``params``; the plant is ``plant`` (default the same model). The exact
    route of :func:`qtoolkit.checks.eigenvalues.analytic_jacobian` (rational arithmetic) is orders
    of magnitude slower per gain set; a test checks that both give the same matrix.
    """
    from qtoolkit.model import derivation

    gains = np.asarray(gains, dtype=float).reshape(-1, 4)
    law, plant_field = _complex_fields()
    count, constants = len(gains), params.lumped_constants()
    physical = [getattr(plant or params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS]
    jacobian = np.zeros((count, 4, 4))
    for column in range(4):
        state = [np.zeros(count, complex) for _ in range(4)]
        state[column] = state[column] + 1j * COMPLEX_STEP
        torque = law(*state, *gains.T, *constants, params.g)
        rates = plant_field(*state, torque, *physical)
        for row in range(4):
            jacobian[:, row, column] = np.broadcast_to(np.imag(rates[row]), (count,)) / COMPLEX_STEP
    return jacobian


def upright_eigenvalues(params: AcrobotParams, gains: NDArray[np.float64], *,
                        plant: AcrobotParams | None = None) -> NDArray[np.complex128]:
    """Eigenvalues of :func:`upright_jacobian`, shape (m, 4).

    Both angle treatments have the same linearisation (the ζ branches agree near x2 = 0).
    """
    return np.linalg.eigvals(upright_jacobian(params, gains, plant=plant))


def sample_gains(count: int, *, seed: int, ranges=DEFAULT_GAIN_RANGES) -> NDArray[np.float64]:
    """``count`` gain sets: the paper's first, then log-uniform draws over ``ranges`` (seeded)."""
    count = check_grid_size("number of gain samples", count)
    if len(ranges) != 4:
        raise InputError("gain ranges must be four (low, high) pairs")
    bounds = [check_range(f"range of k{index + 1}", *pair) for index, pair in enumerate(ranges)]
    if any(low <= 0 for low, _ in bounds):
        raise InputError("gain ranges must be positive (the gains are sampled log-uniformly)")
    low, high = np.log([pair[0] for pair in bounds]), np.log([pair[1] for pair in bounds])
    draws = np.exp(np.random.default_rng(seed).uniform(low, high, size=(count - 1, 4)))
    return np.vstack([np.asarray(GAINS_AS_PRINTED)[None, :], draws])


def pareto_front(objectives: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Non-dominated rows of (n, m) objectives, all minimised (no other row ≤ everywhere, < somewhere).

    A row that dominates another precedes it in lexicographic order, and a dominated row is
    dominated by some row of the front (dominance is a strict partial order on finitely many
    rows), so the rows are taken in that order and each is compared with the front found so far
    only: O(n · front) instead of all pairs (2e4 sets: 0.03 s instead of 21 s).
    """
    objectives = np.asarray(objectives, dtype=float)
    front = np.zeros(len(objectives), bool)
    if len(objectives) == 0:
        return front
    objectives = objectives.reshape(len(objectives), -1)
    members = np.empty_like(objectives)
    count = 0
    for index in np.lexsort(objectives.T[::-1]):
        row = objectives[index]
        kept = members[:count]
        if not np.any(np.all(kept <= row, axis=1) & np.any(kept < row, axis=1)):
            members[count] = row
            count += 1
            front[index] = True
    return front


@dataclass(frozen=True)
class ChosenGains:
    """A gain set chosen from the search and why, with its domain-of-attraction fraction.

    ``doa_grid`` is the map's grid, ``doa_step_halving`` its step check
    (:meth:`qtoolkit.studies.batch.doa.StepHalving.as_dict`) and ``doa_counts`` its runs per
    outcome class.
    """

    name: str
    gains: tuple[float, float, float, float]
    reason: str
    peak_torque: float
    peak_velocity: float
    time_to_upright: float
    doa_fraction: float = float("nan")
    doa_grid: tuple[int, int] = (0, 0)
    doa_step_halving: dict | None = None
    doa_counts: dict | None = None

    @property
    def doa_reliable(self) -> bool:
        """The map's verdicts are reproducible at h/2 (its fraction is a domain of attraction)."""
        return self.doa_step_halving is not None and self.doa_step_halving["verdict"] == "reproducible"

    def as_dict(self) -> dict:
        return {**asdict(self), "gains": list(self.gains), "doa_grid": list(self.doa_grid)}


@dataclass(frozen=True)
class GainSearch:
    """Every sampled gain set with its eigenvalues, outcome and objectives.

    Attributes
    ----------
    gains : (n, 4)
    eigenvalues : (n, 4) complex
    stable : (n,) — all linearised eigenvalues with negative real part
    swung_up : (n,) — stable and converged from the hanging state (unstable sets are not simulated)
    outcomes : the classes of the simulated sets' runs from hanging (None when none was simulated),
        ``simulated`` their indices into ``gains``
    peak_torque, peak_velocity, time_to_upright : (n,) (NaN where not simulated / not converged)
    pareto : (n,) — on the front of the feasible (stable and swung-up) sets
    chosen : the chosen sets (the paper's first), with DoA fractions
    """

    angles: str
    gains: NDArray[np.float64]
    eigenvalues: NDArray[np.complex128]
    stable: NDArray[np.bool_]
    swung_up: NDArray[np.bool_]
    peak_torque: NDArray[np.float64]
    peak_velocity: NDArray[np.float64]
    time_to_upright: NDArray[np.float64]
    pareto: NDArray[np.bool_]
    chosen: tuple[ChosenGains, ...]
    doa_grid: int
    ranges: tuple[tuple[float, float], ...]
    seed: int
    criterion: str
    outcomes: BatchOutcomes | None = None
    simulated: NDArray[np.int64] | None = None

    def outcome_counts(self) -> dict[str, int]:
        """The simulated (stable) sets' runs from hanging, per outcome class."""
        if self.outcomes is None:
            return {}
        return self.outcomes.counts()

    @property
    def feasible(self) -> NDArray[np.bool_]:
        return self.stable & self.swung_up

    def arrays(self) -> dict[str, NDArray]:
        return {
            "gains": self.gains, "eigenvalues": self.eigenvalues, "stable": self.stable, "swung_up": self.swung_up,
            "peak_torque": self.peak_torque, "peak_velocity": self.peak_velocity,
            "time_to_upright": self.time_to_upright, "pareto": self.pareto,
            "chosen_gains": np.array([c.gains for c in self.chosen]),
            "chosen_doa_fraction": np.array([c.doa_fraction for c in self.chosen]),
            "outcome_from_hanging": self.outcome_from_hanging(),
        }

    def outcome_from_hanging(self) -> NDArray[np.int8]:
        """Each set's class from hanging (index into :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES`; −1: not simulated)."""
        codes = np.full(len(self.gains), -1, np.int8)
        if self.outcomes is not None and self.simulated is not None:
            codes[self.simulated] = self.outcomes.codes
        return codes

    def as_dict(self) -> dict:
        return {
            "angles": self.angles, "samples": int(len(self.gains)), "stable": int(self.stable.sum()),
            "feasible": int(self.feasible.sum()),
            "pareto": [
                {"gains": self.gains[i].tolist(), "peak_torque": float(self.peak_torque[i]),
                 "peak_velocity": float(self.peak_velocity[i]), "time_to_upright": float(self.time_to_upright[i])}
                for i in np.flatnonzero(self.pareto)
            ],
            "chosen": [c.as_dict() for c in self.chosen], "criterion": self.criterion,
            "doa_grid": [self.doa_grid, self.doa_grid],
            "outcomes_from_hanging": None if self.outcomes is None else self.outcomes.as_dict(),
        }


def _choose(pareto: NDArray[np.bool_], objectives: NDArray[np.float64]) -> list[tuple[str, int, str]]:
    """(name, index, reason) of the chosen sets: the paper, each objective's best, a balanced one."""
    chosen = [("paper", 0, "the paper's gains (Sec. IV)")]
    front = np.flatnonzero(pareto)
    if len(front) == 0:
        return chosen
    for column, (name, label) in enumerate((("low torque", "lowest peak |u|"), ("low velocity", "lowest peak velocity"),
                                            ("fast", "shortest time to upright"))):
        best = front[np.argmin(objectives[front, column])]
        chosen.append((name, int(best), f"{label} on the front"))
    # Balanced: the smallest sum of log-objectives normalised to [0, 1] over the front.
    logs = np.log(objectives[front])
    span = np.ptp(logs, axis=0)
    normalised = (logs - logs.min(axis=0)) / np.where(span > 0, span, 1.0)
    best = front[np.argmin(normalised.sum(axis=1))]
    chosen.append(("balanced", int(best), "smallest sum of normalised log-objectives on the front"))
    # A set chosen twice keeps its first name (the paper's gains stay "paper").
    return [pick for number, pick in enumerate(chosen) if pick[1] not in {index for _, index, _ in chosen[:number]}]


def run_gain_search(
    *, samples: int, seed: int, angles: str = "unwrapped", ranges=DEFAULT_GAIN_RANGES,
    params: AcrobotParams | None = None, settings: IntegrationSettings | None = None,
    doa_grid: int = DEFAULT_DOA_GRID, doa_candidates: int = DEFAULT_DOA_CANDIDATES,
    doa_screen_grid: int = DEFAULT_DOA_SCREEN_GRID, doa_halving_cells: int = DEFAULT_DOA_HALVING_CELLS,
    runner: Runner | None = None, progress: Progress = False, budget: Budget = DEFAULT_BUDGET,
) -> GainSearch:
    """Sample gains, filter by linear stability, simulate from hanging, find the front, compare DoAs.

    ``doa_candidates`` other feasible sets (a seeded random order) are screened on a
    ``doa_screen_grid``² map; the widest joins the chosen sets, all of which are then measured on a
    ``doa_grid``² map, checked at h/2 on at most ``doa_halving_cells`` of its cells. The work and
    memory (:func:`gain_search_estimate`) are checked against ``budget`` before any gain is drawn.
    """
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    check_grid_size("number of gain samples", samples)
    check_grid_size("DoA grid", doa_grid)
    check_grid_size("DoA screening grid", doa_screen_grid)
    check_grid_size("DoA candidates", doa_candidates)
    check_grid_size("DoA step-check cells", doa_halving_cells)
    budget.check(gain_search_estimate(samples=samples, doa_grid=doa_grid, doa_candidates=doa_candidates,
                                      doa_screen_grid=doa_screen_grid, step=settings.step, duration=settings.duration,
                                      doa_halving_cells=doa_halving_cells),
                 "gain search")
    gains = sample_gains(samples, seed=seed, ranges=ranges)

    def gain_map(index: int, grid: int, description: str, halving_cells: int = 0):
        return doa_map(controller=ControllerChoice.quotient(angles, gains[index]), state_slice=StateSlice.angles(grid),
                       params=params, settings=settings, runner=batch_runner, find_equilibria=False,
                       description=description, budget=budget, halving_cells=halving_cells)

    with study_runner(runner, progress) as batch_runner:
        announce(progress, f"gain search: eigenvalues of {len(gains)} gain sets")
        eigenvalues = upright_eigenvalues(params, gains)
        stable = np.all(eigenvalues.real < 0, axis=1)
        count = len(gains)
        peak_torque, peak_velocity, time_to_upright = (np.full(count, np.nan) for _ in range(3))
        swung_up = np.zeros(count, bool)
        indices = np.flatnonzero(stable)
        outcomes = None
        if len(indices):
            announce(progress, f"gain search: {len(indices)} stable sets from the hanging state")
            # One problem for every stable set: the gains are its batch dimension.
            problem = make_problem(
                family=ControllerChoice.quotient(angles).family, initial_states=PAPER_HANGING,
                plant_parameters=plant_parameter_row(params),
                controller_parameters=quotient_controller_parameters(params, gains[indices]), settings=settings,
            )
            result = batch_runner.run(problem, description="gain sets")
            outcomes = classify_batch(problem, result)
            swung_up[indices] = converged = result.converged
            peak_torque[indices] = np.where(converged, result.peak_torque, np.nan)
            peak_velocity[indices] = np.where(converged, result.peak_velocity, np.nan)
            time_to_upright[indices] = result.time_to_upright
        feasible = stable & swung_up
        objectives = np.column_stack([peak_torque, peak_velocity, time_to_upright])
        pareto = np.zeros(count, bool)
        if feasible.any():
            pareto[np.flatnonzero(feasible)] = pareto_front(objectives[feasible])
        picks = _choose(pareto, objectives)
        # DoA screening: other feasible sets (seeded order) on a coarse map; the widest joins the picks.
        picked = {index for _, index, _ in picks}
        order = np.random.default_rng(seed + SCREENING_SEED_OFFSET).permutation(np.flatnonzero(feasible))
        others = [int(i) for i in order if i not in picked]
        screened = {index: gain_map(index, doa_screen_grid, f"DoA screen {index}").fraction
                    for index in others[:doa_candidates]}
        if screened:
            widest = max(screened, key=lambda index: (screened[index], -index))
            picks.append(("wide DoA", widest,
                          f"largest DoA on a {doa_screen_grid}² screen of {len(screened)} other feasible sets"))
        chosen = []
        for name, index, reason in picks:
            announce(progress, f"gain search: DoA of the {name!r} set on a {doa_grid}×{doa_grid} map")
            item = gain_map(index, doa_grid, f"DoA {name}", halving_cells=doa_halving_cells)
            chosen.append(ChosenGains(
                name=name, gains=tuple(float(k) for k in gains[index]), reason=reason,
                peak_torque=float(peak_torque[index]), peak_velocity=float(peak_velocity[index]),
                time_to_upright=float(time_to_upright[index]), doa_fraction=item.fraction,
                doa_grid=tuple(item.slice.sizes), doa_step_halving=item.halving.as_dict(),
                doa_counts=item.outcomes.counts(),
            ))
    return GainSearch(
        angles=angles, gains=gains, eigenvalues=eigenvalues, stable=stable, swung_up=swung_up,
        peak_torque=peak_torque, peak_velocity=peak_velocity, time_to_upright=time_to_upright, pareto=pareto,
        chosen=tuple(chosen), doa_grid=doa_grid, ranges=tuple(tuple(pair) for pair in ranges), seed=seed,
        criterion=settings.criterion(), outcomes=outcomes, simulated=indices,
    )


@dataclass(frozen=True)
class SaturationStudy:
    """Success of each controller from each initial state against the torque limit.

    ``success[c, s, l]`` for controller c, initial state s, limit l; ``outcome_codes[c, s, l]``
    the run's class (index into :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES`) and
    ``outcomes[c]`` controller c's classes with their figures (runs in (state, limit) order).
    """

    controllers: tuple[ControllerChoice, ...]
    initial_states: tuple[tuple[str, tuple[float, ...]], ...]
    limits: NDArray[np.float64]
    success: NDArray[np.bool_]
    time_to_upright: NDArray[np.float64]
    criterion: str
    outcome_codes: NDArray[np.int8] | None = None
    outcomes: tuple[BatchOutcomes, ...] = ()

    def describe(self, c: int, s: int, l: int) -> str:
        """The class of run (c, s, l) with its figures."""
        return self.outcomes[c].describe(s * len(self.limits) + l)

    def smallest_limit(self) -> NDArray[np.float64]:
        """Per (controller, state): the smallest limit from which every larger one succeeds (NaN: none)."""
        out = np.full(self.success.shape[:2], np.nan)
        order = np.argsort(self.limits)
        for c, s in np.ndindex(*out.shape):
            ok = self.success[c, s, order]
            if ok[-1]:
                last_failure = np.flatnonzero(~ok)
                out[c, s] = self.limits[order][last_failure[-1] + 1] if len(last_failure) else self.limits[order][0]
        return out

    def arrays(self) -> dict[str, NDArray]:
        arrays = {"limits": self.limits, "success": self.success, "time_to_upright": self.time_to_upright,
                  "initial_states": np.array([state for _, state in self.initial_states])}
        if self.outcome_codes is not None:
            arrays["outcome"] = self.outcome_codes
        return arrays

    def as_dict(self) -> dict:
        smallest = self.smallest_limit()
        return {
            "limits": [None if not np.isfinite(v) else float(v) for v in self.limits],
            "criterion": self.criterion,
            "rows": [
                {"controller": controller.long_label, "initial_state": name,
                 "success": self.success[c, s].tolist(),
                 "outcome": [OUTCOME_CLASSES[int(code)] for code in self.outcome_codes[c, s]]
                 if self.outcome_codes is not None else None,
                 "smallest_sufficient_limit": float(smallest[c, s]) if np.isfinite(smallest[c, s]) else None}
                for c, controller in enumerate(self.controllers) for s, (name, _) in enumerate(self.initial_states)
            ],
        }


def run_saturation_study(
    *, limits=DEFAULT_TORQUE_LIMITS, controllers: tuple[ControllerChoice, ...] = STUDIED_CONTROLLERS,
    params: AcrobotParams | None = None, settings: IntegrationSettings | None = None, runner: Runner | None = None,
    progress: Progress = False, budget: Budget = DEFAULT_BUDGET,
) -> SaturationStudy:
    """The paper's three initial states × ``limits`` for each controller (one batch per controller),
    checked against ``budget`` first (:func:`saturation_estimate`)."""
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    limits = np.asarray(limits, dtype=float).reshape(-1)
    if len(limits) == 0 or np.any(np.isnan(limits)) or np.any(limits <= 0):
        raise InputError("torque limits must be a non-empty list of positive numbers (inf for none)")
    budget.check(saturation_estimate(limits=len(limits), controllers=len(controllers), step=settings.step,
                                     duration=settings.duration), "saturation study")
    states = tuple((name, tuple(state)) for name, state in INITIAL_STATES_AS_PRINTED.items())
    success = np.zeros((len(controllers), len(states), len(limits)), bool)
    time_to_upright = np.full(success.shape, np.nan)
    codes = np.zeros(success.shape, np.int8)
    outcomes = []
    initial = np.repeat(np.array([state for _, state in states]), len(limits), axis=0)
    per_run_limits = np.tile(limits, len(states))
    with study_runner(runner, progress) as batch_runner:
        for c, controller in enumerate(controllers):
            announce(progress, f"saturation: {controller.long_label}, {len(initial)} runs")
            problem = choice_problem(controller, design=params, initial_states=initial, settings=settings,
                                     torque_limits=per_run_limits)
            result = batch_runner.run(problem, description=f"saturation {controller.family}")
            success[c] = result.converged.reshape(len(states), len(limits))
            time_to_upright[c] = result.time_to_upright.reshape(len(states), len(limits))
            outcomes.append(classify_batch(problem, result))
            codes[c] = outcomes[-1].codes.reshape(len(states), len(limits))
    return SaturationStudy(controllers=tuple(controllers), initial_states=states, limits=limits, success=success,
                           time_to_upright=time_to_upright, criterion=settings.criterion(), outcome_codes=codes,
                           outcomes=tuple(outcomes))


@dataclass(frozen=True)
class TuneStudy:
    """The gain-tuning study: the search with its chosen sets, and the saturation study."""

    search: GainSearch
    saturation: SaturationStudy

    def arrays(self) -> dict[str, NDArray]:
        """npz content: the search's and the saturation study's arrays, prefixed by their part."""
        return {**{f"search_{key}": value for key, value in self.search.arrays().items()},
                **{f"saturation_{key}": value for key, value in self.saturation.arrays().items()}}

    def as_dict(self) -> dict:
        """JSON-ready (the claims are judged separately: :func:`qtoolkit.studies.batch.claims.tune_claims`)."""
        return {"search": self.search.as_dict(), "saturation": self.saturation.as_dict()}

r"""Domain of attraction: success maps over slices of the state space, and where the failures end.

A :class:`StateSlice` varies two state components over a box (cell centres of an n_a × n_b
grid, so every point stands for an equal area) with the other two fixed — by default (x1, x2)
over (−π, π]² with zero velocities. :func:`doa_map` simulates every point with one controller
(a :class:`qtoolkit.control.registry.ControllerChoice`: the quotient law in a stated angle
treatment with stated gains, or the Spong controller) on the design model and reports the
fraction that swings up under the criterion of
:class:`~qtoolkit.studies.batch.simulator.IntegrationSettings`. Every run is classified into the
five outcome classes (:mod:`qtoolkit.studies.batch.outcomes`).

Where failed runs end: the end states of failed runs that are at rest seed a root finder
(``scipy.optimize.root``) on the closed-loop vector field F(x) = f(x) + g(x) u(x), evaluated
with the toolkit's numpy implementations (:func:`qtoolkit.control.registry.closed_loop_field`),
independent of the batch kernel, and each root is classified by the eigenvalues of the
central-difference Jacobian of F (:data:`JACOBIAN_STEP`). In the unwrapped treatment the law is
not 2π-periodic in x1, x2 (ζ's continuous branch gains a constant per turn), so an end state
*is* its unwrapped value.

Every map carries its own step check (:func:`halving_check`): a sub-lattice of its cells (every
s-th cell along each axis, at most :data:`HALVING_CELLS`) is run again at h/2, and the share of
verdicts unchanged is the map's *agreement*; the coarse verdicts are the map's own, so nothing is
computed twice. A map whose verdicts change at more than :data:`CHAOTIC_CHANGE` of those cells has
no domain of attraction to report (its fraction depends on the integration); the same cells are
then run at h with x1(0) moved by :data:`SENSITIVITY_OFFSET`, which tells chaos (the perturbation
changes as many verdicts) from a step that is merely too coarse.

A fraction is a share of grid cells: each cell stands for 1/(n_a n_b) of the box, so maps on
different grids sample the basin's boundary differently, and a fraction is always given with its
grid.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from qtoolkit.control.registry import ControllerChoice, closed_loop_field, make_controller
from qtoolkit.core import notation
from qtoolkit.core.conventions import PAPER_HANGING, wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import central_difference_jacobian
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model.stability import CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE, classify_stability
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.outcomes import BatchOutcomes, classify_batch
from qtoolkit.studies.batch.simulator import STATUS_NOT_CONVERGED, BatchResult, IntegrationSettings, choice_problem
from qtoolkit.studies.batch.study import (
    DEFAULT_BUDGET, STUDIED_CONTROLLERS, Budget, Progress, WorkEstimate, announce, check_grid_size, check_range,
    default_settings, steps_per_run, study_runner,
)

__all__ = [
    "AT_REST_SPEED", "CHAOS_RATIO", "CHAOTIC_CHANGE", "ENDED_AT_TOLERANCE", "HALVING_CELLS", "JACOBIAN_STEP",
    "ROOT_RESIDUAL", "ROOT_STEP_TOLERANCE", "SAME_EQUILIBRIUM", "SEED_DECIMALS", "SENSITIVITY_OFFSET", "STATE_NAMES",
    "STATE_UNITS", "UPRIGHT_DISTANCE", "DoaMap", "DoaStudy", "HangingRun", "SpuriousEquilibrium", "StateSlice",
    "StepHalving", "doa_map", "doa_map_estimate", "find_spurious_equilibria", "halving_check", "halving_estimate",
    "halving_stride", "hanging_outcome", "ordinal", "run_doa_study", "step_halving_study",
]

STATE_NAMES: tuple[str, ...] = tuple(symbol.name for symbol in notation.STATE)
STATE_UNITS = ("rad", "rad", "rad/s", "rad/s")
#: Initial-state perturbation [rad] of the chaos diagnostic of :func:`step_halving_study`: far
#: below any integration error, so a verdict it changes is the closed loop's own sensitivity.
SENSITIVITY_OFFSET = 1e-9
#: The verdict changes are chaos, not integration error, when the perturbation changes at least
#: this fraction [-] of the number that halving the step changes.
CHAOS_RATIO = 0.5
#: A map whose verdicts change at more than this share [-] of its checked cells when the step is
#: halved has poor agreement: its fraction depends on the integration, not only on the closed
#: loop, and is not reported as a domain of attraction. Five times the studies' own step criterion
#: (:data:`qtoolkit.studies.batch.claims.STEP_HALVING_LIMIT`, 1 %), which reproducible maps meet
#: with room to spare; a chaotic map changes a large share (tens of percent) of its verdicts.
CHAOTIC_CHANGE = 0.05
#: Most cells of a map run again at h/2 (a sub-lattice, every s-th cell along each axis): 900
#: cells resolve a change of 0.11 %, a tenth of the step criterion, and cost at most two
#: 30 × 30 maps whatever the map's grid.
HALVING_CELLS = 900
#: A failed run "ends at rest" when its final |x3|, |x4| are below this [rad/s].
AT_REST_SPEED = 1e-2
#: End states at rest are rounded to this many decimals [rad] before seeding the root finder, so
#: that the many runs ending at one equilibrium seed it once.
SEED_DECIMALS = 3
#: ``xtol`` of scipy's ``hybr`` root finder (relative step [-]): near rounding, so that a root is
#: as accurate as F can be evaluated.
ROOT_STEP_TOLERANCE = 1e-13
#: A root counts as an equilibrium when ‖F(x*)‖₂ is below this [rad/s, rad/s²]: a converged root
#: leaves a residual near rounding, a root finder stopped short (no root nearby) far more.
ROOT_RESIDUAL = 1e-8
#: A root within this wrapped distance [rad, rad/s] of the origin is the upright itself.
UPRIGHT_DISTANCE = 1e-6
#: Roots closer than this (unwrapped, Euclidean) are one equilibrium [rad, rad/s].
SAME_EQUILIBRIUM = 1e-6
#: Where a failed run's end state is attributed to an equilibrium (Euclidean distance) [rad, rad/s]:
#: the runs end at rest below :data:`AT_REST_SPEED`, so within about that of their equilibrium.
ENDED_AT_TOLERANCE = 1e-2
#: Relative step of the central-difference Jacobian of F, h_j = JACOBIAN_STEP · max(1, |x_j|):
#: truncation O(h²) ≈ 1e-12 and rounding O(ε/h) ≈ 1e-10 keep the eigenvalues to about 1e-6
#: (:data:`qtoolkit.model.stability.CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE`).
JACOBIAN_STEP = 1e-6


@dataclass(frozen=True)
class StateSlice:
    """A two-dimensional box of initial states (paper convention), the other components fixed.

    Parameters
    ----------
    axes : (int, int)
        Indices of the varied components (0 … 3 for x1 … x4), distinct.
    ranges : ((low, high), (low, high))
        The box along each axis [rad or rad/s].
    sizes : (int, int)
        Grid points along each axis (cell centres).
    fixed : 4 floats
        Values of the other components (the entries at ``axes`` are ignored).
    """

    axes: tuple[int, int] = (0, 1)
    ranges: tuple[tuple[float, float], tuple[float, float]] = ((-math.pi, math.pi), (-math.pi, math.pi))
    sizes: tuple[int, int] = (100, 100)
    fixed: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        axes = tuple(int(axis) for axis in self.axes)
        if len(axes) != 2 or axes[0] == axes[1] or not all(0 <= axis < 4 for axis in axes):
            raise InputError(f"slice axes must be two distinct components of x1..x4, got {self.axes}")
        if len(self.ranges) != 2 or len(self.sizes) != 2:
            raise InputError("a slice needs two ranges and two sizes")
        ranges = tuple(check_range(f"range of {STATE_NAMES[axis]}", *bounds) for axis, bounds in zip(axes, self.ranges))
        sizes = tuple(check_grid_size(f"grid size along {STATE_NAMES[axis]}", size) for axis, size in zip(axes, self.sizes))
        fixed = tuple(float(value) for value in self.fixed)
        if len(fixed) != 4 or not all(math.isfinite(value) for value in fixed):
            raise InputError(f"the fixed state must be 4 finite numbers, got {self.fixed}")
        for name, value in (("axes", axes), ("ranges", ranges), ("sizes", sizes), ("fixed", fixed)):
            object.__setattr__(self, name, value)

    @classmethod
    def angles(cls, size: int, *, velocities=(0.0, 0.0)) -> "StateSlice":
        """(x1, x2) over (−π, π]² with the given velocities (default at rest), size × size."""
        return cls(sizes=(size, size), fixed=(0.0, 0.0, *velocities))

    def axis_values(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cell-centre values along each axis."""
        first, second = (low + (np.arange(size) + 0.5) * (high - low) / size
                         for (low, high), size in zip(self.ranges, self.sizes))
        return first, second

    def states(self) -> NDArray[np.float64]:
        """All grid states, shape (n_a · n_b, 4), the first axis varying slowest."""
        first, second = self.axis_values()
        grid_first, grid_second = np.meshgrid(first, second, indexing="ij")
        states = np.tile(np.asarray(self.fixed), (grid_first.size, 1))
        states[:, self.axes[0]] = grid_first.ravel()
        states[:, self.axes[1]] = grid_second.ravel()
        return states

    def label(self, index: int) -> str:
        """Axis label with units, e.g. ``x1 [rad]``."""
        return f"{STATE_NAMES[self.axes[index]]} [{STATE_UNITS[self.axes[index]]}]"

    def describe(self) -> str:
        """One line: the box, the grid and the fixed components."""
        parts = [f"{STATE_NAMES[axis]} ∈ [{low:.4g}, {high:.4g}] {STATE_UNITS[axis]} ({size} points)"
                 for axis, (low, high), size in zip(self.axes, self.ranges, self.sizes)]
        others = [f"{STATE_NAMES[i]} = {self.fixed[i]:g}" for i in range(4) if i not in self.axes]
        return ", ".join(parts) + "; " + ", ".join(others)


@dataclass(frozen=True)
class SpuriousEquilibrium:
    """A closed-loop equilibrium other than the upright, where failed runs ended.

    Attributes
    ----------
    state : (4,)
        Paper convention, unwrapped (the unwrapped law is not 2π-periodic).
    state_wrapped : (4,)
    residual : float
        ‖F(state)‖₂ after the root finder.
    torque : float
        The holding torque u(state) [N·m].
    eigenvalues : (4,) complex
        Of the central-difference Jacobian of F.
    classification : str
        One of :data:`qtoolkit.model.stability.STABILITY_CLASSES`.
    runs : int
        Failed runs that ended within :data:`ENDED_AT_TOLERANCE` of it.
    """

    state: NDArray[np.float64]
    state_wrapped: NDArray[np.float64]
    residual: float
    torque: float
    eigenvalues: NDArray[np.complex128]
    classification: str
    runs: int

    def as_dict(self) -> dict:
        """JSON-ready."""
        return {"state": [float(value) for value in self.state],
                "state_wrapped": [float(value) for value in self.state_wrapped], "residual": float(self.residual),
                "torque": float(self.torque),
                "eigenvalues": [[float(value.real), float(value.imag)] for value in self.eigenvalues],
                "classification": self.classification, "runs": int(self.runs)}


def find_spurious_equilibria(
    controller: ControllerChoice, params: AcrobotParams, end_states: NDArray[np.float64]
) -> tuple[list[SpuriousEquilibrium], NDArray[np.int64]]:
    """Equilibria of the closed loop seeded by end states, and which one each end state reached.

    The controller is designed on ``params``, which are also the plant. Returns the equilibria
    (sorted by how many runs ended there) and, per end state, the index of the equilibrium it
    lies within :data:`ENDED_AT_TOLERANCE` of (−1: none).
    """
    from scipy.optimize import root

    end_states = np.asarray(end_states, dtype=float).reshape(-1, 4)
    labels = np.full(len(end_states), -1, np.int64)
    if len(end_states) == 0:
        return [], labels
    law = make_controller(controller, params)
    field_function = closed_loop_field(law, params)
    periodic = controller.name == "spong" or controller.angles == "wrapped"
    compare = wrap_paper_angles if periodic else (lambda x: x)
    at_rest = np.all(np.abs(end_states[:, 2:]) < AT_REST_SPEED, axis=1)
    seeds = (np.unique(np.round(compare(end_states[at_rest]), SEED_DECIMALS), axis=0) if at_rest.any()
             else np.zeros((0, 4)))
    roots: list[NDArray[np.float64]] = []
    for seed in seeds:
        solution = root(field_function, seed, method="hybr", options={"xtol": ROOT_STEP_TOLERANCE})
        candidate = solution.x
        if not (np.all(np.isfinite(candidate)) and np.linalg.norm(field_function(candidate)) < ROOT_RESIDUAL):
            continue
        if np.linalg.norm(wrap_paper_angles(candidate)) < UPRIGHT_DISTANCE:
            continue  # the upright itself
        if any(np.linalg.norm(compare(candidate) - compare(other)) < SAME_EQUILIBRIUM for other in roots):
            continue
        roots.append(candidate)
    distances = np.array(
        [np.linalg.norm(compare(end_states) - compare(candidate), axis=1) for candidate in roots]
    ).reshape(len(roots), len(end_states))
    if len(roots):
        nearest = np.argmin(distances, axis=0)
        close = distances[nearest, np.arange(len(end_states))] < ENDED_AT_TOLERANCE
        labels = np.where(close, nearest, -1)
    counts = np.bincount(labels[labels >= 0], minlength=len(roots))
    order = np.argsort(-counts, kind="stable")
    renumber = np.full(len(roots) + 1, -1, np.int64)
    renumber[order] = np.arange(len(roots))
    labels = np.where(labels >= 0, renumber[labels], -1)
    equilibria = []
    for index in order:
        candidate = roots[index]
        jacobian = central_difference_jacobian(field_function, candidate, step=JACOBIAN_STEP, relative=True)
        eigenvalues = np.linalg.eigvals(jacobian)
        equilibria.append(SpuriousEquilibrium(
            state=candidate, state_wrapped=wrap_paper_angles(candidate),
            residual=float(np.linalg.norm(field_function(candidate))), torque=float(law.torque_paper(candidate)),
            eigenvalues=np.sort_complex(eigenvalues),
            classification=classify_stability(eigenvalues, tolerance=CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE),
            runs=int(counts[index]),
        ))
    return equilibria, labels


@dataclass(frozen=True)
class DoaMap:
    """A success map over a slice, with its failures explained.

    ``outcomes`` holds every run's class (:mod:`qtoolkit.studies.batch.outcomes`); ``ended_at[i]``
    is the index in ``equilibria`` of the spurious equilibrium run i ended at (−1: converged, or
    ended elsewhere); ``halving`` the map's step check (:func:`halving_check`; None when not run).
    ``wall_seconds`` is the simulation's wall time and ``where`` where it ran
    (:attr:`qtoolkit.studies.batch.distributed.Runner.where`).
    """

    controller: ControllerChoice
    slice: StateSlice
    params: AcrobotParams
    result: BatchResult
    equilibria: tuple[SpuriousEquilibrium, ...]
    ended_at: NDArray[np.int64]
    outcomes: BatchOutcomes
    halving: StepHalving | None = None
    wall_seconds: float = 0.0
    where: str = ""

    @property
    def success_grid(self) -> NDArray[np.bool_]:
        """Converged or not, shape (n_a, n_b)."""
        return self.result.converged.reshape(self.slice.sizes)

    @property
    def fraction(self) -> float:
        """Fraction of the box (grid cells) that swings up."""
        return self.result.success_fraction

    @property
    def criterion(self) -> str:
        return self.result.settings.criterion()

    @property
    def failed_runs(self) -> int:
        """Runs that did not converge, whatever the reason."""
        return self.result.size - self.result.counts()["converged"]

    @property
    def grid_text(self) -> str:
        """The grid the fraction comes from, e.g. '60×60 grid'."""
        return f"{self.slice.sizes[0]}×{self.slice.sizes[1]} grid"

    @property
    def domain_fraction(self) -> float | None:
        """The fraction as a domain of attraction: only when the step check found the verdicts
        reproducible (None: poor agreement at h/2, or not checked)."""
        return self.fraction if self.halving is not None and self.halving.reliable else None

    def outcome_grid(self) -> NDArray[np.int8]:
        """Each cell's class code (index into :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES`), shape (n_a, n_b)."""
        return self.outcomes.grid(self.slice.sizes)

    def arrays(self) -> dict[str, NDArray]:
        """npz content: the grid, the per-run outcomes, the equilibria."""
        first, second = self.slice.axis_values()
        arrays = {f"run_{name}": values for name, values in self.result.arrays().items()}
        arrays.update({f"run_{name}": values for name, values in self.outcomes.arrays().items()})
        arrays.update(axes=np.array(self.slice.axes), axis_values_a=first, axis_values_b=second,
                      fixed_state=np.array(self.slice.fixed), success=self.success_grid, outcome=self.outcome_grid(),
                      ended_at=self.ended_at,
                      equilibria_states=np.array([e.state for e in self.equilibria]).reshape(-1, 4),
                      equilibria_eigenvalues=np.array([e.eigenvalues for e in self.equilibria]).reshape(-1, 4),
                      fraction=np.array(self.fraction))
        return arrays

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {"controller": self.controller.long_label, "family": self.controller.family,
                "slice": self.slice.describe(), "grid": list(self.slice.sizes), "runs": self.result.size,
                "fraction": self.fraction, "domain_of_attraction": self.domain_fraction,
                "step_halving": None if self.halving is None else self.halving.as_dict(),
                "counts": self.result.counts(), "outcomes": self.outcomes.as_dict(), "criterion": self.criterion,
                "equilibria": [equilibrium.as_dict() for equilibrium in self.equilibria],
                "wall_seconds": self.wall_seconds, "state_steps": self.result.state_steps}


def doa_map_estimate(sizes: tuple[int, int], *, step: float, duration: float,
                     halving_cells: int = HALVING_CELLS) -> WorkEstimate:
    """The work and memory of a map of ``sizes`` cells and its step check on at most
    ``halving_cells`` of them (0: none) (:class:`~qtoolkit.studies.batch.study.WorkEstimate`), from
    the numbers alone (nothing is allocated: a refused request costs nothing)."""
    first, second = (int(size) for size in sizes)
    runs = float(first) * float(second)
    estimate = WorkEstimate(f"{first}×{second} runs over {duration:g} s at h = {step:g} s",
                            runs * steps_per_run(step, duration), runs)
    if halving_cells:
        check = halving_estimate((first, second), step=step, duration=duration, cells=halving_cells)
        estimate = WorkEstimate(f"{estimate.description} ({check.description})",
                                estimate.state_steps + check.state_steps, estimate.peak_runs)
    return estimate


def doa_map(
    *, controller: ControllerChoice, state_slice: StateSlice, params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None, runner: Runner | None = None, find_equilibria: bool = True,
    description: str = "", budget: Budget = DEFAULT_BUDGET, halving_cells: int = HALVING_CELLS,
) -> DoaMap:
    """Simulate every point of the slice with ``controller`` designed on and simulating ``params``,
    classify every run, and check the step on at most ``halving_cells`` cells (0: no check).

    The map's work and memory (:func:`doa_map_estimate`) are checked against ``budget`` before
    any state is made (one-line InputError past it).
    """
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    budget.check(doa_map_estimate(state_slice.sizes, step=settings.step, duration=settings.duration,
                                  halving_cells=halving_cells), "domain-of-attraction map")
    runner = runner or Runner()
    problem = choice_problem(controller, design=params, initial_states=state_slice.states(), settings=settings)
    started = time.perf_counter()
    result = runner.run(problem, description=description or f"DoA {controller.family}")
    wall = time.perf_counter() - started
    equilibria: list[SpuriousEquilibrium] = []
    ended_at = np.full(result.size, -1, np.int64)
    failed = result.status == STATUS_NOT_CONVERGED
    if find_equilibria and failed.any():
        equilibria, labels = find_spurious_equilibria(controller, params, result.final_states[failed])
        ended_at[failed] = labels
    item = DoaMap(controller=controller, slice=state_slice, params=params, result=result, equilibria=tuple(equilibria),
                  ended_at=ended_at, outcomes=classify_batch(problem, result), wall_seconds=wall, where=runner.where)
    if halving_cells:
        item = replace(item, halving=halving_check(item, cells=halving_cells, runner=runner))
    return item


@dataclass(frozen=True)
class StepHalving:
    """A map's verdicts at step h and h/2 on the same cells, and the chaos diagnostic.

    ``runs`` cells (every ``stride``-th cell of the map along each axis) were run again at h/2;
    ``changed`` counts those whose verdict differs. When more than :data:`CHAOTIC_CHANGE` change,
    the same cells are run at h with x1(0) moved by :data:`SENSITIVITY_OFFSET`
    (``changed_by_perturbation``; None when not needed): as many changes again is chaos, a finer
    step cannot remove them.
    """

    controller: ControllerChoice
    step: float
    runs: int
    changed: int
    fraction_coarse: float
    fraction_fine: float
    changed_by_perturbation: int | None = None
    stride: int = 1
    grid: tuple[int, int] = (0, 0)

    @property
    def changed_fraction(self) -> float:
        return self.changed / self.runs if self.runs else float("nan")

    @property
    def agreement(self) -> float:
        """Share of the checked cells whose verdict is unchanged at h/2."""
        return 1.0 - self.changed_fraction

    @property
    def reliable(self) -> bool:
        """At most :data:`CHAOTIC_CHANGE` of the verdicts change at h/2: the fraction is the closed loop's."""
        return self.runs > 0 and self.changed_fraction <= CHAOTIC_CHANGE

    @property
    def sensitive(self) -> bool:
        """The perturbation changes at least :data:`CHAOS_RATIO` of the verdicts halving changes."""
        return (self.changed > 0 and self.changed_by_perturbation is not None
                and self.changed_by_perturbation >= CHAOS_RATIO * self.changed)

    @property
    def chaotic(self) -> bool:
        """Poor agreement, and the perturbation confirms it is the closed loop's sensitivity."""
        return not self.reliable and self.sensitive

    @property
    def verdict(self) -> str:
        """``reproducible``, ``chaotic`` or ``step too coarse`` (poor agreement the perturbation does not explain)."""
        return "reproducible" if self.reliable else ("chaotic" if self.sensitive else "step too coarse")

    def sample_text(self) -> str:
        """Which cells were checked, e.g. '900 cells (every 2nd of the 60×60 grid along each axis)'."""
        if self.stride == 1:
            return f"all {self.runs} cells"
        return f"{self.runs} cells (every {ordinal(self.stride)} of the {self.grid[0]}×{self.grid[1]} grid along each axis)"

    def as_dict(self) -> dict:
        return {"controller": self.controller.long_label, "step": self.step, "half_step": self.step / 2,
                "runs": self.runs, "stride": self.stride, "grid": list(self.grid), "changed": self.changed,
                "changed_fraction": self.changed_fraction, "agreement": self.agreement,
                "fraction_at_step": self.fraction_coarse, "fraction_at_half_step": self.fraction_fine,
                "changed_by_initial_perturbation": self.changed_by_perturbation,
                "initial_perturbation_rad": SENSITIVITY_OFFSET, "poor_agreement_above": CHAOTIC_CHANGE,
                "verdict": self.verdict, "chaotic": self.chaotic}


def ordinal(number: int) -> str:
    """1st, 2nd, 3rd, 4th, …, 11th, 12th, 13th, 21st, …"""
    suffix = "th" if number % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(number % 10, "th")
    return f"{number}{suffix}"


def halving_stride(sizes: tuple[int, int], cells: int = HALVING_CELLS) -> int:
    """The smallest s such that every s-th cell along each axis is at most ``cells`` cells."""
    first, second = (int(size) for size in sizes)
    cells = check_grid_size("step-halving cells", cells)
    low, high = 1, max(first, second)  # the count is non-increasing in s, and 1 at s = max(sizes)
    while low < high:
        middle = (low + high) // 2
        if math.ceil(first / middle) * math.ceil(second / middle) <= cells:
            high = middle
        else:
            low = middle + 1
    return low


def _sub_lattice(sizes: tuple[int, int], stride: int) -> NDArray[np.int64]:
    """Flat indices (the slice's order: first axis slowest) of every ``stride``-th cell along each axis."""
    first, second = np.arange(0, sizes[0], stride), np.arange(0, sizes[1], stride)
    return (first[:, None] * sizes[1] + second[None, :]).ravel()


def halving_estimate(sizes: tuple[int, int], *, step: float, duration: float, cells: int = HALVING_CELLS) -> WorkEstimate:
    """The work of :func:`halving_check` at most: the checked cells at h/2 (twice the steps) and,
    when agreement is poor, once more at h."""
    stride = halving_stride(sizes, cells)
    runs = float(math.ceil(sizes[0] / stride)) * float(math.ceil(sizes[1] / stride))
    return WorkEstimate(f"{runs:.0f} of them again at h/2", 3 * runs * steps_per_run(step, duration), runs)


def halving_check(item: "DoaMap", *, cells: int = HALVING_CELLS, runner: Runner | None = None) -> StepHalving:
    """The map's agreement at h/2 on a sub-lattice of at most ``cells`` of its cells (the coarse
    verdicts are the map's own), and the perturbation test when the agreement is poor."""
    runner = runner or Runner()
    settings, sizes = item.result.settings, item.slice.sizes
    stride = halving_stride(sizes, cells)
    sample = _sub_lattice(sizes, stride)
    states = item.slice.states()[sample]
    coarse = item.result.converged[sample]

    def run(at: IntegrationSettings, initial, description: str) -> BatchResult:
        problem = choice_problem(item.controller, design=item.params, initial_states=initial, settings=at)
        return runner.run(problem, description=description)

    fine = run(replace(settings, step=settings.step / 2), states, f"h = {settings.step / 2:g} s").converged
    changed = int(np.sum(coarse != fine))
    perturbed = None
    if changed > CHAOTIC_CHANGE * len(sample):
        moved = states.copy()
        moved[:, 0] += SENSITIVITY_OFFSET
        perturbed = int(np.sum(coarse != run(settings, moved, f"x1(0) + {SENSITIVITY_OFFSET:g}").converged))
    return StepHalving(controller=item.controller, step=settings.step, runs=int(len(sample)), changed=changed,
                       fraction_coarse=float(np.mean(coarse)), fraction_fine=float(np.mean(fine)),
                       changed_by_perturbation=perturbed, stride=stride, grid=tuple(sizes))


def step_halving_study(
    *, controller: ControllerChoice, state_slice: StateSlice, params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None, runner: Runner | None = None,
) -> StepHalving:
    """How many verdicts of the map over ``state_slice`` change when the step of ``settings`` is
    halved, on every cell (same runs, same criterion), with the perturbation test when many do."""
    return doa_map(controller=controller, state_slice=state_slice, params=params, settings=settings, runner=runner,
                   find_equilibria=False, halving_cells=state_slice.sizes[0] * state_slice.sizes[1]).halving


@dataclass(frozen=True)
class HangingRun:
    """The run of a controller from the hanging equilibrium (π, 0, 0, 0).

    ``time_to_upright`` [s] is NaN when the run does not converge; ``outcome`` is its class in
    words (:meth:`qtoolkit.studies.batch.outcomes.BatchOutcomes.describe`) and ``outcome_class`` its name.
    """

    controller: ControllerChoice
    converged: bool
    time_to_upright: float
    outcome_class: str = ""
    outcome: str = ""

    def as_dict(self) -> dict:
        return {"controller": self.controller.long_label, "converged": self.converged,
                "time_to_upright": self.time_to_upright, "outcome_class": self.outcome_class,
                "outcome": self.outcome}


def hanging_outcome(controller: ControllerChoice, params: AcrobotParams, settings: IntegrationSettings,
                    runner: Runner | None = None) -> HangingRun:
    """The run from the hanging equilibrium (π, 0, 0, 0) exactly."""
    from qtoolkit.sim.outcomes import OUTCOME_CLASSES

    problem = choice_problem(controller, design=params, initial_states=PAPER_HANGING, settings=settings)
    result = (runner or Runner()).run(problem, description="hanging")
    outcomes = classify_batch(problem, result)
    return HangingRun(controller=controller, converged=bool(result.converged[0]),
                      time_to_upright=float(result.time_to_upright[0]),
                      outcome_class=OUTCOME_CLASSES[int(outcomes.codes[0])], outcome=outcomes.describe(0))


@dataclass(frozen=True)
class DoaStudy:
    """The domain-of-attraction study: a map per controller (each with its step check) and its run from hanging."""

    maps: tuple[DoaMap, ...]
    hanging: tuple[HangingRun, ...]
    settings: IntegrationSettings

    @property
    def halving(self) -> tuple[StepHalving, ...]:
        """The maps' step checks, in the maps' order."""
        return tuple(item.halving for item in self.maps if item.halving is not None)

    def as_dict(self) -> dict:
        """JSON-ready (the claims are judged separately: :func:`qtoolkit.studies.batch.claims.doa_claims`)."""
        return {"criterion": self.settings.criterion(), "maps": [item.as_dict() for item in self.maps],
                "step_halving": [h.as_dict() for h in self.halving], "hanging": [run.as_dict() for run in self.hanging]}


def run_doa_study(
    *, grid: int, halving_cells: int = HALVING_CELLS, params: AcrobotParams | None = None,
    controllers: tuple[ControllerChoice, ...] = STUDIED_CONTROLLERS, settings: IntegrationSettings | None = None,
    runner: Runner | None = None, progress: Progress = False,
) -> DoaStudy:
    """Maps over (x1, x2) at rest for each controller, each checked at h/2 on at most
    ``halving_cells`` of its cells, and the runs from hanging."""
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    maps, hanging = [], []
    with study_runner(runner, progress) as batch_runner:
        for controller in controllers:
            announce(progress, f"domain of attraction: {controller.long_label}, {grid}×{grid} runs and the step "
                               f"check at h/2 on at most {halving_cells} of them")
            maps.append(doa_map(controller=controller, state_slice=StateSlice.angles(grid), params=params,
                                settings=settings, runner=batch_runner, halving_cells=halving_cells))
            hanging.append(hanging_outcome(controller, params, settings, batch_runner))
    return DoaStudy(maps=tuple(maps), hanging=tuple(hanging), settings=settings)

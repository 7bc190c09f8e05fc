r"""Domain of attraction: success maps over slices of the state space, and where the failures end.

A :class:`StateSlice` varies two state components over a box (cell centres of an n_a × n_b
grid, so every point stands for an equal area) with the other two fixed — by default (x1, x2)
over (−π, π]² with zero velocities. :func:`doa_map` simulates every point with one controller
(:class:`ControllerChoice`: the quotient law in a stated angle treatment with stated gains, or
the Spong controller) on the design model and reports the fraction that swings up under the
criterion of :class:`~qtoolkit.studies.batch.simulator.IntegrationSettings`.

Where failed runs end: the end states of failed runs that are at rest seed a root finder
(``scipy.optimize.root``) on the closed-loop vector field F(x) = f(x) + g(x) u(x), evaluated
with the toolkit's numpy implementations (:class:`qtoolkit.model.dynamics.AcrobotModel` and
:class:`qtoolkit.method.backward.QuotientLaw` / :class:`qtoolkit.control.spong.SpongLaw`), independent of the
batch kernel. Each root is classified by the eigenvalues of the central-difference Jacobian of F
(step 1e-6, error O(step²)). In the unwrapped treatment the law is not 2π-periodic in x1, x2
(ζ's continuous branch gains a constant per turn), so an end state *is* its unwrapped value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.simulator import (
    STATUS_CONVERGED,
    STATUS_DIVERGED,
    STATUS_NON_FINITE,
    STATUS_NOT_CONVERGED,
    BatchResult,
    IntegrationSettings,
    make_problem,
    plant_parameter_row,
    quotient_controller_parameters,
    quotient_family,
    spong_controller_parameters,
)
from qtoolkit.core.verdicts import ClaimCheck
from qtoolkit.studies.batch.study import Progress, announce, bars_enabled, check_grid_size, check_range
from qtoolkit.core.conventions import PAPER_HANGING, wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams

STATE_NAMES = ("x1", "x2", "x3", "x4")
STATE_UNITS = ("rad", "rad", "rad/s", "rad/s")
#: The RK4 step [s] of every study, justified by :func:`step_halving_study`: on a 30 × 30 (x1, x2)
#: map at rest, halving 2 ms to 1 ms changed 0 of 900 verdicts of the quotient law in either
#: treatment (4 ms to 2 ms changed 0.22 %, with 5 runs diverging at 4 ms); the report and the
#: README repeat the check. Spong's 30-s verdicts change under *any* perturbation (chaos; see
#: :class:`StepHalving`), so no step can make them reproducible run by run.
DEFAULT_STEP = 2e-3
#: Initial-state perturbation [rad] of the chaos diagnostic of :func:`step_halving_study`.
SENSITIVITY_OFFSET = 1e-9
#: Horizon of every study [s]: the paper's Figs. 2 and 3 (:data:`qtoolkit.paper.section4.SIMULATION_DURATION`).
DEFAULT_DURATION = 30.0
PAPER_GAINS = (10.0, 1.0, 1.0, 1.0)
#: A failed run "ends at rest" when its final |x3|, |x4| are below this [rad/s].
AT_REST_SPEED = 1e-2
#: Roots closer than this (unwrapped, Euclidean) are one equilibrium.
SAME_EQUILIBRIUM = 1e-6
#: Where a failed run's end state is attributed to an equilibrium (Euclidean distance).
ENDED_AT_TOLERANCE = 1e-2
JACOBIAN_STEP = 1e-6


@dataclass(frozen=True)
class ControllerChoice:
    """Which controller a study runs.

    Parameters
    ----------
    name : {"quotient", "spong"}
    angles : {"unwrapped", "wrapped"} or None
        The quotient law's angle treatment (None for Spong).
    gains : 4 floats or None
        k1…k4 of the quotient law (None for Spong, which uses Drake's gains).
    """

    name: Literal["quotient", "spong"]
    angles: str | None = None
    gains: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.name == "quotient":
            quotient_family(self.angles or "")
            if self.gains is None:
                raise InputError("the quotient controller needs gains k1..k4")
            object.__setattr__(self, "gains", tuple(float(k) for k in self.gains))
        elif self.name == "spong":
            if self.angles is not None or self.gains is not None:
                raise InputError("the Spong controller takes neither an angle treatment nor quotient gains")
        else:
            raise InputError(f"unknown controller {self.name!r}; expected quotient or spong")

    @classmethod
    def quotient(cls, angles: str, gains=PAPER_GAINS) -> "ControllerChoice":
        return cls("quotient", angles=angles, gains=tuple(gains))

    @classmethod
    def spong(cls) -> "ControllerChoice":
        return cls("spong")

    @property
    def family(self) -> str:
        """The kernel family."""
        return "spong" if self.name == "spong" else quotient_family(self.angles)

    @property
    def label(self) -> str:
        """e.g. ``quotient (unwrapped, k = 10, 1, 1, 1)`` or ``Spong (Drake's gains)``."""
        if self.name == "spong":
            return "Spong (Drake's gains, LQR on the design model)"
        return f"quotient ({self.angles}, k = {', '.join(f'{k:g}' for k in self.gains)})"

    def controller_parameters(self, design: AcrobotParams) -> NDArray[np.float64]:
        """The kernel's controller row for design model ``design``."""
        if self.name == "spong":
            return spong_controller_parameters(design)
        return quotient_controller_parameters(design, self.gains)

    def numpy_field(self, design: AcrobotParams, plant: AcrobotParams):
        """F(x) = ẋ of the continuous closed loop, by the toolkit's numpy implementations."""
        from qtoolkit.model.dynamics import AcrobotModel

        model = AcrobotModel(plant)
        if self.name == "spong":
            from qtoolkit.control.spong import SpongControllerParameters, SpongLaw

            law = SpongLaw(design, SpongControllerParameters.drake_default())
            torque = law.torque_paper
        else:
            from qtoolkit.method.backward import QuotientLaw

            torque = QuotientLaw(design, self.gains, angles=self.angles).torque
        return lambda x: model.xdot(x, torque(x)), torque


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
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "ranges", ranges)
        object.__setattr__(self, "sizes", sizes)
        object.__setattr__(self, "fixed", fixed)

    @classmethod
    def angles(cls, size: int, *, velocities=(0.0, 0.0)) -> "StateSlice":
        """(x1, x2) over (−π, π]² with the given velocities (default at rest), size × size."""
        return cls(sizes=(size, size), fixed=(0.0, 0.0, *velocities))

    def axis_values(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cell-centre values along each axis."""
        values = []
        for (low, high), size in zip(self.ranges, self.sizes):
            values.append(low + (np.arange(size) + 0.5) * (high - low) / size)
        return values[0], values[1]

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
        axis = self.axes[index]
        return f"{STATE_NAMES[axis]} [{STATE_UNITS[axis]}]"

    def describe(self) -> str:
        """One line: the box, the grid and the fixed components."""
        parts = [
            f"{STATE_NAMES[axis]} ∈ [{low:.4g}, {high:.4g}] {STATE_UNITS[axis]} ({size} points)"
            for axis, (low, high), size in zip(self.axes, self.ranges, self.sizes)
        ]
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
        ``"asymptotically stable"``, ``"unstable (saddle)"``, ``"unstable"`` or ``"non-hyperbolic"``.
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
        return {
            "state": [float(value) for value in self.state],
            "state_wrapped": [float(value) for value in self.state_wrapped],
            "residual": float(self.residual),
            "torque": float(self.torque),
            "eigenvalues": [[float(value.real), float(value.imag)] for value in self.eigenvalues],
            "classification": self.classification,
            "runs": int(self.runs),
        }


def _jacobian(field_function, x: NDArray[np.float64]) -> NDArray[np.float64]:
    columns = []
    for index in range(4):
        offset = np.zeros(4)
        offset[index] = JACOBIAN_STEP * max(1.0, abs(x[index]))
        columns.append((field_function(x + offset) - field_function(x - offset)) / (2.0 * offset[index]))
    return np.column_stack(columns)


def classify_eigenvalues(eigenvalues: NDArray[np.complex128]) -> str:
    """Stability from the real parts, with a tolerance of 1e-6 relative to the largest modulus
    (the central-difference Jacobian is accurate to about that)."""
    tolerance = 1e-6 * max(1.0, float(np.max(np.abs(eigenvalues))))
    real = eigenvalues.real
    if np.all(real < -tolerance):
        return "asymptotically stable"
    if np.any(real > tolerance):
        return "unstable (saddle)" if np.any(real < -tolerance) else "unstable"
    return "non-hyperbolic"


def find_spurious_equilibria(
    controller: ControllerChoice, params: AcrobotParams, end_states: NDArray[np.float64]
) -> tuple[list[SpuriousEquilibrium], NDArray[np.int64]]:
    """Equilibria of the closed loop seeded by end states, and which one each end state reached.

    Returns the equilibria (sorted by how many runs ended there) and, per end state, the index of
    the equilibrium it lies within :data:`ENDED_AT_TOLERANCE` of (−1: none).
    """
    from scipy.optimize import root

    end_states = np.asarray(end_states, dtype=float).reshape(-1, 4)
    labels = np.full(len(end_states), -1, np.int64)
    if len(end_states) == 0:
        return [], labels
    field_function, torque = controller.numpy_field(params, params)
    periodic = controller.name == "spong" or controller.angles == "wrapped"
    compare = wrap_paper_angles if periodic else (lambda x: x)
    at_rest = np.all(np.abs(end_states[:, 2:]) < AT_REST_SPEED, axis=1)
    seeds = np.unique(np.round(compare(end_states[at_rest]), 3), axis=0) if at_rest.any() else np.zeros((0, 4))
    roots: list[NDArray[np.float64]] = []
    for seed in seeds:
        solution = root(field_function, seed, method="hybr", options={"xtol": 1e-13})
        candidate = solution.x
        if not (np.all(np.isfinite(candidate)) and np.linalg.norm(field_function(candidate)) < 1e-8):
            continue
        if np.linalg.norm(wrap_paper_angles(candidate)) < 1e-6:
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
        eigenvalues = np.linalg.eigvals(_jacobian(field_function, candidate))
        equilibria.append(
            SpuriousEquilibrium(
                state=candidate,
                state_wrapped=wrap_paper_angles(candidate),
                residual=float(np.linalg.norm(field_function(candidate))),
                torque=float(torque(candidate)),
                eigenvalues=np.sort_complex(eigenvalues),
                classification=classify_eigenvalues(eigenvalues),
                runs=int(counts[index]),
            )
        )
    return equilibria, labels


@dataclass(frozen=True)
class DoaMap:
    """A success map over a slice, with its failures explained.

    ``ended_at[i]`` is the index in ``equilibria`` of the spurious equilibrium run i ended at
    (−1: converged, or ended elsewhere).
    """

    controller: ControllerChoice
    slice: StateSlice
    params: AcrobotParams
    result: BatchResult
    equilibria: tuple[SpuriousEquilibrium, ...]
    ended_at: NDArray[np.int64]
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

    def category_grid(self) -> NDArray[np.int64]:
        """0 converged, 1 ended at a spurious equilibrium, 2 other failure, 3 diverged, 4 non-finite."""
        status = self.result.status
        categories = np.full(len(status), 2, np.int64)
        categories[status == STATUS_CONVERGED] = 0
        categories[(status == STATUS_NOT_CONVERGED) & (self.ended_at >= 0)] = 1
        categories[status == STATUS_DIVERGED] = 3
        categories[status == STATUS_NON_FINITE] = 4
        return categories.reshape(self.slice.sizes)

    def summary_rows(self) -> list[tuple[str, str]]:
        """(quantity, value) rows."""
        counts = self.result.counts()
        ended = int(np.sum(self.ended_at >= 0))
        return [
            ("controller", self.controller.label),
            ("slice", self.slice.describe()),
            ("runs", f"{self.result.size}"),
            ("fraction that swings up", f"{self.fraction:.4f}"),
            ("not converged / diverged / non-finite",
             f"{counts['not_converged']} / {counts['diverged']} / {counts['non_finite']}"),
            ("failed runs ending at a spurious equilibrium", f"{ended}"),
            ("spurious equilibria found", f"{len(self.equilibria)}"),
            ("criterion", self.criterion),
            ("wall time", f"{self.wall_seconds:.1f} s ({self.where})"),
        ]

    def arrays(self) -> dict[str, NDArray]:
        """npz content: the grid, the per-run outcomes, the equilibria."""
        first, second = self.slice.axis_values()
        arrays = {f"run_{name}": values for name, values in self.result.arrays().items()}
        arrays.update(
            axes=np.array(self.slice.axes),
            axis_values_a=first,
            axis_values_b=second,
            fixed_state=np.array(self.slice.fixed),
            success=self.success_grid,
            category=self.category_grid(),
            ended_at=self.ended_at,
            equilibria_states=np.array([e.state for e in self.equilibria]).reshape(-1, 4),
            equilibria_eigenvalues=np.array([e.eigenvalues for e in self.equilibria]).reshape(-1, 4),
            fraction=np.array(self.fraction),
        )
        return arrays

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "controller": self.controller.label,
            "family": self.controller.family,
            "slice": self.slice.describe(),
            "runs": self.result.size,
            "fraction": self.fraction,
            "counts": self.result.counts(),
            "criterion": self.criterion,
            "equilibria": [equilibrium.as_dict() for equilibrium in self.equilibria],
            "wall_seconds": self.wall_seconds,
            "state_steps": self.result.state_steps,
        }

    def figure(self):
        """The success map (and, when failures end at equilibria, where they end)."""
        from matplotlib.colors import ListedColormap
        from matplotlib.figure import Figure
        from matplotlib.patches import Patch

        colours = ("#2e7d32", "#ef6c00", "#9e9e9e", "#c62828", "#000000")
        names = ("swings up", "ends at a spurious equilibrium", "not upright at the end", "diverged", "non-finite")
        show_ends = len(self.equilibria) > 0
        figure = Figure(figsize=(10.0 if show_ends else 5.6, 4.6))
        axes = figure.subplots(1, 2 if show_ends else 1, squeeze=False)[0]
        (low_a, high_a), (low_b, high_b) = self.slice.ranges
        axes[0].imshow(
            self.category_grid().T, origin="lower", extent=(low_a, high_a, low_b, high_b), aspect="auto",
            cmap=ListedColormap(colours), vmin=-0.5, vmax=4.5, interpolation="nearest",
        )
        axes[0].set_xlabel(self.slice.label(0))
        axes[0].set_ylabel(self.slice.label(1))
        axes[0].set_title(f"{self.controller.label}\nswings up: {100 * self.fraction:.1f} % of the box", fontsize=9)
        present = sorted(set(np.unique(self.category_grid()).tolist()))
        axes[0].legend(handles=[Patch(color=colours[i], label=names[i]) for i in present], fontsize=7,
                       loc="upper right", framealpha=0.85)
        if show_ends:
            failed = self.ended_at >= 0
            ends = self.result.final_states[failed]
            axes[1].scatter(ends[:, 0], ends[:, 1], s=6, color="#ef6c00", alpha=0.4, label="end states of failed runs")
            for number, equilibrium in enumerate(self.equilibria, start=1):
                axes[1].plot(*equilibrium.state[:2], marker="x", color="black", markersize=8)
                axes[1].annotate(f"E{number} ({equilibrium.runs})", equilibrium.state[:2], textcoords="offset points",
                                 xytext=(6, 4), fontsize=7)
            axes[1].set_xlabel("x1 at the end [rad] (unwrapped)")
            axes[1].set_ylabel("x2 at the end [rad] (unwrapped)")
            axes[1].set_title("where the failed runs end (E: closed-loop equilibria, runs)", fontsize=9)
            axes[1].legend(fontsize=7, loc="best")
            axes[1].grid(True, linewidth=0.3)
        figure.tight_layout()
        return figure


def default_settings(*, step: float = DEFAULT_STEP, duration: float = DEFAULT_DURATION, **options) -> IntegrationSettings:
    """The studies' settings: continuous control, the metrics' ball and hold, early stops."""
    return IntegrationSettings(step=step, duration=duration, control="continuous", **options)


def doa_map(
    *,
    controller: ControllerChoice,
    state_slice: StateSlice,
    params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None,
    runner: Runner | None = None,
    find_equilibria: bool = True,
    description: str = "",
) -> DoaMap:
    """Simulate every point of the slice with ``controller`` designed on and simulating ``params``."""
    import time

    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    runner = runner or Runner()
    problem = make_problem(
        family=controller.family,
        initial_states=state_slice.states(),
        plant_parameters=plant_parameter_row(params),
        controller_parameters=controller.controller_parameters(params),
        settings=settings,
    )
    started = time.perf_counter()
    result = runner.run(problem, description=description or f"DoA {controller.family}")
    wall = time.perf_counter() - started
    equilibria: list[SpuriousEquilibrium] = []
    ended_at = np.full(result.size, -1, np.int64)
    failed = result.status == STATUS_NOT_CONVERGED
    if find_equilibria and failed.any():
        equilibria, labels = find_spurious_equilibria(controller, params, result.final_states[failed])
        ended_at[failed] = labels
    return DoaMap(
        controller=controller, slice=state_slice, params=params, result=result, equilibria=tuple(equilibria),
        ended_at=ended_at, wall_seconds=wall, where=runner.where,
    )


@dataclass(frozen=True)
class StepHalving:
    """Verdicts at step h and h/2 on the same runs, and the chaos diagnostic.

    ``changed`` counts runs whose verdict (converged or not) differs between h and h/2;
    ``changed_by_perturbation`` those whose verdict at h differs when x1(0) is moved by
    :data:`SENSITIVITY_OFFSET`. When the second is of the order of the first, the changes are the
    closed loop's sensitivity to its initial state (chaos), not the integration error, and a finer
    step cannot remove them.
    """

    controller: ControllerChoice
    step: float
    runs: int
    changed: int
    fraction_coarse: float
    fraction_fine: float
    changed_by_perturbation: int = 0

    @property
    def chaotic(self) -> bool:
        """Verdict changes under a 1e-9 rad perturbation are at least half those under halving."""
        return self.changed > 0 and self.changed_by_perturbation >= 0.5 * self.changed

    @property
    def changed_fraction(self) -> float:
        return self.changed / self.runs if self.runs else float("nan")

    def as_dict(self) -> dict:
        return {
            "controller": self.controller.label,
            "step": self.step,
            "half_step": self.step / 2,
            "runs": self.runs,
            "changed": self.changed,
            "changed_fraction": self.changed_fraction,
            "fraction_at_step": self.fraction_coarse,
            "fraction_at_half_step": self.fraction_fine,
            "changed_by_initial_perturbation": self.changed_by_perturbation,
            "initial_perturbation_rad": SENSITIVITY_OFFSET,
            "chaotic": self.chaotic,
        }


def step_halving_study(
    *,
    controller: ControllerChoice,
    state_slice: StateSlice,
    params: AcrobotParams | None = None,
    settings: IntegrationSettings | None = None,
    runner: Runner | None = None,
) -> StepHalving:
    """How many verdicts change when the step of ``settings`` is halved (same runs, same criterion),
    and when instead x1(0) moves by :data:`SENSITIVITY_OFFSET` at the same step."""
    from dataclasses import replace

    settings = settings or default_settings()
    coarse = doa_map(controller=controller, state_slice=state_slice, params=params, settings=settings,
                     runner=runner, find_equilibria=False, description=f"h = {settings.step:g} s")
    fine = doa_map(controller=controller, state_slice=state_slice, params=params,
                   settings=replace(settings, step=settings.step / 2), runner=runner, find_equilibria=False,
                   description=f"h = {settings.step / 2:g} s")
    perturbed = _perturbed_map(controller, state_slice, params or AcrobotParams.table1(), settings, runner or Runner())
    changed = int(np.sum(coarse.result.converged != fine.result.converged))
    return StepHalving(
        controller=controller, step=settings.step, runs=coarse.result.size, changed=changed,
        fraction_coarse=coarse.fraction, fraction_fine=fine.fraction,
        changed_by_perturbation=int(np.sum(coarse.result.converged != perturbed.converged)),
    )


def _perturbed_map(controller, state_slice, params, settings, runner) -> BatchResult:
    states = state_slice.states()
    states[:, 0] += SENSITIVITY_OFFSET
    problem = make_problem(family=controller.family, initial_states=states, plant_parameters=plant_parameter_row(params),
                           controller_parameters=controller.controller_parameters(params), settings=settings)
    return runner.run(problem, description="x1(0) + 1e-9")


def hanging_outcome(controller: ControllerChoice, params: AcrobotParams, settings: IntegrationSettings,
                    runner: Runner | None = None) -> BatchResult:
    """The run from the hanging equilibrium (π, 0, 0, 0) exactly."""
    problem = make_problem(
        family=controller.family, initial_states=PAPER_HANGING, plant_parameters=plant_parameter_row(params),
        controller_parameters=controller.controller_parameters(params), settings=settings,
    )
    return (runner or Runner()).run(problem, description="hanging")


@dataclass(frozen=True)
class DoaStudy:
    """The report's domain-of-attraction study: maps per controller, the step-halving check, claims."""

    maps: tuple[DoaMap, ...]
    halving: tuple[StepHalving, ...]
    hanging: tuple[tuple[str, bool, float], ...]  # (controller label, converged, time to upright)
    settings: IntegrationSettings
    claims: tuple[ClaimCheck, ...] = field(default=())

    def summary_rows(self, *, wall_time: bool = True) -> list[tuple[str, ...]]:
        """One row per map: controller, fraction, failures, spurious equilibria (and wall time)."""
        rows = []
        for item in self.maps:
            counts = item.result.counts()
            row = (
                item.controller.label, item.slice.describe(), f"{item.fraction:.4f}",
                f"{counts['not_converged'] + counts['diverged'] + counts['non_finite']}", f"{len(item.equilibria)}",
            )
            rows.append(row + ((f"{item.wall_seconds:.1f} s",) if wall_time else ()))
        return rows

    SUMMARY_HEADER = ("controller", "slice", "fraction that swings up", "failed runs", "spurious equilibria",
                      "wall time")

    def equilibrium_rows(self) -> list[tuple[str, ...]]:
        """One row per spurious equilibrium of every map."""
        rows = []
        for item in self.maps:
            for number, equilibrium in enumerate(item.equilibria, start=1):
                eigen = ", ".join(f"{value.real:.3g}{value.imag:+.3g}j" for value in equilibrium.eigenvalues)
                rows.append((
                    item.controller.label, f"E{number}", ", ".join(f"{value:.5f}" for value in equilibrium.state),
                    ", ".join(f"{value:.4f}" for value in equilibrium.state_wrapped[:2]), f"{equilibrium.torque:.4g}",
                    equilibrium.classification, eigen, f"{equilibrium.runs}",
                ))
        return rows

    EQUILIBRIUM_HEADER = ("controller", "equilibrium", "x* (unwrapped)", "(x1, x2) wrapped", "u* [N·m]",
                          "classification", "eigenvalues", "runs ending there")

    def halving_rows(self) -> list[tuple[str, ...]]:
        return [
            (h.controller.label, f"{h.step:g} → {h.step / 2:g} s", f"{h.runs}", f"{h.changed}",
             f"{100 * h.changed_fraction:.2f} %", f"{h.fraction_coarse:.4f} / {h.fraction_fine:.4f}",
             f"{h.changed_by_perturbation}", "yes" if h.chaotic else "no")
            for h in self.halving
        ]

    HALVING_HEADER = ("controller", "step", "runs", "verdicts changed", "changed fraction", "fraction at h / h/2",
                      "changed by x1(0) + 1e-9", "chaotic")

    def figures(self) -> dict[str, object]:
        return {item.controller.family: item.figure() for item in self.maps}

    def as_dict(self) -> dict:
        return {
            "criterion": self.settings.criterion(),
            "maps": [item.as_dict() for item in self.maps],
            "step_halving": [h.as_dict() for h in self.halving],
            "hanging": [{"controller": label, "converged": converged, "time_to_upright": time}
                        for label, converged, time in self.hanging],
            "claims": [claim.as_dict() for claim in self.claims],
        }


def doa_claims(maps: tuple[DoaMap, ...], hanging, halving) -> tuple[ClaimCheck, ...]:
    """Verdicts on the paper's domain-of-attraction statements, from the computed maps."""
    claims = []
    quotient = [(item, next(h for h in hanging if h[0] == item.controller.label))
                for item in maps if item.controller.name == "quotient"]
    if quotient:
        swung = [label for (item, (label, converged, _)) in quotient if converged]
        treatments = "; ".join(
            f"{item.controller.angles}: the hanging state "
            + (f"swings up (time to upright {time:.2f} s)" if converged else "does not swing up")
            for item, (_, converged, time) in quotient
        )
        verdict = "holds" if len(swung) == len(quotient) else ("holds with qualification" if swung else "fails")
        claims.append(ClaimCheck(
            id="doa_includes_hanging",
            statement="the domain of attraction can be enlarged to include the lower equilibrium point, "
                      "allowing swing-up (abstract, Sec. V), for k = (10, 1, 1, 1)",
            verdict=verdict, reason=treatments,
        ))
        fractions = "; ".join(
            f"{item.controller.angles}: {100 * item.fraction:.1f} % of {item.slice.describe()}"
            + (f", {len(item.equilibria)} spurious equilibria attract "
               f"{int(np.sum(item.ended_at >= 0))} runs" if item.equilibria else "")
            for item, _ in quotient
        )
        unwrapped = [item for item, _ in quotient if item.controller.angles == "unwrapped"]
        spurious = sum(len(item.equilibria) for item in unwrapped)
        claims.append(ClaimCheck(
            id="doa_swing_up_without_switching",
            statement="a single controller achieves both swing-up and balancing (Sec. V) — from the resting "
                      "states of the (x1, x2) box",
            verdict="holds with qualification" if any(item.fraction > 0 for item, _ in quotient) else "fails",
            reason=fractions + (f"; the unwrapped law has {spurious} stable closed-loop equilibria other than "
                                "the upright, which the paper does not mention" if spurious else ""),
        ))
    if halving:
        regular = [h for h in halving if not h.chaotic]
        chaotic = [h for h in halving if h.chaotic]
        worst = max(regular, key=lambda h: h.changed_fraction) if regular else None
        parts = []
        if worst is not None:
            parts.append(f"largest change among reproducible controllers {100 * worst.changed_fraction:.2f} % "
                         f"({worst.changed} of {worst.runs} runs, {worst.controller.label}, "
                         f"h = {worst.step:g} → {worst.step / 2:g} s)")
        for h in chaotic:
            parts.append(f"{h.controller.label}: {100 * h.changed_fraction:.1f} % change on halving and "
                         f"{h.changed_by_perturbation} of {h.runs} on moving x1(0) by {SENSITIVITY_OFFSET:g} rad "
                         f"at the same step — chaotic, no step makes its single-run verdicts reproducible; its "
                         f"fraction moves {100 * h.fraction_coarse:.1f} → {100 * h.fraction_fine:.1f} %")
        ok = worst is None or worst.changed_fraction < 0.01
        verdict = ("holds with qualification" if chaotic else "holds") if ok else "fails"
        claims.append(ClaimCheck(
            id="doa_step_justified",
            statement="the fixed RK4 step is fine enough (toolkit check: halving it changes < 1 % of verdicts)",
            verdict=verdict, reason="; ".join(parts),
        ))
    return tuple(claims)


def run_doa_study(
    *,
    grid: int,
    halving_grid: int,
    params: AcrobotParams | None = None,
    controllers: tuple[ControllerChoice, ...] | None = None,
    settings: IntegrationSettings | None = None,
    runner: Runner | None = None,
    progress: Progress = False,
) -> DoaStudy:
    """Maps over (x1, x2) at rest for each controller, the hanging runs and the step-halving check."""
    params = params or AcrobotParams.table1()
    settings = settings or default_settings()
    controllers = controllers or (
        ControllerChoice.quotient("unwrapped"), ControllerChoice.quotient("wrapped"), ControllerChoice.spong()
    )
    own_runner = runner is None
    runner = runner or Runner(progress=bars_enabled(progress))
    try:
        maps, hanging, halving = [], [], []
        for controller in controllers:
            announce(progress, f"domain of attraction: {controller.label}, {grid}×{grid} runs")
            maps.append(doa_map(controller=controller, state_slice=StateSlice.angles(grid), params=params,
                                settings=settings, runner=runner))
            run = hanging_outcome(controller, params, settings, runner)
            hanging.append((controller.label, bool(run.converged[0]), float(run.time_to_upright[0])))
        for controller in controllers:
            announce(progress, f"step halving: {controller.label}, {halving_grid}×{halving_grid} runs at two steps")
            halving.append(step_halving_study(controller=controller, state_slice=StateSlice.angles(halving_grid),
                                              params=params, settings=settings, runner=runner))
    finally:
        if own_runner:
            runner.close()
    maps, hanging, halving = tuple(maps), tuple(hanging), tuple(halving)
    return DoaStudy(maps=maps, halving=halving, hanging=hanging, settings=settings,
                    claims=doa_claims(maps, hanging, halving))


def run_doa_for_report(*, quick: bool, seed: int, progress: Progress) -> tuple[DoaStudy, dict[str, object]]:
    """The study at the report's size (``quick``: 12×12 maps, 8×8 halving; full: 60×60, 30×30).

    The study has no randomness; ``seed`` is accepted for the common hook signature.
    """
    del seed
    study = run_doa_study(grid=12 if quick else 60, halving_grid=8 if quick else 30, progress=progress)
    return study, study.figures()

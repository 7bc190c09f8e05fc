r"""Many closed-loop runs at once: :class:`BatchProblem` in, :class:`BatchResult` out.

A problem holds every per-run input as an array with one row per run — initial state (paper
convention, angles unwrapped), plant parameters (:data:`~qtoolkit.studies.batch.codegen.PLANT_PARAMETER_NAMES`),
controller parameters (gains and design constants of one controller *family*), torque limit,
measurement and torque noise levels, control delay — plus one :class:`IntegrationSettings`. So
gains, plant perturbations and initial states are all batch dimensions alike: build the rows
with :func:`make_problem`, which broadcasts.

Integration is classical RK4 with a fixed step (the step is justified by the verdict-change
check every map makes, :func:`qtoolkit.studies.batch.doa.halving_check`). Control is explicit:

``continuous``
    u = sat(law(x)) at every RK4 stage — the closed loop a Drake diagram with a feedthrough
    controller integrates; no noise, no delay.
``zero_order_hold``
    the law runs once per step on the *measured* state (x plus Gaussian noise), its command is
    delayed by a whole number of steps, Gaussian torque noise is added, the sum is saturated, and
    that torque is held over the step — a digital controller at the integration rate.

Success criterion: that of :func:`qtoolkit.sim.metrics.summarize_run`, in words with its numbers
in :meth:`IntegrationSettings.criterion`. A run that falls below ``settle_ball`` stops early, taken to
stay inside the ball until the horizon (checked against full-length runs in ``tests/test_batch_sim.py``).

Noise is reproducible per run whatever the chunking: each run's generator key comes from
``numpy.random.SeedSequence([seed, run_index])`` and every draw from (key, step, channel).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, fields, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.processes import available_cores
from qtoolkit.sim.metrics import UPRIGHT_BALL, UPRIGHT_HOLD
from qtoolkit.studies.batch.codegen import (
    PLANT_PARAMETER_NAMES, ExpressionKernel, check_family, controller_parameter_names, expression_kernel, kernel_module,
    load_module_file, plant_parameter_names, register_expression_kernel,
)
from qtoolkit.studies.batch.inlining import memoised_inlining

__all__ = [
    "CONTROL_MODES", "DIVERGENCE_BOUND", "SETTLE_BALL", "STATUS_CONVERGED", "STATUS_DIVERGED", "STATUS_NAMES",
    "STATUS_NON_FINITE", "STATUS_NOT_CONVERGED", "TASK_RUNS", "WHOLE_STEPS_TOLERANCE", "BatchProblem",
    "BatchResult", "ControlMode", "IntegrationSettings", "available_cores", "choice_problem",
    "closed_loop_rates", "compile_module_file", "controller_parameter_row", "make_problem", "noise_keys",
    "plant_parameter_row", "quotient_controller_parameters", "simulate", "spong_controller_parameters"
]

ControlMode = Literal["continuous", "zero_order_hold"]
CONTROL_MODES: tuple[ControlMode, ...] = ("continuous", "zero_order_hold")
#: Kernel status codes, by index.
STATUS_NAMES: tuple[str, ...] = ("not_converged", "converged", "diverged", "non_finite")
STATUS_NOT_CONVERGED, STATUS_CONVERGED, STATUS_DIVERGED, STATUS_NON_FINITE = range(4)

#: Wrapped norm [rad, rad/s] below which a run stops early as converged: a hundredth of the
#: ball, deep in the upright's exponential basin (its eigenvalues are near −1), from where the
#: run stays inside the ball until the horizon.
SETTLE_BALL = 1e-3
#: max |x_i| [rad, rad/s] beyond which a run stops as diverged: far outside any swing-up, and
#: well inside the range where the kernel's polynomial sin and cos are accurate (|x| < 1.3e7).
DIVERGENCE_BOUND = 1e4
#: Relative tolerance [-] on "a whole number of steps" (T/h, a delay/h): decimal steps such as
#: 2e-3 s are not binary fractions, so T/h is an integer only up to rounding.
WHOLE_STEPS_TOLERANCE = 1e-9


@dataclass(frozen=True)
class IntegrationSettings:
    """How every run of a problem is integrated and judged.

    Parameters
    ----------
    step : float
        RK4 step h [s] (also the control period under ``zero_order_hold``).
    duration : float
        Horizon T [s]; T/h must be a whole number.
    control : {"continuous", "zero_order_hold"}
        See the module docstring.
    ball : float
        Radius of the upright ball, Euclidean norm of the wrapped state [rad, rad/s]; by default
        :data:`qtoolkit.sim.metrics.UPRIGHT_BALL`, so that a batch verdict is a single simulation's.
    hold : float
        How long a run must end inside the ball [s]; by default :data:`qtoolkit.sim.metrics.UPRIGHT_HOLD`.
    settle_ball : float
        Early stop as converged below this wrapped norm (0 disables early convergence stops).
    divergence_bound : float
        Early stop as diverged when max |x_i| exceeds it.
    seed : int
        Seed of the noise streams (ignored when no run has noise).
    """

    step: float
    duration: float
    control: ControlMode = "continuous"
    ball: float = UPRIGHT_BALL
    hold: float = UPRIGHT_HOLD
    settle_ball: float = SETTLE_BALL
    divergence_bound: float = DIVERGENCE_BOUND
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("step", "duration", "ball", "divergence_bound", "hold", "settle_ball"):
            value, zero_allowed = getattr(self, name), name in ("hold", "settle_ball")
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and (value >= 0 if zero_allowed else value > 0)):
                kind = "non-negative" if zero_allowed else "positive"
                raise InputError(f"{name} must be a {kind} finite number, got {value!r}")
        if self.settle_ball >= self.ball:
            raise InputError(f"settle_ball ({self.settle_ball:g}) must be smaller than ball ({self.ball:g})")
        if self.control not in CONTROL_MODES:
            raise InputError(f"unknown control mode {self.control!r}; expected one of {', '.join(CONTROL_MODES)}")
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise InputError(f"seed must be a non-negative integer, got {self.seed!r}")
        steps = self.duration / self.step
        if not math.isfinite(steps):  # 1e300 s in steps of 1e-300 s: no integer to round to
            raise InputError(f"duration {self.duration:g} s in steps of {self.step:g} s is beyond any number of steps")
        if abs(steps - round(steps)) > WHOLE_STEPS_TOLERANCE * max(1.0, steps) or round(steps) < 1:
            raise InputError(f"duration {self.duration:g} s is not a whole number of steps of {self.step:g} s")
        if self.hold > self.duration:
            raise InputError(f"hold ({self.hold:g} s) is longer than the duration ({self.duration:g} s)")

    @property
    def step_count(self) -> int:
        """Number of RK4 steps of a full-length run."""
        return int(round(self.duration / self.step))

    @property
    def hold_steps(self) -> int:
        """Steps a run must end inside the ball: ⌈hold/h⌉."""
        return int(math.ceil(self.hold / self.step - WHOLE_STEPS_TOLERANCE))

    def criterion(self) -> str:
        """The success criterion in words, with its numbers."""
        text = (
            f"converged: with x1, x2 taken modulo 2π (wrapped to (−π, π]), ‖x‖₂ ≤ {self.ball:g} for the "
            f"last {self.hold:g} s of {self.duration:g} s (RK4, h = {self.step:g} s, "
            f"{self.control.replace('_', '-')} control)"
        )
        if self.settle_ball > 0:
            text += f"; runs below ‖x‖₂ = {self.settle_ball:g} stop early as converged"
        return text + f"; non-finite states and max |x_i| > {self.divergence_bound:g} are failures"


def _as_rows(values: ArrayLike, width: int | None, name: str) -> NDArray[np.float64]:
    array = np.asarray(values, dtype=float)
    if width is None:
        if array.ndim > 1:
            raise InputError(f"{name} must be a number or a 1-D array, got shape {array.shape}")
        return np.atleast_1d(array)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width:
        raise InputError(f"{name} must have {width} columns, got shape {np.shape(values)}")
    return array


@dataclass(frozen=True)
class BatchProblem:
    """Every input of n runs (one row each) and how to integrate them. Build with :func:`make_problem`.

    Attributes
    ----------
    family : str
        Controller family (:data:`qtoolkit.studies.batch.codegen.KERNEL_FAMILIES`).
    initial_states : (n, 4)
        Paper convention, unwrapped.
    plant_parameters : (n, P)
        :func:`~qtoolkit.studies.batch.codegen.plant_parameter_names` of the family (the ten
        :data:`~qtoolkit.studies.batch.codegen.PLANT_PARAMETER_NAMES` for the named families).
    controller_parameters : (n, P)
        :func:`~qtoolkit.studies.batch.codegen.controller_parameter_names` of the family.
    torque_limits : (n,)
        |u| bound [N·m] (inf: none).
    measurement_std : (n, 4)
        Standard deviation of the measurement noise on x1…x4 [rad, rad/s].
    torque_std : (n,)
        Standard deviation of the torque noise [N·m].
    delay_steps : (n,)
        Control delay in steps.
    run_indices : (n,)
        Each run's index in the whole study (its noise stream; chunk-independent).
    settings : IntegrationSettings
    expression_kernel : ExpressionKernel or None
        The definition of an expression family, carried so that a Dask worker in another process
        can register and compile it.
    """

    family: str
    initial_states: NDArray[np.float64]
    plant_parameters: NDArray[np.float64]
    controller_parameters: NDArray[np.float64]
    torque_limits: NDArray[np.float64]
    measurement_std: NDArray[np.float64]
    torque_std: NDArray[np.float64]
    delay_steps: NDArray[np.int64]
    run_indices: NDArray[np.int64]
    settings: IntegrationSettings
    expression_kernel: ExpressionKernel | None = None

    @property
    def size(self) -> int:
        return int(self.initial_states.shape[0])

    def subset(self, start: int, stop: int) -> "BatchProblem":
        """Runs start … stop − 1 (their run indices kept, so their noise streams are unchanged)."""
        return replace(self, **{name: getattr(self, name)[start:stop] for name in _per_run_fields(self)})

    def select(self, indices: ArrayLike, *, settings: IntegrationSettings | None = None) -> "BatchProblem":
        """The runs at ``indices`` (their run indices kept, so their noise streams are unchanged), with
        ``settings`` instead of the problem's when given (a longer horizon: the same runs continued)."""
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        chosen = replace(self, **{name: np.ascontiguousarray(getattr(self, name)[indices])
                                  for name in _per_run_fields(self)})
        return chosen if settings is None else replace(chosen, settings=settings)

    @property
    def has_noise(self) -> bool:
        return bool(np.any(self.measurement_std > 0) or np.any(self.torque_std > 0))


def _per_run_fields(instance) -> list[str]:
    """The per-run array fields of a :class:`BatchProblem` or :class:`BatchResult`, in order."""
    return [item.name for item in fields(instance) if item.name not in ("family", "settings", "expression_kernel")]


def plant_parameter_row(params: AcrobotParams) -> NDArray[np.float64]:
    """The kernel's plant-parameter row of ``params`` (:data:`PLANT_PARAMETER_NAMES` order)."""
    if not isinstance(params, AcrobotParams):
        raise InputError(f"plant parameters must be AcrobotParams, got {type(params).__name__}")
    return np.array([getattr(params, name) for name in PLANT_PARAMETER_NAMES])


def quotient_controller_parameters(design: AcrobotParams, gains: ArrayLike) -> NDArray[np.float64]:
    """Rows (k1…k4, c1…c5, g) for gain sets ``gains`` of shape (4,) or (m, 4), design ``design``.

    Raises InputError for non-positive gains or a design for which the law is undefined.
    """
    from qtoolkit.method.backward import check_gains, law_singularities

    problems = law_singularities(design)
    if problems:
        raise InputError("the quotient law is undefined for these parameters: " + "; ".join(problems))
    gains = _as_rows(gains, 4, "gains")
    for row in gains:
        check_gains(row)
    constants = np.array([*design.lumped_constants(), design.g])
    return np.hstack([gains, np.broadcast_to(constants, (len(gains), 6))])


def spong_controller_parameters(design: AcrobotParams, controller_parameters=None) -> NDArray[np.float64]:
    """The Spong row: gains, threshold, bound, LQR K and S (Drake's, via :func:`qtoolkit.control.spong.balancing_lqr`), design.

    ``controller_parameters`` defaults to Drake's (:meth:`qtoolkit.control.spong.SpongControllerParameters.drake_default`).
    """
    from qtoolkit.control.spong import SpongControllerParameters, balancing_lqr

    if controller_parameters is None:
        controller_parameters = SpongControllerParameters.drake_default()
    lqr, chosen = balancing_lqr(design, controller_parameters), controller_parameters
    row = np.concatenate([[chosen.k_e, chosen.k_p, chosen.k_d, chosen.balancing_threshold, chosen.torque_bound],
                          np.asarray(lqr.K, dtype=float).reshape(4), np.asarray(lqr.S, dtype=float).reshape(16),
                          plant_parameter_row(design)])
    return row[None, :]


def controller_parameter_row(choice: ControllerChoice, design: AcrobotParams) -> NDArray[np.float64]:
    """The kernel's controller-parameter row of ``choice`` designed on ``design`` (for its
    :attr:`~qtoolkit.control.registry.ControllerChoice.family`)."""
    if choice.name == "spong":
        return spong_controller_parameters(design, choice.spong_parameters)
    if choice.name == "quotient":
        return quotient_controller_parameters(design, choice.gains)
    raise InputError(f"the {choice.name} controller has no batch kernel")


def make_problem(
    *, family: str, initial_states: ArrayLike, plant_parameters: ArrayLike, controller_parameters: ArrayLike,
    settings: IntegrationSettings, torque_limits: ArrayLike = np.inf, measurement_std: ArrayLike = 0.0,
    torque_std: ArrayLike = 0.0, delays: ArrayLike = 0.0, run_indices: ArrayLike | None = None,
) -> BatchProblem:
    """Broadcast per-run inputs to n rows and validate them.

    Every argument is either one row (shared by all runs) or n rows. ``measurement_std`` is a
    number (all four components), two numbers (positions, velocities) or four, per run or shared.
    ``delays`` are in seconds and must be whole multiples of the step. ``run_indices`` default
    to 0 … n − 1.
    """
    check_family(family)
    if not isinstance(settings, IntegrationSettings):
        raise InputError("settings must be IntegrationSettings")
    states = _as_rows(initial_states, 4, "initial states")
    plants = _as_rows(plant_parameters, len(plant_parameter_names(family)), "plant parameters")
    controllers = _as_rows(controller_parameters, len(controller_parameter_names(family)), "controller parameters")
    limits = _as_rows(torque_limits, None, "torque limits")
    torque_noise = _as_rows(torque_std, None, "torque noise")
    delay_seconds = _as_rows(delays, None, "delays")
    noise = np.asarray(measurement_std, dtype=float)
    if noise.ndim == 0:
        noise = np.full((1, 4), float(noise))
    elif noise.shape[-1] == 2:
        noise = np.repeat(noise.reshape(-1, 2), 2, axis=1)
    noise = _as_rows(noise, 4, "measurement noise")
    lengths = {len(array) for array in (states, plants, controllers, limits, torque_noise, delay_seconds, noise)}
    lengths.discard(1)
    if len(lengths) > 1:
        raise InputError(f"per-run inputs have inconsistent numbers of rows: {sorted(lengths)}")
    count = lengths.pop() if lengths else 1
    states, plants, controllers, noise, limits, torque_noise, delay_seconds = (
        np.ascontiguousarray(np.broadcast_to(array, (count, *array.shape[1:])))
        for array in (states, plants, controllers, noise, limits, torque_noise, delay_seconds))
    if not np.all(np.isfinite(states)):
        raise InputError("initial states must be finite")
    if not np.all(np.isfinite(plants)) or not np.all(np.isfinite(controllers)):
        raise InputError("plant and controller parameters must be finite")
    if np.any(np.isnan(limits)) or np.any(limits <= 0):
        raise InputError("torque limits must be positive (inf for none)")
    if not (np.all(np.isfinite(noise)) and np.all(noise >= 0) and np.all(np.isfinite(torque_noise))
            and np.all(torque_noise >= 0)):
        raise InputError("noise levels must be finite and non-negative")
    if not np.all(np.isfinite(delay_seconds)) or np.any(delay_seconds < 0):
        raise InputError("control delays must be finite and non-negative")
    delay_steps = np.round(delay_seconds / settings.step)
    tolerance = WHOLE_STEPS_TOLERANCE * max(1.0, float(np.max(delay_seconds)))
    if np.any(np.abs(delay_steps * settings.step - delay_seconds) > tolerance):
        raise InputError(f"control delays must be whole multiples of the step {settings.step:g} s")
    if settings.control == "continuous" and (np.any(noise > 0) or np.any(torque_noise > 0) or np.any(delay_steps > 0)):
        raise InputError("noise and delay need zero_order_hold control (continuous control has no sampling)")
    if run_indices is None:
        indices = np.arange(count, dtype=np.int64)
    else:
        indices = np.asarray(run_indices, dtype=np.int64).reshape(-1)
        if len(indices) != count or np.any(indices < 0):
            raise InputError(f"run_indices must be {count} non-negative integers")
    return BatchProblem(family=family, initial_states=states, plant_parameters=plants, controller_parameters=controllers,
                        torque_limits=limits, measurement_std=noise, torque_std=torque_noise,
                        delay_steps=delay_steps.astype(np.int64), run_indices=indices, settings=settings,
                        expression_kernel=expression_kernel(family))


def choice_problem(choice: ControllerChoice, *, design: AcrobotParams, initial_states: ArrayLike,
                   settings: IntegrationSettings, plant_parameters: ArrayLike | None = None, **options) -> BatchProblem:
    """:func:`make_problem` for a controller choice designed on ``design``.

    The plant is ``design`` itself unless ``plant_parameters`` (rows) are given; a torque limit
    of the choice is every run's limit (then ``torque_limits`` may not be given too). Other
    keywords go to :func:`make_problem`.
    """
    if choice.torque_limit is not None:
        if "torque_limits" in options:
            raise InputError("give the torque limit either in the controller choice or per run, not both")
        options["torque_limits"] = choice.torque_limit
    return make_problem(family=choice.family, initial_states=initial_states,
                        plant_parameters=plant_parameter_row(design) if plant_parameters is None else plant_parameters,
                        controller_parameters=controller_parameter_row(choice, design), settings=settings, **options)


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of n runs, in the problem's order.

    Attributes
    ----------
    status : (n,) int8
        Index into :data:`STATUS_NAMES`.
    final_states : (n, 4)
        Last state, paper convention, unwrapped.
    steps_taken : (n,)
        RK4 steps integrated (fewer than ``settings.step_count`` after an early stop).
    entry_steps : (n,)
        Step from which the run stays inside the ball (−1: not inside at its end).
    peak_torque, peak_x3, peak_x4 : (n,)
        max |u| over the step starts [N·m]; max |x3|, |x4| over the steps [rad/s].
    torque_squared_integral : (n,)
        Σ u(t_k)² h [N²·m²·s] (left Riemann sum over the steps taken).

    ``run_indices``, ``family`` and ``settings`` are the problem's.
    """

    status: NDArray[np.int8]
    final_states: NDArray[np.float64]
    steps_taken: NDArray[np.int64]
    entry_steps: NDArray[np.int64]
    peak_torque: NDArray[np.float64]
    peak_x3: NDArray[np.float64]
    peak_x4: NDArray[np.float64]
    torque_squared_integral: NDArray[np.float64]
    run_indices: NDArray[np.int64]
    family: str
    settings: IntegrationSettings

    @property
    def size(self) -> int:
        return int(len(self.status))

    @property
    def converged(self) -> NDArray[np.bool_]:
        return self.status == STATUS_CONVERGED

    @property
    def success_fraction(self) -> float:
        return float(np.mean(self.converged)) if self.size else float("nan")

    @property
    def time_to_upright(self) -> NDArray[np.float64]:
        """Time from which a converged run stays inside the ball [s] (NaN for the others)."""
        return np.where(self.converged, self.entry_steps * self.settings.step, np.nan)

    @property
    def peak_velocity(self) -> NDArray[np.float64]:
        """max(peak |x3|, peak |x4|) [rad/s]."""
        return np.maximum(self.peak_x3, self.peak_x4)

    @property
    def state_steps(self) -> int:
        """Total RK4 state-steps integrated."""
        return int(np.sum(self.steps_taken))

    def counts(self) -> dict[str, int]:
        """Runs per status name."""
        return {name: int(np.sum(self.status == code)) for code, name in enumerate(STATUS_NAMES)}

    def arrays(self) -> dict[str, NDArray]:
        """The per-run arrays by name (for npz files and comparisons)."""
        return {name: getattr(self, name) for name in _per_run_fields(self)}

    @classmethod
    def concatenate(cls, parts: list["BatchResult"]) -> "BatchResult":
        """Join results of consecutive chunks of one problem (order kept)."""
        if not parts:
            raise InputError("nothing to concatenate")
        first = parts[0]
        joined = {name: np.concatenate([part.arrays()[name] for part in parts]) for name in first.arrays()}
        return cls(**joined, family=first.family, settings=first.settings)


def noise_keys(seed: int, run_indices: NDArray[np.int64]) -> NDArray[np.uint64]:
    """Each run's noise key, from ``SeedSequence([seed, run_index])`` (independent of chunking)."""
    return np.array(
        [np.random.SeedSequence([int(seed), int(index)]).generate_state(1, np.uint64)[0] for index in run_indices],
        dtype=np.uint64,
    )


def _kernel_array(values: ArrayLike, dtype) -> NDArray:
    """A fresh, writable, C-ordered copy: numba compiles (and caches) one machine-code version per
    array type, and read-only or strided views would each be a new type (a new compilation)."""
    return np.array(values, dtype=dtype, order="C", copy=True)


#: Runs per thread-pool task: small enough to balance early stops, large enough that handing out
#: a task costs nothing next to its thousands of RK4 steps.
TASK_RUNS = 32
_POOL = None
_POOL_LOCK = threading.Lock()


def _pool(threads: int):
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or _POOL._max_workers != threads:
            from concurrent.futures import ThreadPoolExecutor

            if _POOL is not None:
                _POOL.shutdown(wait=True)
            _POOL = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="qtoolkit-batch")
        return _POOL


def simulate(problem: BatchProblem, *, threads: int | None = None, lanes: int | None = None) -> BatchResult:
    """Integrate every run of ``problem``.

    Parameters
    ----------
    problem : BatchProblem
    threads : int, optional
        Threads running the compiled kernel (it releases the GIL) on slices of :data:`TASK_RUNS`
        runs, handed out as threads become free (early stops make runs unequal). Default: every
        available core; 1 runs on the calling thread (Dask worker threads parallelise themselves).
    lanes : int, optional
        Runs per vectorised block (:data:`~qtoolkit.studies.batch.codegen.LANE_CHOICES`); default
        the CPU's (:func:`~qtoolkit.studies.batch.codegen.host_lanes`). The results are the same
        bits whichever is used.
    """
    threads = available_cores() if threads is None else int(threads)
    if threads < 1:
        raise InputError(f"threads must be at least 1, got {threads}")
    if problem.expression_kernel is not None:  # a Dask worker in another process has not seen it yet
        register_expression_kernel(problem.expression_kernel)
    kernel = kernel_module(problem.family, lanes=lanes).simulate_runs
    count = problem.size
    settings = problem.settings
    keys = noise_keys(settings.seed, problem.run_indices) if problem.has_noise else np.zeros(count, np.uint64)
    inputs = [
        *(_kernel_array(values, float) for values in (
            problem.initial_states, problem.plant_parameters, problem.controller_parameters, problem.torque_limits,
            problem.measurement_std, problem.torque_std)),
        _kernel_array(problem.delay_steps, np.int64), _kernel_array(keys, np.uint64),
    ]
    scalars = (float(settings.step), int(settings.step_count), settings.control == "zero_order_hold",
               float(settings.ball), int(settings.hold_steps), float(settings.settle_ball),
               float(settings.divergence_bound))
    outputs = {"status": np.zeros(count, np.int8), "final_states": np.zeros((count, 4)),
               "steps_taken": np.zeros(count, np.int64), "entry_steps": np.zeros(count, np.int64),
               **{name: np.zeros(count) for name in ("peak_torque", "peak_x3", "peak_x4", "torque_squared_integral")}}

    def run(start: int, stop: int) -> None:
        # Slices along the first axis stay C-contiguous views: the kernel writes into the outputs.
        kernel(*(array[start:stop] for array in inputs), *scalars, *(array[start:stop] for array in outputs.values()))

    if count and (threads == 1 or count <= TASK_RUNS):
        run(0, count)
    elif count:
        futures = [_pool(threads).submit(run, start, min(start + TASK_RUNS, count))
                   for start in range(0, count, TASK_RUNS)]
        try:
            for future in futures:
                future.result()
        except BaseException:  # Ctrl-C included: drop what has not started, let the rest finish
            for future in futures:
                future.cancel()
            raise
    return BatchResult(**outputs, run_indices=problem.run_indices.copy(), family=problem.family, settings=settings)


def closed_loop_rates(
    family: str, states: ArrayLike, *, plant_parameters: ArrayLike, controller_parameters: ArrayLike,
    torque_limits: ArrayLike = np.inf,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(ẋ, u) of the continuous closed loop at paper states (n, 4), through the kernel's lane code.

    Unlike a simulation, the states may be non-finite (to check what the law does with them).
    """
    states = _as_rows(states, 4, "states")
    settings = IntegrationSettings(step=1.0, duration=1.0, hold=0.0, settle_ball=0.0)
    problem = make_problem(family=family, initial_states=np.zeros_like(states), plant_parameters=plant_parameters,
                           controller_parameters=controller_parameters, torque_limits=torque_limits, settings=settings)
    return kernel_module(family).closed_loop_rates_many(
        *(_kernel_array(values, float) for values in (
            states, problem.plant_parameters, problem.controller_parameters, problem.torque_limits))
    )


def compile_module_file(path: str, module_name: str) -> None:
    """Compile (and so cache) a generated module's kernel entry points with the argument types
    :func:`simulate` and :func:`closed_loop_rates` pass (run in a child by
    :func:`qtoolkit.studies.batch.codegen.kernel_module` on a cold cache). The values are
    placeholders: numba compiles for the types, and a NaN run is only a run's verdict. Each
    ``inline="always"`` helper is translated once (:mod:`qtoolkit.studies.batch.inlining`: the same
    machine code, a fifth less compile time)."""
    module = load_module_file(path, module_name)
    states = np.zeros((1, 4))
    plants = np.ones((1, module.PLANT_PARAMETER_COUNT))
    controllers = np.ones((1, module.CONTROLLER_PARAMETER_COUNT))
    limits = np.full(1, np.inf)
    inputs = [*(_kernel_array(values, float) for values in (states, plants, controllers, limits, np.zeros((1, 4)),
                                                             np.zeros(1))),
              _kernel_array(np.zeros(1), np.int64), _kernel_array(np.zeros(1), np.uint64)]
    scalars = (0.5, 2, False, 0.1, 0, 0.0, 1e4)
    outputs = [np.zeros(1, np.int8), np.zeros((1, 4)), np.zeros(1, np.int64), np.zeros(1, np.int64),
               *(np.zeros(1) for _ in range(4))]
    with memoised_inlining():
        # Row slices, as simulate() passes them (numba types a slice like the whole array).
        module.simulate_runs(*(array[0:1] for array in inputs), *scalars, *(array[0:1] for array in outputs))
        module.closed_loop_rates_many(*(_kernel_array(values, float)
                                        for values in (states, plants, controllers, limits)))

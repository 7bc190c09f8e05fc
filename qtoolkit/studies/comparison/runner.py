"""The comparison's runs and their result.

Every (plant, initial state, controller) of the plan (:mod:`qtoolkit.studies.comparison.plan`)
is simulated in a Drake diagram (:func:`qtoolkit.sim.simulation.simulate_closed_loop`),
summarised by :func:`qtoolkit.sim.metrics.summarize_run`, and cross-validated against an
independent ``solve_ivp`` integration (:mod:`qtoolkit.sim.reference`). Before each run,
:func:`qtoolkit.studies.comparison.start.analyse_start` asks whether the controller can leave the
initial state at all.

A choice tuned for one plant (:attr:`~qtoolkit.control.registry.ControllerChoice.tuned_for`, e.g.
the Spong controller with searched parameters of
:func:`~qtoolkit.studies.comparison.tuned_spong.tuned_spong_choice`) runs on that plant only. An interrupted comparison (Ctrl-C,
SIGTERM) hands the runs already finished to ``on_interrupt`` before the interrupt goes on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.core.conventions import as_paper_state
from qtoolkit.core.errors import InputError
from qtoolkit.core.jsonable import finite_or_none
from qtoolkit.robots.registry import named_plant
from qtoolkit.sim.metrics import UPRIGHT_BALL, UPRIGHT_HOLD, convergence_criterion, summarize_run
from qtoolkit.sim.reference import SEPARATION_THRESHOLD, cross_validate, reference_for
from qtoolkit.sim.simulation import simulate_closed_loop
from qtoolkit.studies.comparison.plan import (COMPARISON_ACCURACY, COMPARISON_INTEGRATOR, COMPARISON_MAX_STEP,
                                              COMPARISON_PLANTS, DEFAULT_DURATION, LIMITED_PLANTS,
                                              comparison_initial_states, default_controllers)
from qtoolkit.studies.comparison.start import StartAnalysis, analyse_start, departure_time
from qtoolkit.studies.comparison.text import progress_line

__all__ = ["ComparisonResult", "ComparisonRow", "run_comparison"]


@dataclass
class ComparisonRow:
    """One run of the comparison: a plant, an initial state, a controller.

    ``summary`` is the :class:`qtoolkit.sim.metrics.RunSummary` of the Drake run, ``cross_validation``
    the :class:`qtoolkit.sim.reference.CrossValidation` against ``solve_ivp``;
    ``departure_time`` (rows that cannot start in exact arithmetic) the observed time at which
    the Drake run got :data:`~qtoolkit.studies.comparison.start.ESCAPE_SIZE` away from the
    equilibrium or the invariant set. ``spong_parameters`` are a Spong controller's gains, LQR
    weights, threshold and bound (None for the quotient law).
    """

    plant: str
    initial_state: str
    x0: NDArray[np.float64]
    controller: str
    kind: str
    angles: str | None
    design: str
    torque_limit: float | None
    status: str
    message: str
    summary: Any
    cross_validation: Any
    start: StartAnalysis
    wall_time: float
    integrator: str = ""
    departure_time: float | None = None
    spong_parameters: dict[str, Any] | None = None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values (one row object of ``qtoolkit compare --json``)."""
        summary = self.summary
        described = ("controller", "kind", "angles", "design", "torque_limit", "status", "message")
        measured = ("time_to_upright", "peak_abs_u", "integral_u_squared", "peak_abs_x3", "peak_abs_x4")
        return {
            "plant": self.plant, "initial_state": self.initial_state,
            "x0": [float(value) for value in self.x0],
            **{name: getattr(self, name) for name in described},
            "converged": bool(summary.converged),
            **{name: finite_or_none(getattr(summary, name)) for name in measured},
            "wrap_crossings": int(summary.wrap_crossings),
            **{name: [finite_or_none(value) for value in getattr(summary, name)]
               for name in ("final_state", "final_state_wrapped")},
            "outcome": summary.outcome.as_dict(),
            "cross_validation": self.cross_validation.as_dict() if self.cross_validation is not None else None,
            "start": self.start.as_dict(), "departure_time": finite_or_none(self.departure_time),
            "integrator": self.integrator, "wall_time_s": float(self.wall_time),
            "spong_parameters": self.spong_parameters,
        }


@dataclass
class ComparisonResult:
    """The comparison: rows in run order, the logged runs, and what the table needs to say.

    ``planned_runs`` is how many runs the comparison was to make: more than ``len(rows)`` when it
    was interrupted (:attr:`interrupted`) and these are the runs that had finished.
    """

    rows: list[ComparisonRow]
    runs: dict[tuple[str, str, str], Any] = field(repr=False)
    duration: float
    integrator: str
    criterion: str
    plants: tuple[str, ...]
    initial_states: dict[str, NDArray[np.float64]]
    controllers: tuple[ControllerChoice, ...]
    planned_runs: int = 0

    @property
    def interrupted(self) -> bool:
        """Whether runs are missing because the comparison was interrupted."""
        return len(self.rows) < self.planned_runs

    def table_rows(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per row."""
        return [row.as_dict() for row in self.rows]

    def cannot_start(self) -> list[ComparisonRow]:
        """Rows whose controller cannot leave the initial state in exact arithmetic."""
        return [row for row in self.rows if not row.start.can_start]

    def spong_pairs(self) -> dict[str, dict[str, tuple[float, float | None]]]:
        """For Drake's default plant (where both Spong controllers have the same design model):
        state → (max ‖x_mine − x_drake‖ over the log, first time it exceeds
        :data:`qtoolkit.sim.reference.SEPARATION_THRESHOLD` or None)."""
        if "drake" not in self.plants:
            return {}
        pairs: dict[str, tuple[float, float | None]] = {}
        for state in self.initial_states:
            mine = self.runs.get(("drake", state, ControllerChoice.spong().label))
            drakes = self.runs.get(("drake", state, ControllerChoice.drake_spong().label))
            if mine is None or drakes is None:
                continue
            count = min(len(mine.t), len(drakes.t))
            deviation = np.linalg.norm(mine.x[:count] - drakes.x[:count], axis=1)
            separated = np.flatnonzero(deviation > SEPARATION_THRESHOLD)
            pairs[state] = (float(np.max(deviation)), float(mine.t[separated[0]]) if len(separated) else None)
        return {"drake": pairs}


def _runs_on(choice: ControllerChoice, plant_name: str, limited_plants: Sequence[str]) -> bool:
    """Whether the comparison runs ``choice`` on the plant: a torque-limited choice on the limited
    plants only, a tuned choice on its own plant only."""
    return (choice.torque_limit is None or plant_name in limited_plants) and choice.tuned_for in (None, plant_name)


def _run_case(plant_name: str, state_name: str, x0: tuple[float, ...], choice: ControllerChoice, *,
              duration: float, integrator: str, accuracy: float, max_step: float,
              check_with_solve_ivp: bool) -> tuple[ComparisonRow, Any]:
    """Simulate, summarise and cross-validate one case (module level: picklable for processes)."""
    started = time.perf_counter()
    plant = named_plant(plant_name)
    x0 = np.array(x0, dtype=float)
    controller = make_controller(choice, plant.params)
    start = analyse_start(controller, plant.params, x0, torque_limit=choice.torque_limit)
    run = simulate_closed_loop(
        plant=plant, controller=controller, x0_paper=x0, duration=duration, integrator=integrator,
        accuracy=accuracy, max_step=max_step, torque_limit=choice.torque_limit,
    )
    check = None
    if check_with_solve_ivp:
        check = cross_validate(run, reference_for(run, plant=plant, controller=controller))
    row = ComparisonRow(
        plant=plant.name, initial_state=state_name, x0=x0, controller=choice.label, kind=choice.name,
        angles=choice.angles, design=choice.design_description(plant.name), torque_limit=choice.torque_limit,
        status=run.status, message=run.message, summary=summarize_run(run), cross_validation=check,
        start=start, wall_time=time.perf_counter() - started, integrator=run.integrator,
        departure_time=departure_time(run, start),
        spong_parameters=(getattr(controller, "extras", None) or {}).get("spong_parameters"),
    )
    return row, run


def run_comparison(*, duration: float = DEFAULT_DURATION, plants: Sequence[str] = COMPARISON_PLANTS,
                   initial_states: dict[str, ArrayLike] | None = None,
                   controllers: Sequence[ControllerChoice] | None = None,
                   integrator: str = COMPARISON_INTEGRATOR, accuracy: float = COMPARISON_ACCURACY,
                   max_step: float = COMPARISON_MAX_STEP, cross_validate: bool = True,
                   limited_plants: Sequence[str] = LIMITED_PLANTS,
                   workers: int = 1,
                   progress: Callable[[str], None] | None = None,
                   on_interrupt: Callable[[ComparisonResult], None] | None = None) -> ComparisonResult:
    """Run every (plant, initial state, controller) of the comparison.

    Parameters
    ----------
    duration : float
        Horizon of each run [s] (:data:`~qtoolkit.studies.comparison.plan.DEFAULT_DURATION`).
    plants : names for :func:`qtoolkit.robots.registry.named_plant`
    initial_states : dict name → paper state, optional
        Default :func:`~qtoolkit.studies.comparison.plan.comparison_initial_states`.
    controllers : sequence of ControllerChoice, optional
        Default :func:`~qtoolkit.studies.comparison.plan.default_controllers`.
    integrator, accuracy, max_step : the Drake simulator's (see ``simulate_closed_loop``)
    cross_validate : bool
        Integrate each run again with ``solve_ivp`` and compare (the studies always do).
    limited_plants : names
        The plants on which controllers with a ``torque_limit`` are run
        (:data:`~qtoolkit.studies.comparison.plan.LIMITED_PLANTS`).
    workers : int
        Processes to spread the runs over (1: in this process), at most one per run. The rows come
        back in the same order and with the same numbers whatever the count.
    progress : callable, optional
        Called with one line after each run.
    on_interrupt : callable, optional
        On Ctrl-C or SIGTERM (a ``KeyboardInterrupt``), called with the result of the runs already
        finished (``interrupted`` true) when there are any; the interrupt is then raised again.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be positive and finite, got {duration!r} s")
    if not (isinstance(workers, int) and workers >= 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    plant_specs = [named_plant(name) for name in plants]
    if not plant_specs:
        raise InputError("no plants to compare")
    states = comparison_initial_states() if initial_states is None else {
        name: as_paper_state(x, name=f"initial state {name!r}") for name, x in initial_states.items()
    }
    if not states:
        raise InputError("no initial states to compare")
    choices = tuple(default_controllers() if controllers is None else controllers)
    if not choices:
        raise InputError("no controllers to compare")

    run_case = partial(_run_case, duration=float(duration), integrator=integrator, accuracy=float(accuracy),
                       max_step=float(max_step), check_with_solve_ivp=cross_validate)
    cases = [(plant.name, state_name, tuple(float(value) for value in x0), choice)
             for plant in plant_specs for state_name, x0 in states.items() for choice in choices
             if _runs_on(choice, plant.name, limited_plants)]
    if not cases:
        raise InputError("nothing to compare: every chosen controller is torque-limited or tuned for another plant "
                         f"and no chosen plant is among the limited plants {tuple(limited_plants)}")
    results: list[tuple[ComparisonRow, Any] | None] = [None] * len(cases)
    done = 0

    def record(index: int, outcome: tuple[ComparisonRow, Any]) -> None:
        nonlocal done
        results[index] = outcome
        done += 1
        if progress is not None:
            progress(progress_line(done, len(cases), outcome[0]))

    def assemble() -> ComparisonResult:
        finished = [outcome for outcome in results if outcome is not None]
        rows = [outcome[0] for outcome in finished]
        return ComparisonResult(
            rows=rows, runs={(row.plant, row.initial_state, row.controller): run for row, run in finished},
            duration=float(duration), integrator=finished[0][1].integrator if finished else "",
            criterion=convergence_criterion(ball=UPRIGHT_BALL, hold=UPRIGHT_HOLD),
            plants=tuple(plant.name for plant in plant_specs),
            initial_states={name: np.array(x, dtype=float) for name, x in states.items()}, controllers=choices,
            planned_runs=len(cases),
        )

    try:
        _run_cases(cases, run_case, record, min(workers, len(cases)))  # no idle worker is started
    except KeyboardInterrupt:
        if on_interrupt is not None and done:
            on_interrupt(assemble())
        raise
    return assemble()


def _run_cases(cases: list, run_case: Callable, record: Callable[[int, tuple], None], workers: int) -> None:
    """Run every case, in this process or in ``workers`` processes, recording each as it finishes."""
    if workers == 1:
        for index, case in enumerate(cases):
            record(index, run_case(*case))
    else:
        import multiprocessing
        import os
        from concurrent.futures import ProcessPoolExecutor, as_completed

        from qtoolkit.core.processes import interrupts_held, start_pool_worker

        # spawn, not fork: the parent holds Drake and compiled-law state that a fork would copy
        # half-initialised into the children. The workers die with this process, however it ends,
        # and on an error or an interrupt the queued cases are dropped, not waited for.
        with interrupts_held():
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=start_pool_worker, initargs=(os.getpid(),))
            futures = {pool.submit(run_case, *case): index for index, case in enumerate(cases)}
        try:
            for future in as_completed(futures):
                record(futures[future], future.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)

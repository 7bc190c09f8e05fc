"""The runs of Section IV: each initial state in each angle treatment, in Drake and by solve_ivp.

:func:`reproduce_paper_simulations` runs the paper's three initial states (Table I, the paper's
gains, 30 s) in both angle treatments; each :class:`PaperRun` holds the Drake run, the
independent reference run (:mod:`qtoolkit.sim.reference`), the summary, the cross-validation
and the wrap crossings, and the observations are judged per treatment.
"""

from __future__ import annotations

from dataclasses import dataclass

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import ANGLE_TREATMENTS, AngleTreatment
from qtoolkit.paper.section4 import GAINS_AS_PRINTED, INITIAL_STATES_AS_PRINTED, SIMULATION_DURATION
from qtoolkit.robots.registry import PlantSpec, plant_from_params
from qtoolkit.sim.metrics import RunSummary, summarize_run
from qtoolkit.sim.reference import CrossValidation, cross_validate, reference_for
from qtoolkit.sim.simulation import DEFAULT_ACCURACY, DEFAULT_INTEGRATOR, ClosedLoopRun, simulate_closed_loop
from qtoolkit.studies.paper_runs.crossings import WrapCrossing, locate_wrap_crossings
from qtoolkit.studies.paper_runs.observations import ObservationVerdict, judge_observations
from qtoolkit.studies.paper_runs.text import run_line

__all__ = [
    "LIMITED_RUN_START", "PaperRun", "PaperSimulations", "reproduce_limited_runs", "reproduce_paper_simulations",
    "reproduce_run"
]

#: The initial state of the torque-limited runs: the paper's first, hanging (its largest torques).
LIMITED_RUN_START = "swing-up from hanging"


@dataclass(frozen=True)
class PaperRun:
    """One reproduced run with its summary, cross-validation and wrap crossings."""

    label: str
    x0: tuple[float, float, float, float]
    angles: AngleTreatment
    run: ClosedLoopRun
    reference: ClosedLoopRun
    summary: RunSummary
    cross_validation: CrossValidation
    crossings: tuple[WrapCrossing, ...]

    @property
    def largest_jump(self) -> float:
        """max |Δu| over the crossings [N·m] (0 when there are none)."""
        return max((abs(crossing.jump) for crossing in self.crossings), default=0.0)

    def as_dict(self) -> dict:
        run = self.run
        return {
            "label": self.label, "x0": list(self.x0), "angles": self.angles,
            "status": run.status, "message": run.message, "integrator": run.integrator,
            "summary": self.summary.as_dict(), "cross_validation": self.cross_validation.as_dict(),
            "wrap_crossings": [crossing.as_dict() for crossing in self.crossings],
            "largest_jump": self.largest_jump,
            "wall_time_s": run.extras.get("wall_time_s"),
            "reference_wall_time_s": self.reference.extras.get("wall_time_s"),
        }


@dataclass(frozen=True)
class PaperSimulations:
    """All reproduced runs, and the observations judged per angle treatment."""

    params: AcrobotParams
    gains: tuple[float, float, float, float]
    duration: float
    runs: tuple[PaperRun, ...]
    observations: dict[str, tuple[ObservationVerdict, ...]]

    def runs_for(self, angles: str) -> list[PaperRun]:
        return [run for run in self.runs if run.angles == angles]

    def as_dict(self) -> dict:
        return {
            "params": self.params.as_dict(), "gains": list(self.gains), "duration": self.duration,
            "runs": [run.as_dict() for run in self.runs],
            "observations": {angles: [verdict.as_dict() for verdict in verdicts]
                             for angles, verdicts in self.observations.items()},
        }


def reproduce_run(label: str, x0, *, angles: AngleTreatment, params: AcrobotParams, gains, duration: float,
                  plant: PlantSpec | None = None, integrator: str = DEFAULT_INTEGRATOR,
                  accuracy: float = DEFAULT_ACCURACY, torque_limit: float | None = None) -> PaperRun:
    """One initial state in one treatment (behind ``torque_limit`` [N·m] if given): Drake run,
    reference run, comparison, crossings."""
    plant = plant or plant_from_params(params, name="table1")
    controller = make_controller(ControllerChoice.quotient(angles, gains), params)
    run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=duration,
                               integrator=integrator, accuracy=accuracy, torque_limit=torque_limit)
    reference = reference_for(run, plant=plant, controller=controller)
    return PaperRun(label=label, x0=tuple(float(v) for v in x0), angles=angles, run=run, reference=reference,
                    summary=summarize_run(run), cross_validation=cross_validate(run, reference),
                    crossings=locate_wrap_crossings(run, params=plant.params, controller=controller))


def reproduce_paper_simulations(*, params: AcrobotParams | None = None, gains=GAINS_AS_PRINTED,
                                duration: float = SIMULATION_DURATION,
                                treatments: tuple[str, ...] = ANGLE_TREATMENTS,
                                initial_states: dict[str, tuple[float, ...]] | None = None,
                                integrator: str = DEFAULT_INTEGRATOR, accuracy: float = DEFAULT_ACCURACY,
                                progress=None) -> PaperSimulations:
    """All runs of Section IV (three states × the treatments), with the observations judged.

    ``progress``, when given, is called with a line of text after each run.
    """
    params = params or AcrobotParams.table1()
    initial_states = initial_states or INITIAL_STATES_AS_PRINTED
    for angles in treatments:
        if angles not in ANGLE_TREATMENTS:
            raise InputError(f"unknown angle treatment {angles!r}; expected one of {', '.join(ANGLE_TREATMENTS)}")
    runs = []
    for angles in treatments:
        for label, x0 in initial_states.items():
            reproduced = reproduce_run(label, x0, angles=angles, params=params, gains=gains,
                                       duration=duration, integrator=integrator, accuracy=accuracy)
            runs.append(reproduced)
            if progress is not None:
                progress(run_line(reproduced))
    observations = {angles: judge_observations([run for run in runs if run.angles == angles], params)
                    for angles in treatments}
    return PaperSimulations(params=params, gains=tuple(float(k) for k in gains), duration=float(duration),
                            runs=tuple(runs), observations=observations)


def reproduce_limited_runs(*, limits, params: AcrobotParams | None = None, gains=GAINS_AS_PRINTED,
                           duration: float = SIMULATION_DURATION, angles: AngleTreatment = "unwrapped",
                           integrator: str = DEFAULT_INTEGRATOR, accuracy: float = DEFAULT_ACCURACY,
                           progress=None) -> tuple[PaperRun, ...]:
    """The run from :data:`LIMITED_RUN_START` behind each torque limit of ``limits`` [N·m]
    (Table I, the paper's gains unless given), each cross-validated like the paper's runs."""
    params = params or AcrobotParams.table1()
    x0 = INITIAL_STATES_AS_PRINTED[LIMITED_RUN_START]
    runs = []
    for limit in limits:
        reproduced = reproduce_run(f"{LIMITED_RUN_START}, |u| ≤ {limit:g} N·m", x0, angles=angles, params=params,
                                   gains=gains, duration=duration, integrator=integrator, accuracy=accuracy,
                                   torque_limit=float(limit))
        runs.append(reproduced)
        if progress is not None:
            progress(run_line(reproduced))
    return tuple(runs)

r"""``qtoolkit check FILE --doa``: where a derivation file's ``reaches`` claim holds, mapped in batch.

The claim says the closed loop goes from one state to a target and stays within a tolerance of it
from ``within`` to ``duration``. The map asks the same question of every cell centre of a grid over
the two coordinates q1, q2 (the velocities those of the claim's ``from``), with the claim's torque
limit, tolerance and times:

* **the kernel**, for an expression controller, is an expression family of the batch code generator
  (:class:`qtoolkit.studies.batch.codegen.ExpressionKernel`): the file's controller expression and
  the robot's exact dynamics (the symbolic reference of the file's kind, the Lagrangian carried
  into the file's coordinates — never the file's own equations, which the model check may have
  found wrong), in the state measured from the target, y = x − x_target, so that the kernel's ball
  test is the claim's distance (angles modulo 2π, lengths not). Gains and parameters are run
  parameters: one compiled kernel serves every gain set of a controller. For a builtin law
  (the paper's quotient law, Spong's) it is the toolkit's own family for that law, designed on the
  file's parameters, in the acrobot's joint angles (the target must be the upright; see
  :class:`KernelPlan`). Same cache, numba kernels, thread pool and Dask option as ``qtoolkit doa``.
* **before any run**, the kernel's closed-loop rates are compared with the Pinocchio closed loop at
  :data:`RATE_CHECK_STATES` seeded states (:data:`RATE_AGREEMENT` relative); a disagreement is the
  toolkit's fault (exit 1).
* **the verdict** of a cell: RK4 at step h, inside the ball at every step from ``within`` to
  ``duration`` (no early stop: the claim says "stays"). Each axis spans the target ± ``span``,
  by default a full turn for an angle and ± :data:`DEFAULT_LINEAR_SPAN` for a length.
* **its trust**: the map again at h/2 (the fraction of verdicts that change; a map where more than
  :data:`CHAOTIC_CHANGE` change is marked chaotic and its fraction is not a domain of attraction —
  the same threshold as the toolkit's own maps, :data:`qtoolkit.studies.batch.doa.CHAOTIC_CHANGE`),
  and :data:`DRAKE_SAMPLE_RUNS` seeded cells (half from each verdict where there are both) run in
  the Drake diagram the claim itself is checked with, judged by the claim's criterion.

Every cell is classified into the five outcome classes (:mod:`qtoolkit.studies.batch.outcomes`),
with the target in place of the upright (lengths are not wrapped).

Work is estimated before it starts (cells × steps, the h/2 map included) and refused past
:data:`MAX_DOA_STATE_STEPS`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
import sympy as sp

from qtoolkit.checks.claims_check import ClaimLoop, angle_coordinates, claim_run, stays_within
from qtoolkit.core import notation
from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.derivations.claims import claims_of
from qtoolkit.studies.batch.codegen import ExpressionKernel, register_expression_kernel
from qtoolkit.studies.batch.distributed import Runner
from qtoolkit.studies.batch.doa import CHAOTIC_CHANGE, StateSlice
from qtoolkit.studies.batch.outcomes import BatchOutcomes, classify_batch
from qtoolkit.studies.batch.simulator import (
    STATUS_CONVERGED, STATUS_NAMES, IntegrationSettings, closed_loop_rates, make_problem,
)
from qtoolkit.studies.batch.study import DEFAULT_STEP, Progress, announce, study_runner

__all__ = [
    "CHAOTIC_CHANGE", "DEFAULT_DOA_GRID", "DEFAULT_LINEAR_SPAN", "DRAKE_SAMPLE_ACCURACY", "DRAKE_SAMPLE_RUNS", "MAX_DOA_GRID",
    "MAX_DOA_STATE_STEPS", "RATE_AGREEMENT", "RATE_CHECK_STATES", "DerivationDoa", "DoaRequest", "KernelPlan",
    "derivation_doa", "derivation_kernel", "doa_request", "kernel_plan",
]

#: Cells along each axis unless ``--grid`` says otherwise.
DEFAULT_DOA_GRID = 40
#: Largest ``--grid`` (160 000 cells): the arrays stay below 20 MB.
MAX_DOA_GRID = 400
#: Largest total work [state-steps] of one ``--doa`` (the map at h and at h/2): about five
#: minutes at the kernel's 1e7 state-steps/s on one of this project's 2-core machines.
MAX_DOA_STATE_STEPS = 3e9
#: Half-width of the map along a length coordinate, around the target, unless ``--span`` is given
#: [the coordinate's unit].
DEFAULT_LINEAR_SPAN = 1.0
#: Cells also run in the Drake diagram, seeded, half from each verdict where both occur.
DRAKE_SAMPLE_RUNS = 6
#: Target accuracy of the sampled Drake runs (the claim's own run uses the tighter default of
#: :mod:`qtoolkit.sim.derivation_closed_loop`): a cell's verdict needs the trajectory to the
#: tolerance of the claim, and far cells spin fast (at 1e-9 a spinning 8-s pendubot run takes
#: ~180 000 steps, 8 s of wall time; at 1e-7 about a fifth of that).
DRAKE_SAMPLE_ACCURACY = 1e-7
#: Seeded states at which the kernel's closed-loop rates are compared with Pinocchio's.
RATE_CHECK_STATES = 8
#: Largest relative difference [-] of kernel and Pinocchio rates (‖Δẋ‖∞ / max(1, ‖ẋ‖∞)): both
#: evaluate the same dynamics in double precision, the kernel with polynomial sin/cos.
RATE_AGREEMENT = 1e-9


@dataclass
class DerivationDoa:
    """The map of one ``reaches`` claim (see the module docstring)."""

    claim_id: str
    coordinates: tuple[str, str]
    angles: tuple[bool, bool]
    target: list[float]
    start: list[float]
    axis_values: tuple[np.ndarray, np.ndarray]
    status: np.ndarray  # (n_a, n_b) kernel status at h = settings.step
    settings: IntegrationSettings
    changed_at_half_step: int
    fraction_at_half_step: float
    drake_samples: list[dict[str, object]] = field(default_factory=list)
    kernel_rate_difference: float = math.nan
    wall_seconds: float = math.nan
    state_steps: int = 0
    where: str = ""
    family: str = ""
    torque_limit: float = math.inf
    kernel_description: str = ""
    outcomes: BatchOutcomes | None = None

    @property
    def success(self) -> np.ndarray:
        return self.status == STATUS_CONVERGED

    @property
    def grid_text(self) -> str:
        return f"{self.status.shape[0]}×{self.status.shape[1]} grid"

    def outcome_grid(self) -> np.ndarray:
        """Each cell's class code (index into :data:`qtoolkit.sim.outcomes.OUTCOME_CLASSES`)."""
        if self.outcomes is None:  # classes from the status alone: converged, or still moving, or diverged
            return np.select([self.status == STATUS_CONVERGED, self.status >= 2], [0, 4], 3).astype(np.int8)
        return self.outcomes.grid(self.status.shape)

    def outcome_counts(self) -> dict[str, int]:
        from qtoolkit.sim.outcomes import OUTCOME_CLASSES

        grid = self.outcome_grid()
        return {name: int(np.sum(grid == code)) for code, name in enumerate(OUTCOME_CLASSES)}

    @property
    def fraction(self) -> float:
        return float(np.mean(self.success))

    @property
    def changed_fraction(self) -> float:
        return self.changed_at_half_step / self.status.size

    @property
    def chaotic(self) -> bool:
        return self.changed_fraction > CHAOTIC_CHANGE

    @property
    def drake_agreement(self) -> tuple[int, int]:
        return sum(1 for sample in self.drake_samples if sample["agree"]), len(self.drake_samples)

    def criterion(self) -> str:
        settings = self.settings
        limit = "" if not math.isfinite(self.torque_limit) else f", |u| ≤ {self.torque_limit:g}"
        when = (f"at {settings.duration:g} s" if settings.hold == 0 else
                f"at every step from {settings.duration - settings.hold:g} s to {settings.duration:g} s")
        return (f"within {settings.ball:g} of the target (angles modulo 2π) {when} "
                f"(RK4, h = {settings.step:g} s{limit})")

    def ranges(self) -> list[tuple[float, float]]:
        spans = []
        for values in self.axis_values:
            half = (values[1] - values[0]) / 2 if len(values) > 1 else 0.0
            spans.append((float(values[0] - half), float(values[-1] + half)))
        return spans

    def heading(self) -> str:
        a, b = self.coordinates
        (low_a, high_a), (low_b, high_b) = self.ranges()
        return (f"Domain of attraction of claim {self.claim_id} ({self.status.shape[0]}×{self.status.shape[1]} cells, "
                f"{a} ∈ [{low_a:.4g}, {high_a:.4g}], {b} ∈ [{low_b:.4g}, {high_b:.4g}], velocities as in `from`)")

    def trust_rows(self) -> list[tuple[str, str]]:
        """(what, finding) pairs: the fraction, the criterion, and what the map was checked against."""
        counts = {name: int(np.sum(self.status == code)) for code, name in enumerate(STATUS_NAMES)}
        agree, samples = self.drake_agreement
        disagreements = "; ".join(
            f"({sample['state'][0]:.4g}, {sample['state'][1]:.4g}): batch {sample['batch']}, Drake {sample['drake']}"
            for sample in self.drake_samples if not sample["agree"])
        from qtoolkit.studies.batch.outcomes import TARGET_CLASS_LABELS
        from qtoolkit.studies.batch.tables import class_counts_text

        reach = f"from {100 * self.fraction:.1f} % of the cells of the {self.grid_text}"
        if self.chaotic:
            reach += " — chaotic (see the step halving): not a domain of attraction"
        moving = "" if self.outcomes is None or not self.outcomes.near_moving.any() else (
            f"; {int(self.outcomes.near_moving.sum())} still moving near the target, "
            f"{int(self.outcomes.approaching.sum())} approaching it (linearised there)")
        return [
            ("reaches the target", reach),
            ("criterion", self.criterion()),
            ("the other cells", f"{counts['not_converged']} stay away, {counts['diverged']} diverge, "
                                f"{counts['non_finite']} become non-finite"),
            ("outcome classes", class_counts_text(self.outcome_counts(), TARGET_CLASS_LABELS) + moving),
            ("step halving", f"at h = {self.settings.step / 2:g} s, {self.changed_at_half_step} verdict(s) change "
                             f"({100 * self.changed_fraction:.2f} %; {100 * self.fraction_at_half_step:.1f} % reach at h/2)"
                             + (": chaotic, the fraction depends on the integration" if self.chaotic else "")),
            ("Drake runs", f"the claim's diagram agrees at {agree} of {samples} sampled cells"
                           + (f" (not at {disagreements})" if disagreements else "")),
            ("kernel", self.kernel_description),
            ("kernel against Pinocchio", f"closed-loop rates agree to {self.kernel_rate_difference:.1e} (relative) "
                                         f"at {RATE_CHECK_STATES} seeded states"),
            ("work", f"{self.state_steps:.3g} state-steps in {self.wall_seconds:.1f} s ({self.where})"),
        ]

    def summary_lines(self) -> list[str]:
        return [self.heading() + ":", *(f"  {what}: {finding}" for what, finding in self.trust_rows())]

    def as_dict(self) -> dict[str, object]:
        agree, samples = self.drake_agreement
        return {
            "claim": self.claim_id, "coordinates": list(self.coordinates), "angles": list(self.angles),
            "target": self.target, "from": self.start, "grid": list(self.status.shape), "ranges": self.ranges(),
            "fraction": self.fraction, "criterion": self.criterion(), "step": self.settings.step,
            "counts": {name: int(np.sum(self.status == code)) for code, name in enumerate(STATUS_NAMES)},
            "outcomes": None if self.outcomes is None else self.outcomes.as_dict(),
            "outcome_grid": self.outcome_grid().tolist(),
            "step_halving": {"changed": self.changed_at_half_step, "changed_fraction": self.changed_fraction,
                             "fraction_at_half_step": self.fraction_at_half_step, "chaotic": self.chaotic,
                             "chaotic_above": CHAOTIC_CHANGE},
            "drake_samples": self.drake_samples, "drake_agree": agree, "drake_runs": samples,
            "kernel_rate_difference": self.kernel_rate_difference, "rate_agreement_tolerance": RATE_AGREEMENT,
            "state_steps": self.state_steps, "wall_seconds": self.wall_seconds, "where": self.where,
            "status_grid": self.status.tolist(),
        }


# -- the kernel ---------------------------------------------------------------------------------------


def _reaches_claim(derivation, claim_id: str | None):
    claims = [claim for claim in claims_of(derivation) if claim.kind == "reaches"]
    where = f"{derivation.label}: --doa"
    if claim_id is not None:
        chosen = [claim for claim in claims if claim.id == claim_id]
        if not chosen:
            names = ", ".join(claim.id for claim in claims) or "none"
            raise InputError(f"{where}: no `reaches` claim with id {claim_id!r} (the file's: {names})")
        return chosen[0]
    if not claims:
        raise InputError(f"{where}: the file has no `reaches` claim, whose target the map is of")
    return claims[0]


def derivation_kernel(loop: ClaimLoop, target: np.ndarray) -> tuple[ExpressionKernel, np.ndarray, np.ndarray]:
    """The expression family of the file's closed loop (an expression controller) in
    y = x − ``target``, with its controller and plant parameter rows. InputError when the file or
    robot has no batch form."""
    derivation, context = loop.derivation, loop.context
    where = f"{derivation.label}: --doa"
    if context.symbolic is None:
        raise InputError(f"{where}: the batch kernel needs the exact model of a kind (acrobot, pendubot, cartpole), "
                         f"and the file's robot is not one the toolkit can write down")
    y = notation.STATE
    exact_target = [sp.Rational(float(value)) for value in target]  # exact binary values: printed back bit for bit
    shift = {symbol: y[index] + exact_target[index] for index, symbol in enumerate((*derivation.q, *derivation.v))}
    accelerations = [sp.sympify(term).xreplace({derivation.u: sp.Symbol("_u")})
                     for term in context.symbolic.groups["accelerations"]]
    u = sp.Symbol("_u")
    plant = [term.xreplace({u: 0}).xreplace(shift) for term in accelerations]
    plant += [sp.diff(term, u).xreplace(shift) for term in accelerations]  # Lagrangian dynamics are affine in u
    known = {symbol.name for symbol in y}
    plant_names = tuple(name for name in derivation.parameters
                        if any(name in {symbol.name for symbol in term.free_symbols} for term in plant))
    stray = sorted({symbol.name for term in plant for symbol in term.free_symbols} - known - set(plant_names))
    if stray:
        raise ComputationFailed(f"{where}: the exact model has symbols {stray} that are not parameters")
    controller = sp.sympify(derivation.expanded(loop.controller.expression.expr)).xreplace(shift)
    gains = tuple(loop.controller.gains)
    used = {symbol.name for symbol in controller.free_symbols}
    controller_names = (*gains, *(name for name in derivation.parameters if name in used))
    stray = sorted(used - known - set(controller_names))
    if stray:
        raise InputError(f"{where}: the controller uses {stray}, which are neither coordinates, rates, gains nor parameters")
    angles = set(angle_coordinates(loop))
    kernel = ExpressionKernel(
        controller=controller, plant=tuple(plant), controller_parameters=controller_names,
        plant_parameters=plant_names, angles=tuple(symbol in angles for symbol in derivation.q),
        label=f"the closed loop of {derivation.label} about {list(map(float, target))}")
    values = {**{name: float(value) for name, value in derivation.parameters.items()},
              **{name: float(value) for name, value in loop.controller.gains.items()}}
    return (kernel, np.array([values[name] for name in controller_names]), np.array([values[name] for name in plant_names]))


@dataclass(frozen=True)
class KernelPlan:
    """A batch family for the file's closed loop and how file states become kernel states.

    ``y = jacobian @ x + offset``: for an expression controller y = x − x_target (the family is
    generated from the file); for a builtin law y is the paper's x on the acrobot's joints (the
    named family ``quotient_<angles>`` or ``spong``, designed on the file's parameters), whose
    target must be the upright.
    """

    family: str
    controller_row: np.ndarray
    plant_row: np.ndarray
    jacobian: np.ndarray
    offset: np.ndarray
    angles: tuple[bool, bool]
    description: str

    def to_kernel(self, states: np.ndarray) -> np.ndarray:
        return np.asarray(states, dtype=float) @ self.jacobian.T + self.offset

    def from_kernel(self, states: np.ndarray) -> np.ndarray:
        return (np.asarray(states, dtype=float) - self.offset) @ np.linalg.inv(self.jacobian).T


def kernel_plan(loop: ClaimLoop, target: np.ndarray) -> KernelPlan:
    """The :class:`KernelPlan` of the file's controller about ``target`` (file coordinates)."""
    where = f"{loop.derivation.label}: --doa"
    if loop.controller.form == "expression":
        kernel, controller_row, plant_row = derivation_kernel(loop, target)
        try:
            family = register_expression_kernel(kernel)
        except ValueError as error:
            raise ComputationFailed(f"{where}: {error}") from None
        return KernelPlan(family, controller_row, plant_row, np.eye(4), -np.asarray(target, dtype=float),
                          tuple(kernel.angles), "generated from the file's controller expression and the robot's exact dynamics")
    from qtoolkit.studies.batch.simulator import controller_parameter_row, plant_parameter_row

    _, params, choice = loop.builtin()
    matrix = np.asarray(loop.map.a, dtype=float)
    magnitudes = np.abs(matrix)
    if not (set(magnitudes.ravel().tolist()) <= {0.0, 1.0} and np.all(magnitudes.sum(axis=0) == 1)
            and np.all(magnitudes.sum(axis=1) == 1)):  # not a signed permutation
        raise InputError(f"{where}: the builtin law's kernel measures distance in joint angles, and this file's joint map "
                         f"mixes coordinates ({matrix.tolist()}); its distances would not be the claim's")
    jacobian = np.block([[matrix, np.zeros((2, 2))], [np.zeros((2, 2)), matrix]])
    offset = np.concatenate([np.asarray(loop.map.offset, dtype=float), np.zeros(2)])
    plan = KernelPlan(choice.family, controller_parameter_row(choice, params), plant_parameter_row(params), jacobian,
                      offset, (True, True), f"the toolkit's {choice.long_label} kernel on the file's parameters")
    upright = plan.to_kernel(np.asarray(target, dtype=float)[None, :])[0]
    wrapped = np.concatenate([(upright[:2] + np.pi) % (2 * np.pi) - np.pi, upright[2:]])
    if float(np.max(np.abs(wrapped))) > 1e-12:
        raise InputError(f"{where}: a builtin law's kernel maps the way to the upright, and the claim's target is "
                         f"{list(map(float, target))}, joint state {upright.tolist()}")
    return plan


def _rate_difference(loop: ClaimLoop, plan: KernelPlan, target, seed: int) -> float:
    """max over seeded states of ‖ẏ_kernel − J ẋ_Pinocchio‖∞ / max(1, ‖ẋ‖∞), unsaturated, where
    y = J x + o is the plan's change of coordinates."""
    rng = np.random.default_rng([seed, 7])
    offsets = np.column_stack([rng.uniform(-math.pi, math.pi, (RATE_CHECK_STATES, 2)),
                               rng.uniform(-2.0, 2.0, (RATE_CHECK_STATES, 2))])
    states = target + offsets
    rates, _ = closed_loop_rates(plan.family, plan.to_kernel(states), plant_parameters=plan.plant_row,
                                 controller_parameters=plan.controller_row)
    worst = 0.0
    for state, rate in zip(states, rates):
        truth = plan.jacobian @ loop.closed_loop_rates(state)
        worst = max(worst, float(np.max(np.abs(rate - truth)) / max(1.0, float(np.max(np.abs(truth))))))
    return worst


# -- the map ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DoaRequest:
    """A validated ``--doa`` request (:func:`doa_request`): what to map, checked before any work."""

    derivation: object
    claim: object
    grid: int
    settings: IntegrationSettings
    span: float | None
    torque_limit: float

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.claim.fields["from"], dtype=float)

    @property
    def target(self) -> np.ndarray:
        return np.asarray(self.claim.fields["to"], dtype=float)

    @property
    def within(self) -> float:
        return float(self.claim.fields["within"])

    @property
    def work(self) -> int:
        """State-steps of the map at h and at h/2 (at most; no run stops early)."""
        return self.grid * self.grid * self.settings.step_count * 3


def doa_request(derivation, *, claim_id: str | None = None, grid: int = DEFAULT_DOA_GRID, step: float = DEFAULT_STEP,
                span: float | None = None) -> DoaRequest:
    """Validate a ``--doa`` request against the file before anything runs: the claim, the grid,
    the step (a whole number of steps over the claim's horizon), the work estimate, the controller's form."""
    where = f"{derivation.label}: --doa"
    claim = _reaches_claim(derivation, claim_id)
    if isinstance(grid, bool) or not isinstance(grid, int) or not 2 <= grid <= MAX_DOA_GRID:
        raise InputError(f"{where}: --grid must be an integer from 2 to {MAX_DOA_GRID}, got {grid!r}")
    if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
        raise InputError(f"{where}: --step must be a positive number of seconds, got {step!r}")
    if span is not None and not (isinstance(span, (int, float)) and math.isfinite(span) and span > 0):
        raise InputError(f"{where}: --span must be a positive number, got {span!r}")
    from qtoolkit.derivations.claims import controller_of

    controller = controller_of(derivation)
    if controller is None or controller.form == "python":
        form = "no controller" if controller is None else "a python controller (no expression to generate code from)"
        raise InputError(f"{where}: the batch kernel needs an expression controller (u = \"…\") or a builtin law; "
                         f"the file has {form}")
    if derivation.n != 2:
        raise InputError(f"{where}: the batch kernel integrates two coordinates; the file has {derivation.n}")
    fields = claim.fields
    within, tolerance = float(fields["within"]), float(fields["tolerance"])
    duration = float(fields.get("duration") or within)
    try:
        settings = IntegrationSettings(step=float(step), duration=duration, ball=tolerance, hold=duration - within,
                                       settle_ball=0.0)
    except InputError as error:
        raise InputError(f"{where}: claim {claim.id}: {error}") from None
    limit = float(fields["torque_limit"]) if fields.get("torque_limit") else math.inf
    request = DoaRequest(derivation=derivation, claim=claim, grid=grid, settings=settings,
                         span=None if span is None else float(span),
                         torque_limit=limit)
    if request.work > MAX_DOA_STATE_STEPS:
        raise InputError(f"{where}: {grid}×{grid} cells over {duration:g} s at h = {step:g} s (and h/2) is "
                         f"{request.work:.2g} state-steps, above the limit of {MAX_DOA_STATE_STEPS:.0e}; use a smaller "
                         f"--grid or a larger --step")
    return request


def derivation_doa(
    request: DoaRequest, context, *, seed: int = 0, runner: Runner | None = None, progress: Progress = False,
    drake_samples: int = DRAKE_SAMPLE_RUNS,
) -> DerivationDoa:
    """Map the domain of attraction of the request's ``reaches`` claim on the robot of ``context``
    (:class:`qtoolkit.checks.derivation_check.CheckContext`)."""
    began = time.perf_counter()
    derivation, claim, settings, grid = request.derivation, request.claim, request.settings, request.grid
    where = f"{derivation.label}: --doa"
    start, target, within, limit = request.start, request.target, request.within, request.torque_limit
    tolerance, duration, step, span = settings.ball, settings.duration, settings.step, request.span
    loop = ClaimLoop(derivation, context)
    plan = kernel_plan(loop, target)
    announce(progress, f"compiling the batch kernel of {derivation.label} (first use only)")
    try:
        difference = _rate_difference(loop, plan, target, seed)
    except NotImplementedError as error:  # the code generator has no vectorised form for something
        raise InputError(f"{where}: the batch kernel cannot be generated for this controller: {error}") from None
    if not difference <= RATE_AGREEMENT:
        raise ComputationFailed(f"{where}: the batch kernel's closed-loop rates differ from Pinocchio's by "
                                f"{difference:.2e} (relative; tolerance {RATE_AGREEMENT:g}): a toolkit fault")
    angles = plan.angles
    half_widths = [span if span is not None else (math.pi if angle else DEFAULT_LINEAR_SPAN) for angle in angles]
    fixed = (0.0, 0.0, *(start[2:] - target[2:]))
    state_slice = StateSlice(ranges=tuple((-width, width) for width in half_widths), sizes=(grid, grid), fixed=fixed)
    starts = target + state_slice.states()  # file coordinates

    def problem(at: IntegrationSettings):
        return make_problem(family=plan.family, initial_states=plan.to_kernel(starts), plant_parameters=plan.plant_row,
                            controller_parameters=plan.controller_row, torque_limits=limit, settings=at)

    with study_runner(runner, progress) as own:
        coarse_problem = problem(settings)
        coarse = own.run(coarse_problem, description=f"--doa, h = {step:g} s")
        fine = own.run(problem(replace(settings, step=step / 2)), description=f"--doa, h = {step / 2:g} s")
        where_run = own.where
    status = coarse.status.reshape(grid, grid)
    samples = _drake_samples(loop, coarse, starts, target, within, tolerance, duration, limit, drake_samples, seed)
    axis_values = tuple(values + target[index] for index, values in enumerate(state_slice.axis_values()))
    return DerivationDoa(
        claim_id=claim.id, coordinates=tuple(str(symbol) for symbol in derivation.q), angles=tuple(angles),
        target=target.tolist(), start=start.tolist(), axis_values=axis_values, status=status, settings=settings, changed_at_half_step=int(np.sum(coarse.converged != fine.converged)),
        fraction_at_half_step=fine.success_fraction, drake_samples=samples, kernel_rate_difference=difference,
        wall_seconds=time.perf_counter() - began, state_steps=coarse.state_steps + fine.state_steps,
        where=where_run, family=plan.family, torque_limit=limit, kernel_description=plan.description,
        outcomes=classify_batch(coarse_problem, coarse, angles=tuple(angles)))


def _drake_samples(loop, result, starts, target, within, tolerance, duration, limit, count, seed):
    """Seeded cells run in the claim's Drake diagram (:func:`qtoolkit.checks.claims_check.claim_run`)
    and judged by the claim's criterion."""
    if count <= 0:
        return []
    rng = np.random.default_rng([seed, 11])
    converged = np.nonzero(result.converged)[0]
    others = np.nonzero(~result.converged)[0]
    take_converged = min(len(converged), max(count - len(others), count // 2))
    chosen = [*rng.choice(converged, take_converged, replace=False)] if take_converged else []
    take_others = min(len(others), count - len(chosen))
    chosen += [*rng.choice(others, take_others, replace=False)] if take_others else []
    samples = []
    for index in sorted(int(i) for i in chosen):
        state = starts[index]
        run = claim_run(loop, state, duration, None if not math.isfinite(limit) else limit, allow_python=False,
                        accuracy=DRAKE_SAMPLE_ACCURACY)
        drake_holds = (not run.diverged) and stays_within(loop, run.times, run.states, target, within, tolerance)
        batch_status = STATUS_NAMES[int(result.status[index])]
        batch_holds = bool(result.status[index] == STATUS_CONVERGED)
        samples.append({"state": state.tolist(), "batch": "holds" if batch_holds else batch_status.replace("_", " "),
                        "drake": "holds" if drake_holds else ("diverged" if run.diverged else "does not reach"),
                        "agree": batch_holds == drake_holds, "drake_steps": run.steps})
    return samples

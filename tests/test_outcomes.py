"""Outcome classes (qtoolkit.sim.outcomes): each class reached by a real Drake run and checked by an
independent computation, and the facts behind OFFSET_RADIUS computed.

The equilibria are found without the simulator: at rest the passive shoulder needs no gravity
torque, ∂V/∂x1 = 0, which puts x1 on a curve of x2 (the combined centre of mass above or below the
shoulder), and the elbow needs u(x) = ∂V/∂x2; the roots of that one function of x2 along the
curve (bracketed on a fine grid, refined by brentq) are every equilibrium of a sheet of angles,
each confirmed by the closed loop's field F(x*) = 0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, root

from qtoolkit.control.registry import ControllerChoice, closed_loop_field, make_controller
from qtoolkit.core.conventions import PAPER_HANGING, wrap_paper_angles
from qtoolkit.core.numerics import central_difference_jacobian
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.robots.registry import named_plant, plant_from_params
from qtoolkit.sim.metrics import UPRIGHT_BALL, summarize_run
from qtoolkit.sim.outcomes import (
    LINEAR_RADIUS, OFFSET_RADIUS, OUTCOME_CLASSES, PREDICTION_STEP, REST_TOLERANCE, approach_to_upright,
    classify_outcome, linear_entry_times, outcome_codes,
)
from qtoolkit.sim.simulation import simulate_closed_loop

TABLE1 = AcrobotParams.table1()
HANGING = tuple(float(value) for value in np.asarray(PAPER_HANGING).reshape(-1))
#: The paper's horizon [s].
DURATION = 30.0
#: Grid points of x2 over one turn for bracketing the equilibria: neighbouring roots of the
#: elbow balance are tenths of a radian apart, the grid 3e-4 rad.
BALANCE_GRID = 20001
#: A bracketed root is an equilibrium when the closed loop's field there is below this [rad/s²]
#: (brentq to 1e-14 leaves ~1e-12; a bracket across the wrapped law's jump at ±π leaves ~10).
EQUILIBRIUM_RESIDUAL = 1e-8
#: Sheets of the unwrapped law searched: (x1, x2) + 2π (n1, n2) with |n1| ≤ 5, |n2| ≤ 10. The law
#: is not 2π-periodic; its equilibria off the upright's sheet lie on sheets n2 = −2 n1 and move
#: away from the upright as |n1| grows (1.81, 2.25, 2.48 rad for |n1| = 1, 2, 3).
SHEETS_X1, SHEETS_X2 = range(-5, 6), range(-10, 11)
#: Relative step of the central-difference Jacobians [-] (as qtoolkit.studies.batch.doa).
JACOBIAN_STEP = 1e-6
#: Drake's plant and the toolkit's numpy model of the same parameters agree to rounding; their
#: fields at one state differ by less than this [rad/s²] (measured 1e-13).
MODEL_AGREEMENT = 1e-9


def _simulate(plant, x0, *, duration=DURATION, design=TABLE1, angles="unwrapped", **options):
    # Drake's RK5 at the default accuracy: far fewer steps than RK3 (as the report's runs).
    options.setdefault("integrator", "runge_kutta5")
    controller = make_controller(ControllerChoice.quotient(angles), design)
    run = simulate_closed_loop(plant=plant, controller=controller, x0_paper=x0, duration=duration, **options)
    return run, summarize_run(run), controller


def _equilibria(params: AcrobotParams, controller, sheets_x1, sheets_x2) -> list[np.ndarray]:
    """Every closed-loop equilibrium on the given sheets (module docstring)."""
    model = AcrobotModel(params)
    field = closed_loop_field(controller, params)
    constants = params.lumped_constants()
    grid = np.linspace(-math.pi, math.pi, BALANCE_GRID)

    def on_curve(x2, branch, n1, n2):
        # ∂V/∂x1 = −g (c4 sin x1 + c5 sin(x1 + x2)) = 0, solved for x1 (two branches, π apart).
        x1 = np.arctan2(-constants.c5 * np.sin(x2), constants.c4 + constants.c5 * np.cos(x2)) + branch
        x2 = np.asarray(x2, dtype=float)
        return np.stack([x1 + 2 * math.pi * n1, x2 + 2 * math.pi * n2, 0 * x2, 0 * x2], axis=-1)

    def elbow_balance(states):
        return controller.torque_paper(states) - model.gravity(states[..., :2])[..., 1]

    found = []
    for branch in (0.0, math.pi):
        curve = on_curve(grid, branch, 0, 0)
        assert np.max(np.abs(model.gravity(curve[:, :2])[:, 0])) < 1e-12, "x1 is on the shoulder's balance curve"
        for n1 in sheets_x1:
            for n2 in sheets_x2:
                values = elbow_balance(on_curve(grid, branch, n1, n2))
                for index in np.flatnonzero(values[:-1] * values[1:] < 0):
                    x2 = brentq(lambda s, b=branch, i=n1, j=n2: float(elbow_balance(on_curve(s, b, i, j))),
                                grid[index], grid[index + 1], xtol=1e-14)
                    state = on_curve(x2, branch, n1, n2)
                    if np.linalg.norm(field(state)) < EQUILIBRIUM_RESIDUAL:
                        found.append(state)
    return found


def _configuration_distance(state) -> float:
    return float(np.linalg.norm(wrap_paper_angles(state)[:2]))


def _stable(field, state) -> bool:
    return bool(np.max(np.linalg.eigvals(central_difference_jacobian(field, state, step=JACOBIAN_STEP,
                                                                      relative=True)).real) < 0)


def _check_equilibrium_outcome(run, summary, controller, plant_params, equilibrium):
    """The run's offset and holding torque against an equilibrium x* computed independently.

    Tolerances from the run's own rest: to first order x_end − x* = J⁻¹ F(x_end), J the field's
    Jacobian at x*, so |x_end − x*| ≤ ‖J⁻¹‖₂ ‖F(x_end)‖; twice that covers the second-order rest,
    plus the agreement of Drake's plant and the numpy model. The torque moves by at most ‖∇u‖ times
    the same distance.
    """
    field = closed_loop_field(controller, plant_params)
    jacobian = central_difference_jacobian(field, equilibrium, step=JACOBIAN_STEP, relative=True)
    rest = np.linalg.norm(run.extras["final_rate"])
    assert rest <= 2 * REST_TOLERANCE, "the run ends at rest"
    distance = 2 * np.linalg.norm(np.linalg.inv(jacobian), ord=2) * (rest + MODEL_AGREEMENT)
    gradient = central_difference_jacobian(lambda x: np.atleast_1d(controller.torque_paper(x)), equilibrium,
                                           step=JACOBIAN_STEP, relative=True)
    wrapped = wrap_paper_angles(equilibrium)
    np.testing.assert_allclose(summary.outcome.offset, wrapped[:2], rtol=0, atol=distance)
    assert summary.outcome.holding_torque == pytest.approx(float(controller.torque_paper(equilibrium)), rel=0,
                                                           abs=np.linalg.norm(gradient) * distance + MODEL_AGREEMENT)


def test_upright_from_hanging_table1():
    run, summary, _ = _simulate(plant_from_params(TABLE1, name="table1"), HANGING)
    assert run.status == "ok"
    assert summary.converged and summary.outcome.name == "upright"
    assert summary.outcome.offset is None and summary.outcome.approach is None
    assert summary.as_dict()["outcome"]["class"] == "upright"


def test_offset_equilibrium_m2_scaled_by_0_99():
    """The plant's m2 × 0.99, the law designed on Table I: the upright is unstable on this plant,
    and the run from hanging comes to rest at a nearby equilibrium the law holds."""
    plant_params = TABLE1.replace(m2=0.99 * TABLE1.m2)
    run, summary, controller = _simulate(plant_from_params(plant_params, name="m2 × 0.99"), HANGING)
    assert summary.outcome.name == "offset_equilibrium", summary.outcome.describe()
    field = closed_loop_field(controller, plant_params)
    assert not _stable(field, np.zeros(4)), "the upright is unstable on the mismatched plant"
    solution = root(field, run.x[-1], method="hybr", options={"xtol": 1e-13})
    assert np.linalg.norm(field(solution.x)) < EQUILIBRIUM_RESIDUAL
    assert _stable(field, solution.x)
    assert UPRIGHT_BALL < _configuration_distance(solution.x) < OFFSET_RADIUS
    _check_equilibrium_outcome(run, summary, controller, plant_params, solution.x)
    assert "offset equilibrium" in summary.outcome.describe()


@pytest.fixture(scope="module")
def spurious_start():
    """A start at rest from which the batch simulator's unwrapped runs end at a spurious
    equilibrium, and that equilibrium (the DoA study's own root finding)."""
    from qtoolkit.studies.batch.doa import StateSlice, doa_map

    doa = doa_map(controller=ControllerChoice.quotient("unwrapped"), state_slice=StateSlice.angles(10), params=TABLE1)
    assert doa.equilibria, "the 10 × 10 map has runs ending at spurious equilibria"
    index = int(np.flatnonzero(doa.ended_at == 0)[0])
    return doa.slice.states()[index], doa.equilibria[0].state


def test_spurious_equilibrium(spurious_start):
    start, equilibrium = spurious_start
    run, summary, controller = _simulate(plant_from_params(TABLE1, name="table1"), start)
    assert summary.outcome.name == "spurious_equilibrium", summary.outcome.describe()
    assert _configuration_distance(equilibrium) > OFFSET_RADIUS
    np.testing.assert_allclose(run.x[-1][:2], equilibrium[:2], rtol=0, atol=1e-2)  # the same sheet
    _check_equilibrium_outcome(run, summary, controller, TABLE1, equilibrium)


def test_still_approaching_on_drakes_damped_plant():
    """Drake's default acrobot (damping 0.1), 30 s from hanging: still moving, approaching; the
    estimated entry against a 100-s run by another integrator (the batch RK4, h = 1 ms).

    Tolerance: the prediction propagates the linearisation at the upright from the final state
    and neglects terms of relative size about the final distance r = ‖x_end‖. A relative error r
    of the predicted distance near the ball moves its last crossing by about r/ω, ω the slow
    mode's angular frequency (the distance's rate there is about ω times the ball).
    """
    from qtoolkit.studies.batch.simulator import IntegrationSettings, choice_problem, simulate

    plant = named_plant("drake")
    run, summary, _ = _simulate(plant, HANGING, design=plant.params)
    outcome = summary.outcome
    assert not summary.converged and outcome.name == "no_equilibrium"
    approach = outcome.approach
    assert approach is not None and approach.decaying and approach.amplitude <= LINEAR_RADIUS
    assert approach.estimated_entry_time > run.t[-1]
    long = simulate(choice_problem(ControllerChoice.quotient("unwrapped"), design=plant.params,
                                   initial_states=np.array([HANGING]),
                                   settings=IntegrationSettings(step=1e-3, duration=100.0, settle_ball=0.0)),
                    threads=1)
    assert long.converged[0], "the 100-s run converges"
    eigenvalues = np.linalg.eigvals(np.asarray(run.extras["upright_jacobian"]))
    slow = eigenvalues[np.argmax(eigenvalues.real)]
    tolerance = np.linalg.norm(wrap_paper_angles(run.x[-1])) / abs(slow.imag)
    assert approach.estimated_entry_time == pytest.approx(long.time_to_upright[0], abs=tolerance)
    assert f"{approach.estimated_entry_time:.3g} s" in outcome.describe()


def test_diverged():
    # An explicit Euler step of 10 ms cannot follow the swing-up's torque spike.
    run, summary, _ = _simulate(plant_from_params(TABLE1, name="table1"), HANGING, duration=5.0,
                                integrator="explicit_euler")
    assert run.status == "diverged"
    assert summary.outcome.name == "diverged" and summary.outcome.describe() == "diverged"


def test_offset_radius_separates_model_error_offsets_from_the_nominal_spurious_equilibria():
    """OFFSET_RADIUS is at most half the distance to the nearest other equilibrium of the nominal
    closed loop (Table I, both angle treatments), so an offset is nearer the upright than any."""
    distances = []
    for angles, sheets in (("unwrapped", (SHEETS_X1, SHEETS_X2)), ("wrapped", ([0], [0]))):
        controller = make_controller(ControllerChoice.quotient(angles), TABLE1)
        distances += [_configuration_distance(state) for state in _equilibria(TABLE1, controller, *sheets)
                      if _configuration_distance(state) > UPRIGHT_BALL]
    assert distances, "the nominal unwrapped law has spurious equilibria"
    assert 2 * OFFSET_RADIUS <= min(distances)


@pytest.mark.parametrize("name, scale, inside", [
    ("m2", 0.99, True), ("m2", 0.98, True), ("m1", 0.98, True), ("lc1", 0.98, True), ("m2", 0.95, False),
])
def test_model_error_offsets(name, scale, inside):
    """The comment of OFFSET_RADIUS: a model error that destabilises the upright leaves a stable
    equilibrium nearby; 1–2 % errors put it inside OFFSET_RADIUS, 5 % in m2 outside."""
    plant_params = TABLE1.replace(**{name: scale * getattr(TABLE1, name)})
    controller = make_controller(ControllerChoice.quotient("unwrapped"), TABLE1)
    field = closed_loop_field(controller, plant_params)
    assert not _stable(field, np.zeros(4))
    stable = [state for state in _equilibria(plant_params, controller, [0], [0])
              if _configuration_distance(state) > UPRIGHT_BALL and _stable(field, state)]
    nearest = min(_configuration_distance(state) for state in stable)
    assert (nearest < OFFSET_RADIUS) is inside


# -- the classification rules and the prediction on constructed data ----------------------------------------


def test_outcome_codes_rules():
    states = np.array([[0.0, 0, 0, 0], [0.3, -0.2, 0, 0], [2.0, 1.0, 0, 0], [0.3, 0.2, 0.5, 0], [np.nan, 0, 0, 0],
                       [0.3, -0.2, 0, 0], [0.3, -0.2, 0, 0]])
    accelerations = np.zeros((len(states), 2))
    accelerations[6] = 10 * REST_TOLERANCE  # not at rest: still accelerating
    codes = outcome_codes(converged=[True, False, False, False, False, False, False],
                          diverged=[False, False, False, False, False, True, False], final_states=states,
                          final_accelerations=accelerations)
    assert [OUTCOME_CLASSES[code] for code in codes] == [
        "upright", "offset_equilibrium", "spurious_equilibrium", "no_equilibrium", "diverged", "diverged",
        "no_equilibrium"]


def test_classify_outcome_wraps_the_offset():
    outcome = classify_outcome(converged=False, diverged=False, final_state=[0.2 + 2 * math.pi, -0.1 - 4 * math.pi, 0, 0],
                               final_acceleration=[0, 0], final_torque=-1.5)
    assert outcome.name == "offset_equilibrium" and outcome.holding_torque == -1.5
    np.testing.assert_allclose(outcome.offset, [0.2, -0.1], rtol=0, atol=1e-12)


def predicted_entry_delay(jacobian, start, *, ball):
    """One run's prediction, as approach_to_upright makes it (inf when beyond what it covers)."""
    delay = linear_entry_times(jacobian, np.asarray(start)[None, :], ball=ball, max_step=PREDICTION_STEP)[1][0]
    return float(delay) if np.isfinite(delay) else math.inf


def test_predicted_entry_delay_of_a_pure_decay():
    # ẋ = −σ x: ‖x(t)‖ = ‖x0‖ e^{−σ t} is inside the ball from ln(‖x0‖/ball)/σ on, to one step.
    rate, start, ball = 0.5, np.array([0.3, 0.4, 0.0, 0.0]), 0.1
    expected = math.log(0.5 / ball) / rate
    assert predicted_entry_delay(-rate * np.eye(4), start, ball=ball) == pytest.approx(expected, abs=0.011)
    assert predicted_entry_delay(-rate * np.eye(4), start / 10, ball=ball) == 0.0
    assert predicted_entry_delay(-1e-6 * np.eye(4), start, ball=ball) == math.inf  # beyond the horizon


def test_predicted_entry_delay_of_an_oscillation_against_sampling():
    # A lightly damped oscillator coupled to a fast mode: the last exit from the ball sampled
    # directly from exp(J t) on a 1-ms grid over 60 s agrees with the prediction to its 10-ms step.
    from scipy.linalg import expm

    jacobian = np.array([[-0.05, 0.8, 0, 0], [-0.8, -0.05, 0, 0], [0.3, 0, -3.0, 0], [0, 0.2, 0, -2.0]])
    start = np.array([0.3, 0.0, 0.1, -0.2])
    times = np.arange(0.0, 60.0, 1e-3)
    step = expm(jacobian * 1e-3)
    states = np.empty((len(times), 4))
    states[0] = start
    for k in range(1, len(times)):
        states[k] = step @ states[k - 1]
    outside = np.flatnonzero(np.linalg.norm(states, axis=1) > UPRIGHT_BALL)
    assert predicted_entry_delay(jacobian, start, ball=UPRIGHT_BALL) == pytest.approx(times[outside[-1]], abs=0.011)


def test_not_approaching_when_far_or_unstable():
    t = np.linspace(0.0, 10.0, 1001)
    swinging = np.column_stack([2.0 * np.sin(t), np.zeros_like(t), 2.0 * np.cos(t), np.zeros_like(t)])
    stable = -np.eye(4)
    far = approach_to_upright(t, swinging, jacobian=stable, ball=UPRIGHT_BALL)
    assert not far.decaying and math.isnan(far.estimated_entry_time) and "not approaching" in far.describe()
    near = 0.01 * swinging
    unstable = approach_to_upright(t, near, jacobian=np.diag([0.1, -1, -1, -1]), ball=UPRIGHT_BALL)
    assert not unstable.decaying and "not exponentially stable" in unstable.describe()
    # Inside the ball at the end and staying there: the entry is when the log last came in.
    settling = approach_to_upright(t, near, jacobian=stable, ball=UPRIGHT_BALL)
    assert settling.decaying and settling.estimated_entry_time == t[0]

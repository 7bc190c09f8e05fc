"""A derivation's controller in closed loop (qtoolkit.sim.derivation_closed_loop).

The sympy → Drake conversion against sympy itself; on the bundled pendubot and cart-pole with an
LQR gain designed here, the symbolic and leaf controllers against each other, the Drake diagram
against scipy on Pinocchio, ∫u² against a trapezoid, the saturation, the linearisation against
central differences; diverging runs reported, not raised.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.linalg import solve_continuous_are

from qtoolkit.core.conventions import DerivationJointMap
from qtoolkit.core.errors import InputError
from qtoolkit.robots.joint_space import ChainRobot
from qtoolkit.sim.derivation_closed_loop import (
    ClosedLoopSpec, linearize_closed_loop, linearize_open_loop, pinocchio_closed_loop, scipy_closed_loop,
    simulate_closed_loop,
)
from qtoolkit.model.drake_expressions import sympy_to_drake

URDF = Path(__file__).resolve().parents[1] / "urdf"
GRAVITY = 9.81  # m/s², the bundled robots' files
#: Simulated time [s] of the converging runs. The pendubot's slowest closed-loop pole is at
#: −2.15/s: 10 s takes its 0.1 rad start to ~1e-10 of the upright. The cart-pole's slowest pair
#: is at −0.81 ± 0.50i/s, so it gets twice as long (e^(−16) · 0.2 ≈ 2e-8).
DURATION = 10.0
CARTPOLE_DURATION = 20.0
#: The two Drake controllers run the same integrator on the same law; only the rounding of the
#: law's evaluation (Drake's expression tree against lambdify's code) differs, ~1e-15 per step,
#: and the run converges, so the finals agree far below this [rad, rad/s].
MODES_AGREE = 1e-8
#: Drake (runge_kutta3, accuracy 1e-9) and scipy (DOP853, 1e-10) on different dynamics engines:
#: each final is within its integrator's tolerance of the attracting upright [rad, rad/s].
ENGINES_AGREE = 1e-6
#: A converged run's distance from the upright [rad, m, rad/s, m/s] (see DURATION).
CONVERGED = 1e-6
#: Peaks are maxima over samples (Drake's steps; scipy's steps and 16 dense points inside each),
#: ~1e-3 s apart near the maximum: a sampled maximum misses the true one by ~½·|ẍ|·δt², which is
#: ~1e-6 relative here, so the two peaks agree to this, not to the trajectories' 1e-8.
PEAK_AGREE = 1e-4
#: The trapezoid of u² over every Drake step (steps ≤ 0.01 s, ~2e-4 s where u varies fastest)
#: against the integrated ∫u² state: trapezoid error ~h²·(u²)'' ≪ 1e-4 relative.
EFFORT_AGREE = 1e-4
#: Central differences of the Pinocchio closed loop [1/s, 1/s²]: step 1e-5 leaves truncation
#: ~1e-10·|f'''| and rounding ~1e-16·|f|/1e-5, far below this for entries up to ~1e3.
JACOBIAN_AGREE = 1e-6
FINITE_DIFFERENCE_STEP = 1e-5
#: The bound [rad, rad/s] at which the destabilised runs are declared diverged: well outside the
#: linear regime, reached within a second, so the test stays fast.
TEST_DIVERGENCE_BOUND = 20.0


# -- the robots, their coordinates and an LQR gain designed here ------------------------------------


def _lqr_law(spec_without_control: ClosedLoopSpec, upright: np.ndarray) -> tuple[np.ndarray, sp.Expr]:
    """K of u = −K (x − upright) for Q = I, R = 1 on the Drake linearisation at the upright."""
    a, b = linearize_open_loop(spec_without_control, upright)
    gain = (b.T @ solve_continuous_are(a, b, np.eye(len(upright)), np.eye(1))).ravel()
    symbols = (*spec_without_control.q, *spec_without_control.v)
    law = -sum(sp.Float(k) * (symbol - sp.nsimplify(target)) for k, symbol, target in zip(gain, symbols, upright))
    return gain, law


class _Case:
    def __init__(self, urdf: str, joint_map: DerivationJointMap, names: str, upright, start) -> None:
        self.robot = ChainRobot.from_urdf(URDF / urdf, gravity=GRAVITY)
        self.joint_map = joint_map
        symbols = sp.symbols(names)
        self.q, self.v = tuple(symbols[:2]), tuple(symbols[2:])
        self.upright = np.asarray(upright, dtype=float)
        self.start = np.asarray(start, dtype=float)
        self.gain, self.law = _lqr_law(self.spec(sp.Integer(0)), self.upright)

    def spec(self, control, **options) -> ClosedLoopSpec:
        return ClosedLoopSpec(self.robot, self.joint_map, 1.0, self.q, self.v, control, **options)


@pytest.fixture(scope="module")
def pendubot() -> _Case:
    # q1 from the horizontal: shoulder = q1 − π/2, elbow = q2; upright at q = (π/2, 0).
    return _Case("pendubot_table1.urdf", DerivationJointMap.diagonal((1, 1), (-np.pi / 2, 0)), "q1 q2 dq1 dq2",
                 (np.pi / 2, 0, 0, 0), (np.pi / 2 + 0.1, -0.1, 0, 0))


@pytest.fixture(scope="module")
def cartpole() -> _Case:
    # Tedrake's θ from the downward vertical: cart = x, pole = π − θ; upright at θ = π.
    return _Case("cartpole.urdf", DerivationJointMap.diagonal((1, -1), (0, np.pi)), "x theta xdot thetadot",
                 (0, np.pi, 0, 0), (0.2, np.pi - 0.1, 0, 0))


@pytest.fixture(scope="module")
def pendubot_runs(pendubot: _Case) -> dict:
    spec = pendubot.spec(pendubot.law)
    return {mode: simulate_closed_loop(spec, pendubot.start, DURATION, mode=mode) for mode in ("symbolic", "leaf")} | {
        "scipy": scipy_closed_loop(spec, pendubot.start, DURATION)}


# -- sympy → Drake ---------------------------------------------------------------------------------


def test_sympy_to_drake_agrees_with_sympy_on_a_mixed_expression() -> None:
    from pydrake import symbolic

    a, b = sp.symbols("a b")
    expression = (sp.sin(a) * sp.cos(b) + sp.tan(a / 3) ** 2 - sp.asin(a / 2) + sp.acos(b / 3) + sp.atan(a * b)
                  + sp.atan2(b, -a) + sp.sinh(a) - sp.cosh(b / 2) + sp.tanh(a - b) + sp.exp(-a) * sp.log(b + 2)
                  + sp.sqrt(b + 1) + sp.Abs(a - 2 * b) + sp.pi * sp.E / 7 + sp.Rational(3, 8) * a ** -2
                  + b ** sp.Float(1.5))
    variable_a, variable_b = symbolic.Variable("a"), symbolic.Variable("b")
    converted = sympy_to_drake(expression, {a: variable_a, b: variable_b})
    point = {a: 0.7, b: 0.4}
    expected = float(expression.subs(point).evalf(30))
    value = converted.Evaluate({variable_a: 0.7, variable_b: 0.4})
    # Both evaluate the same tree in double precision (sympy's at 30 digits): rounding, ~1e-15.
    assert value == pytest.approx(expected, rel=1e-13, abs=1e-13)


_A = sp.Symbol("a")
_B = sp.Symbol("b")


@pytest.mark.parametrize("expression", [
    sp.Piecewise((_A ** 2, (_A > 0.2) & (_B <= 0.5)), (-_B, (_A < -1) | ~(_B >= 0)), (_A + _B, True)),
    sp.Min(_A, 0.3 * _B, evaluate=False) + sp.Max(_A, _B, 0.1, evaluate=False),
    _A + 2 * sp.pi * sp.floor((sp.pi - _A) / (2 * sp.pi)) + sp.ceiling(3 * _B),
], ids=["piecewise", "min_max", "floor_ceiling"])
@pytest.mark.parametrize("point", [(0.7, 0.4), (-1.5, -0.2), (0.1, 0.9), (7.3, 2.2), (-4.0, 0.5)])
def test_sympy_to_drake_converts_the_switching_nodes(expression, point) -> None:
    from pydrake import symbolic

    variable_a, variable_b = symbolic.Variable("a"), symbolic.Variable("b")
    converted = sympy_to_drake(expression, {_A: variable_a, _B: variable_b})
    expected = float(expression.subs({_A: point[0], _B: point[1]}).evalf(30))
    # The same branches and floors, the arithmetic in double precision: rounding only.
    assert converted.Evaluate({variable_a: point[0], variable_b: point[1]}) == pytest.approx(expected, rel=1e-14, abs=1e-14)


@pytest.mark.parametrize("expression", [
    sp.Function("f")(sp.Symbol("a")), sp.Piecewise((1, sp.Symbol("a") > 0)), sp.sign(sp.Symbol("a")),
    sp.Piecewise((1, sp.Eq(sp.Symbol("a"), 0)), (0, True)),
    sp.I * sp.Symbol("a"), sp.oo * sp.Symbol("a"), sp.Symbol("unknown") + sp.Symbol("a"),
], ids=["undefined_function", "piecewise_without_otherwise", "sign", "equality", "imaginary", "infinite", "unknown_symbol"])
def test_sympy_to_drake_refuses_an_unsupported_node(expression) -> None:
    from pydrake import symbolic

    with pytest.raises(ValueError, match="cannot convert|not finite|not one of|last branch"):
        sympy_to_drake(expression, {sp.Symbol("a"): symbolic.Variable("a")})


# -- the pendubot under LQR ------------------------------------------------------------------------


def test_symbolic_and_leaf_controllers_give_the_same_trajectory(pendubot_runs: dict) -> None:
    symbolic_run, leaf_run = pendubot_runs["symbolic"], pendubot_runs["leaf"]
    assert (symbolic_run.mode, leaf_run.mode) == ("symbolic", "leaf")
    assert not symbolic_run.diverged and not leaf_run.diverged
    np.testing.assert_allclose(symbolic_run.final_state, leaf_run.final_state, rtol=0, atol=MODES_AGREE)
    assert symbolic_run.times[-1] == pytest.approx(DURATION, abs=1e-12)


def test_drake_and_scipy_on_pinocchio_agree_and_converge_to_the_upright(pendubot: _Case, pendubot_runs: dict) -> None:
    drake, scipy_run = pendubot_runs["symbolic"], pendubot_runs["scipy"]
    assert not scipy_run.diverged, scipy_run.message
    np.testing.assert_allclose(drake.final_state, scipy_run.final_state, rtol=0, atol=ENGINES_AGREE)
    np.testing.assert_allclose(drake.final_state, pendubot.upright, rtol=0, atol=CONVERGED)
    # Both integrate ∫u² as a state to their tolerances (~1e-9 relative).
    assert drake.integral_u_squared == pytest.approx(scipy_run.integral_u_squared, rel=ENGINES_AGREE)


def test_drake_follows_scipy_at_every_step(pendubot_runs: dict) -> None:
    drake, scipy_run = pendubot_runs["symbolic"], pendubot_runs["scipy"]
    deviation = np.abs(scipy_run.dense(drake.times).T - drake.states).max()
    assert deviation < ENGINES_AGREE  # the whole trajectory, not only where it settles (measured ~1e-8)
    # Peaks over Drake's 5000 steps against scipy's steps and dense output between them.
    assert drake.peak_abs_u == pytest.approx(scipy_run.peak_abs_u, rel=PEAK_AGREE)
    np.testing.assert_allclose(drake.peak_abs_rates, scipy_run.peak_abs_rates, rtol=PEAK_AGREE, atol=0)


@pytest.mark.parametrize("mode", ["symbolic", "leaf"])
def test_integral_of_u_squared_is_the_integral_of_the_recorded_u(pendubot_runs: dict, mode: str) -> None:
    run = pendubot_runs[mode]
    assert run.steps == len(run.times) - 1  # one record per step, plus the initial state
    assert np.all(np.diff(run.times) > 0)
    trapezoid = np.trapezoid(run.inputs ** 2, run.times)
    assert run.integral_u_squared == pytest.approx(trapezoid, rel=EFFORT_AGREE)
    np.testing.assert_array_equal(run.peak_abs_rates, np.abs(run.states[:, 2:]).max(axis=0))


@pytest.mark.parametrize("engine", ["symbolic", "leaf", "scipy"])
def test_a_torque_limit_saturates_the_input(pendubot: _Case, pendubot_runs: dict, engine: str) -> None:
    # 5 % below the unlimited run's peak: it binds for ~0.1 s and the arm still balances (at 10 % it falls).
    limit = 0.95 * pendubot_runs["symbolic"].peak_abs_u
    spec = pendubot.spec(pendubot.law, torque_limit=limit)
    run = (scipy_closed_loop(spec, pendubot.start, DURATION) if engine == "scipy"
           else simulate_closed_loop(spec, pendubot.start, DURATION, mode=engine))
    assert run.peak_abs_u == limit  # min/max return the limit itself, bit for bit
    assert np.all(np.abs(run.inputs) <= limit)
    np.testing.assert_allclose(run.final_state, pendubot.upright, rtol=0, atol=CONVERGED)


# -- linearisation ---------------------------------------------------------------------------------


def _central_differences(xdot, at: np.ndarray) -> np.ndarray:
    columns = []
    for step in np.eye(len(at)) * FINITE_DIFFERENCE_STEP:
        columns.append((xdot(at + step) - xdot(at - step)) / (2 * FINITE_DIFFERENCE_STEP))
    return np.column_stack(columns)


@pytest.mark.parametrize("mode", ["symbolic", "leaf", "python"])
@pytest.mark.parametrize("where", ["upright", "away"])
def test_linearization_matches_central_differences_of_pinocchio(pendubot: _Case, mode: str, where: str) -> None:
    at = pendubot.upright if where == "upright" else pendubot.upright + np.array([0.3, -0.2, 0.5, -0.4])
    spec = pendubot.spec(pendubot.law)
    if mode == "python":
        gain, upright = pendubot.gain, pendubot.upright
        spec = pendubot.spec(None, python_control=lambda q, v: -float(gain @ (np.concatenate([q, v]) - upright)))
    jacobian = linearize_closed_loop(spec, at, mode="leaf" if mode == "python" else mode)
    xdot, _ = pinocchio_closed_loop(pendubot.spec(pendubot.law))
    np.testing.assert_allclose(jacobian, _central_differences(xdot, at), rtol=JACOBIAN_AGREE, atol=JACOBIAN_AGREE)
    if where == "upright":
        assert np.all(np.linalg.eigvals(jacobian).real < 0)


def test_open_loop_linearization_matches_pinocchio(pendubot: _Case) -> None:
    at = pendubot.upright + np.array([0.2, 0.1, -0.3, 0.4])
    a, b = linearize_open_loop(pendubot.spec(sp.Integer(0)), at)
    without, _ = pinocchio_closed_loop(pendubot.spec(sp.Integer(0)))
    with_unit, _ = pinocchio_closed_loop(pendubot.spec(sp.Integer(1)))
    np.testing.assert_allclose(a, _central_differences(without, at), rtol=JACOBIAN_AGREE, atol=JACOBIAN_AGREE)
    # ẋ is affine in u: one unit of u adds exactly B (to rounding).
    np.testing.assert_allclose(b.ravel(), with_unit(at) - without(at), rtol=1e-12, atol=1e-12)


# -- the cart-pole ---------------------------------------------------------------------------------


def test_cartpole_runs_in_both_modes_and_balances(cartpole: _Case) -> None:
    spec = cartpole.spec(cartpole.law)
    runs = {mode: simulate_closed_loop(spec, cartpole.start, CARTPOLE_DURATION, mode=mode)
            for mode in ("symbolic", "leaf")}
    assert not any(run.diverged for run in runs.values())
    np.testing.assert_allclose(runs["symbolic"].final_state, runs["leaf"].final_state, rtol=0, atol=MODES_AGREE)
    np.testing.assert_allclose(runs["symbolic"].final_state, cartpole.upright, rtol=0, atol=CONVERGED)
    reference = scipy_closed_loop(spec, cartpole.start, CARTPOLE_DURATION)
    np.testing.assert_allclose(runs["symbolic"].final_state, reference.final_state, rtol=0, atol=ENGINES_AGREE)


# -- runs that fail ----------------------------------------------------------------------------------


@pytest.mark.parametrize("engine", ["symbolic", "leaf", "scipy"])
def test_a_destabilising_gain_diverges_with_partial_figures(pendubot: _Case, engine: str) -> None:
    spec = pendubot.spec(50 * (pendubot.q[0] - sp.pi / 2))  # positive feedback on the shoulder angle
    options = {"divergence_bound": TEST_DIVERGENCE_BOUND}
    run = (scipy_closed_loop(spec, pendubot.start, DURATION, **options) if engine == "scipy"
           else simulate_closed_loop(spec, pendubot.start, DURATION, mode=engine, **options))
    assert run.diverged and "left" in run.message
    assert 1 < len(run.times) and run.times[-1] < DURATION
    assert np.max(np.abs(run.final_state)) >= TEST_DIVERGENCE_BOUND * (1 - 1e-9)  # the event stops on the bound
    assert np.isfinite(run.integral_u_squared) and run.integral_u_squared > 0 and np.isfinite(run.peak_abs_u)


@pytest.mark.parametrize("engine", ["drake", "scipy"])
def test_a_controller_returning_nan_stops_the_run(pendubot: _Case, engine: str) -> None:
    upright = pendubot.upright[0]
    # With a torque limit, which must not clip the NaN into −limit (min/max would).
    spec = pendubot.spec(None, python_control=lambda q, v: float("nan") if abs(q[0] - upright) > 0.3 else 0.0,
                         torque_limit=5.0)
    run = (scipy_closed_loop(spec, pendubot.start, DURATION) if engine == "scipy"
           else simulate_closed_loop(spec, pendubot.start, DURATION))
    assert run.diverged and run.times[-1] < DURATION
    assert abs(run.final_state[0] - upright) > 0.25  # it fell freely (u = 0) until u became NaN
    assert run.peak_abs_u == 0.0


@pytest.mark.parametrize("engine", ["drake", "scipy"])
def test_a_controller_that_is_nan_at_the_start_stops_at_once(pendubot: _Case, engine: str) -> None:
    spec = pendubot.spec(None, python_control=lambda q, v: float("nan"))
    run = (scipy_closed_loop if engine == "scipy" else simulate_closed_loop)(spec, pendubot.start, DURATION)
    assert run.diverged and "non-finite" in run.message
    np.testing.assert_array_equal(run.times, [0.0])
    np.testing.assert_array_equal(run.final_state, pendubot.start)


@pytest.mark.parametrize("mode", ["symbolic", "leaf"])
def test_an_expression_leaving_its_domain_stops_the_run(pendubot: _Case, mode: str) -> None:
    spec = pendubot.spec(sp.sqrt(sp.Rational(3, 10) - (pendubot.q[0] - sp.pi / 2)))  # real while q1 − π/2 < 0.3
    run = simulate_closed_loop(spec, pendubot.start, DURATION, mode=mode)
    assert run.diverged and run.times[-1] < DURATION


def test_a_python_controller_that_raises_is_bad_input(pendubot: _Case) -> None:
    def broken(q, v):
        raise ZeroDivisionError("division by zero")

    with pytest.raises(InputError, match="python controller failed.*ZeroDivisionError"):
        simulate_closed_loop(pendubot.spec(None, python_control=broken), pendubot.start, 1.0)


@pytest.mark.parametrize("options, match", [
    ({"control": None}, "exactly one"),
    ({"python_control": lambda q, v: 0.0}, "exactly one"),
    ({"control": sp.Symbol("k1") * sp.Symbol("q1")}, "still contains k1"),
    ({"sigma": 0.5}, "sigma"),
    ({"torque_limit": -1.0}, "torque_limit"),
])
def test_a_bad_spec_is_refused(pendubot: _Case, options: dict, match: str) -> None:
    fields = {"robot": pendubot.robot, "joint_map": pendubot.joint_map, "sigma": 1.0, "q": pendubot.q,
              "v": pendubot.v, "control": pendubot.law} | options
    with pytest.raises(InputError, match=match):
        ClosedLoopSpec(**fields)


def test_a_bad_initial_state_is_refused(pendubot: _Case) -> None:
    with pytest.raises(InputError, match="4 finite numbers"):
        simulate_closed_loop(pendubot.spec(pendubot.law), [0.0, 0.0, 0.0], 1.0)
    with pytest.raises(InputError, match="no expression for Drake"):
        simulate_closed_loop(pendubot.spec(None, python_control=lambda q, v: 0.0), pendubot.start, 1.0, mode="symbolic")

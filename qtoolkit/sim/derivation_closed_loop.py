r"""A derivation file's controller in closed loop with its robot: the Drake diagram, its runs, its
linearisation, and the independent scipy integration that cross-checks them.

The diagram (built by :func:`build_derivation_closed_loop`)::

    plant ──state s──▶ controller ──u (saturated)──▶ [σ e_k] ──τ──▶ plant
    (MultibodyPlant,                    │
     robot.path)                        └──▶ [∫u² dt] (one continuous state)

``plant`` is a continuous ``MultibodyPlant`` parsed from the robot's URDF
(:func:`qtoolkit.robots.drake_adapter.parse_into_plant`, gravity ``robot.gravity`` along −z, the
URDF's joint damping part of its dynamics). ``s`` is its whole state (positions, then velocities).
The controller converts s to the derivation's coordinates with the joint map
(:class:`qtoolkit.core.conventions.DerivationJointMap`: ``q = A⁻¹ (q_joint − o)``,
``v = A⁻¹ v_joint``), evaluates u(q, v), and clips it to ±``torque_limit`` with min/max.
``[σ e_k]`` is a ``MatrixGain`` putting σ u on the actuated joint k and zero elsewhere: into the
plant's actuation port when the URDF declares an actuator on that joint, otherwise into its
applied-generalized-force port. ``[∫u² dt]`` is one continuous state with ė = u² (a
``SymbolicVectorSystem`` fed by u, in both modes), so the control effort is
integrated by the same integrator as the robot, not summed over a log. The state holds
:data:`EFFORT_SCALE` · ∫u² dt: Drake's error control weighs every continuous state alike, and
unscaled, a torque spike of 3e4 N·m (the quotient law from hanging near t = 1.09 s) makes the
effort integral's local error, not the robot's, set the step — half a million steps without
getting past it. Scaled, it no longer steers the step, and its relative precision is unchanged.

The controller is one of

``symbolic``
    a ``SymbolicVectorSystem`` whose output is the sympy law converted by
    :func:`qtoolkit.model.drake_expressions.sympy_to_drake` (a tree walk, never strings): Drake
    evaluates it in C++, no Python runs per evaluation;
``leaf``
    a Python ``LeafSystem`` evaluating the same law compiled by :mod:`qtoolkit.model.codegen`
    (for ``float`` and ``AutoDiffXd``, so that ``Linearize`` differentiates through it), or a
    user's ``python_control`` callable (``float`` only).

Ports: controller input 0 ``plant_state`` (2n), output 0 ``u`` (1) [the input's unit: N·m or N],
direct feedthrough. A run records every integrator step through ``Simulator.set_monitor``.

:func:`scipy_closed_loop` integrates the same closed loop with scipy's ``solve_ivp`` on
Pinocchio's dynamics (:func:`pinocchio_closed_loop`): nothing of Drake's enters, so the two runs
agreeing is evidence about both.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from qtoolkit.core.conventions import DerivationJointMap
from qtoolkit.core.errors import InputError
from qtoolkit.model.codegen import compile_plain
from qtoolkit.model.drake_expressions import symbolic_function_system, sympy_to_drake
from qtoolkit.robots.joint_space import ChainRobot
from qtoolkit.sim.diagram import subsystem_state_indices
from qtoolkit.sim.reference import REFERENCE_METHOD, REFERENCE_TOLERANCE
from qtoolkit.sim.simulation import (
    DEFAULT_ACCURACY, DEFAULT_INTEGRATOR, DEFAULT_MAX_STEP, DIVERGENCE_BOUND, check_integrator, describe_integrator,
)

__all__ = [
    "CENTRAL_DIFFERENCE_STEP", "EFFORT_SCALE", "MAX_STEPS", "PEAK_SAMPLES_PER_STEP", "SCIPY_METHODS", "ClosedLoopRun", "ClosedLoopSpec",
    "DerivationClosedLoop", "DerivationLawController_",
    "build_derivation_closed_loop", "control_law", "linearize_closed_loop", "linearize_open_loop", "pinocchio_closed_loop",
    "scipy_closed_loop", "simulate_closed_loop",
]

Mode = Literal["auto", "symbolic", "leaf"]

#: The scipy methods :func:`scipy_closed_loop` accepts: explicit 8th-order Runge–Kutta and an
#: implicit Radau IIA, both unrelated to Drake's integrators.
SCIPY_METHODS = ("DOP853", "Radau")
#: Step [rad, m, rad/s, m/s] of the central differences of a ``python`` controller's u in
#: :func:`linearize_closed_loop`: truncation ~h² and rounding ~ε/h balance near 1e-5, leaving
#: errors ~1e-10 relative for a law that is smooth on the scale of a radian.
CENTRAL_DIFFERENCE_STEP = 1e-5
#: A run stops (diverged, figures kept) after this many integrator steps, or scipy after this many
#: right-hand-side evaluations: a settled 10 s run takes ~5000 Drake steps at the default accuracy,
#: so a run a hundred times that long is resolving a blow-up (rates growing without bound), not a
#: swing-up, and the cap keeps its time (~1 min) and memory (~100 MB) bounded.
MAX_STEPS = 500_000
#: Factor [1/(N²·m²)] on the effort state's rate (see the module docstring): at the largest torques
#: a run reaches (~1e4–1e5) the scaled rate stays below 1e-2, so its local errors are far below
#: the accuracies the robot's states are integrated to.
EFFORT_SCALE = 1e-12
#: Points of scipy's dense output inside each of its steps at which u and the rates are also
#: evaluated for the peaks: DOP853's steps are long (~0.02–0.7 s on a settling run), so the
#: peaks over the steps alone would miss a maximum between them.
PEAK_SAMPLES_PER_STEP = 16
#: ``Linearize`` refuses a point that is not an equilibrium unless its tolerance on |ẋ| lets it
#: through; the Jacobian is wanted wherever it is taken, so the check is switched off.
_NO_EQUILIBRIUM_CHECK = math.inf


# -- what is simulated ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ClosedLoopSpec:
    """A derivation's closed loop: the robot, the coordinates, and the control law.

    Attributes
    ----------
    robot : ChainRobot
        The URDF's chain (``robot.actuated`` is the joint u acts on, ``robot.gravity`` [m/s²]).
    joint_map : DerivationJointMap
        ``q_joint = A q + o``, ``v_joint = A v``.
    sigma : float
        ±1: the actuated joint's generalized force is τ_k = σ u.
    q, v : tuple of sympy symbols
        The derivation's coordinates and rates, n each, in the order of its state x = (q, v).
    control : sympy expression or None
        u(q, v) with every parameter and gain already substituted as a number.
    python_control : callable or None
        ``u(q, v) -> float`` with q, v arrays of n entries (the ``python`` controller form).
        Exactly one of ``control`` and ``python_control`` is given.
    torque_limit : float or None
        |u| ≤ torque_limit (u's unit, N·m or N), applied by clipping; None for none.
    """

    robot: ChainRobot
    joint_map: DerivationJointMap
    sigma: float
    q: tuple[sp.Symbol, ...]
    v: tuple[sp.Symbol, ...]
    control: sp.Expr | None
    python_control: Callable[[NDArray[np.float64], NDArray[np.float64]], float] | None = None
    torque_limit: float | None = None

    def __post_init__(self) -> None:
        n = self.robot.n
        if len(self.q) != n or len(self.v) != n:
            raise InputError(f"the derivation has {len(self.q)} coordinates and {len(self.v)} rates; the robot "
                             f"{self.robot.path.name} has {n} joints")
        if len(self.joint_map.offset) != n:
            raise InputError(f"the joint map has {len(self.joint_map.offset)} rows, the robot {n} joints")
        if self.sigma not in (1.0, -1.0):
            raise InputError(f"sigma must be +1 or -1, got {self.sigma!r}")
        if (self.control is None) == (self.python_control is None):
            raise InputError("give exactly one of control (an expression) and python_control (a callable)")
        if self.control is not None:
            unknown = sp.sympify(self.control).free_symbols - set(self.q) - set(self.v)
            if unknown:
                raise InputError(f"the control law still contains {', '.join(sorted(map(str, unknown)))}: "
                                 "substitute parameters and gains before building the closed loop")
        if self.torque_limit is not None and not (math.isfinite(self.torque_limit) and self.torque_limit > 0):
            raise InputError(f"torque_limit must be positive and finite, got {self.torque_limit!r}")

    @property
    def n(self) -> int:
        return self.robot.n

    def saturate(self, u: float) -> float:
        """u clipped to ±torque_limit (unchanged without a limit); NaN stays NaN."""
        return _clip_float(u, self.torque_limit)


@dataclass
class ClosedLoopRun:
    """One closed-loop run, recorded at every integrator step, in the derivation's coordinates.

    Attributes
    ----------
    times : (N,) [s]
    states : (N, 2n) x = (q, v) of the derivation, angles not wrapped
    inputs : (N,) u after saturation
    integral_u_squared : ∫u² dt over the run [u² s], an integrated state, not a sum over the log
    peak_abs_u : max |u| over the recorded steps
    peak_abs_rates : (n,) max |v_i| over the recorded steps
    wall_time_s : wall time of the integration alone [s]
    steps : integrator steps taken
    integrator : the scheme, e.g. ``"runge_kutta3 (error-controlled, accuracy 1e-09, max step 0.01 s)"``
    accuracy : the integrator's target accuracy (Drake) or rtol (scipy)
    mode : ``"symbolic"``, ``"leaf"`` or ``"scipy"``
    diverged : True when the run stopped early (non-finite or unbounded state or u, integrator failure)
    message : why it stopped; empty when it ran to the end
    dense : x(t) between the recorded steps, (2n,) or (2n, M) for t of shape () or (M,), within
        ``times``; scipy's dense output for a scipy run, None for a Drake run
    """

    times: NDArray[np.float64]
    states: NDArray[np.float64]
    inputs: NDArray[np.float64]
    integral_u_squared: float
    peak_abs_u: float
    peak_abs_rates: NDArray[np.float64]
    wall_time_s: float
    steps: int
    integrator: str
    accuracy: float
    mode: str
    diverged: bool
    message: str
    dense: Callable[[ArrayLike], NDArray[np.float64]] | None = None

    @property
    def final_state(self) -> NDArray[np.float64]:
        return self.states[-1]


def _finished_run(times, states, inputs, integral, **fields) -> ClosedLoopRun:
    times, states, inputs = np.asarray(times, float), np.asarray(states, float), np.asarray(inputs, float)
    n = states.shape[1] // 2
    with np.errstate(invalid="ignore"):
        finite_u = np.abs(inputs[np.isfinite(inputs)])
        finite_rates = np.where(np.isfinite(states[:, n:]), np.abs(states[:, n:]), 0.0)
    return ClosedLoopRun(
        times=times, states=states, inputs=inputs, integral_u_squared=float(integral),
        peak_abs_u=float(finite_u.max()) if finite_u.size else float("nan"),
        peak_abs_rates=finite_rates.max(axis=0), **fields,
    )


def _check_state(x0: ArrayLike, n: int) -> NDArray[np.float64]:
    state = np.asarray(x0, dtype=float)
    if state.shape != (2 * n,) or not np.all(np.isfinite(state)):
        raise InputError(f"the initial state must be {2 * n} finite numbers (q then v), got {np.asarray(x0).tolist()}")
    return state


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _positive(value: float, name: str) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0):
        raise InputError(f"{name} must be positive and finite, got {value!r}")
    return number


# -- the plant and the coordinates ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _PlantWiring:
    """Where the chain sits in a parsed MultibodyPlant, and how derivation coordinates are read.

    ``x = to_derivation @ s + derivation_offset`` for the plant's state s, and u enters the plant
    through ``input_port`` as ``input_column * u``.
    """

    to_derivation: NDArray[np.float64]
    derivation_offset: NDArray[np.float64]
    input_port: Any
    input_column: NDArray[np.float64]
    input_name: str

    def plant_state(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The plant's state at the derivation state x (the inverse map)."""
        return np.linalg.solve(self.to_derivation, x - self.derivation_offset)


def _wire_plant(spec: ClosedLoopSpec, plant) -> _PlantWiring:
    from pydrake.multibody.tree import JointActuatorIndex

    robot = spec.robot
    n = robot.n
    if plant.num_positions() != n or plant.num_velocities() != n:
        raise InputError(f"{robot.path}: Drake finds {plant.num_positions()} positions and {plant.num_velocities()} "
                         f"velocities, the chain has {n} one-degree-of-freedom joints")
    try:
        joints = [plant.GetJointByName(name) for name in robot.joint_names]
    except RuntimeError as error:
        raise InputError(f"{robot.path}: Drake's plant lacks a joint of the chain ({_first_line(error)})") from None
    selection = np.zeros((2 * n, 2 * n))  # (q_joint, v_joint) = selection @ s
    for row, joint in enumerate(joints):
        selection[row, joint.position_start()] = 1.0
        selection[n + row, n + joint.velocity_start()] = 1.0
    inverse = spec.joint_map.inverse
    block = np.block([[inverse, np.zeros((n, n))], [np.zeros((n, n)), inverse]])
    offset = -block @ np.concatenate([np.asarray(spec.joint_map.offset, dtype=float), np.zeros(n)])
    actuated = joints[robot.actuated]
    actuators = [plant.get_joint_actuator(JointActuatorIndex(index)) for index in range(plant.num_actuators())]
    on_joint = [actuator for actuator in actuators if actuator.joint().index() == actuated.index()]
    if on_joint:
        column = np.zeros(plant.num_actuated_dofs())
        column[on_joint[0].input_start()] = spec.sigma
        port, name = plant.get_actuation_input_port(), "actuation"
    else:
        column = np.zeros(n)
        column[actuated.velocity_start()] = spec.sigma
        port, name = plant.get_applied_generalized_force_input_port(), "applied_generalized_force"
    return _PlantWiring(block @ selection, offset, port, column, name)


# -- the controller systems ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _CompiledLaw:
    """u(x) of the leaf controller: math-module floats, numpy for AutoDiffXd (dispatching to its methods)."""

    expression: sp.Expr
    arguments: tuple[sp.Symbol, ...]
    to_derivation: NDArray[np.float64]
    derivation_offset: NDArray[np.float64]
    torque_limit: float | None

    def function(self, scalar: type):
        return _nan_outside_domain(compile_plain(self.arguments, self.expression,
                                                 backend="math" if scalar is float else "numpy"))


def _nan_outside_domain(function):
    """``function``, returning NaN where the math module raises (sqrt of a negative, 1/0 …), so that
    a law leaving its domain ends the run as diverged, as Drake's symbolic evaluation does."""

    def evaluate(*arguments):
        try:
            return function(*arguments)
        except (ValueError, ArithmeticError):
            return float("nan")

    return evaluate


@TemplateSystem.define("DerivationLawController_", T_list=(float, AutoDiffXd))
def DerivationLawController_(T):  # Drake's template naming
    """The leaf controller of a sympy law, for scalar type T."""

    class Impl(LeafSystem_[T]):
        """u = sat(law(x(s))); input ``plant_state`` (2n), output ``u`` (1)."""

        def _construct(self, law: _CompiledLaw, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.law = law
            self._function = law.function(T)
            self.DeclareVectorInputPort("plant_state", law.to_derivation.shape[0])
            self.DeclareVectorOutputPort("u", 1, self._calc_u, prerequisites_of_calc={self.all_input_ports_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.law, converter=converter)

        def _calc_u(self, context, output) -> None:
            law = self.law
            state = self.get_input_port(0).Eval(context)
            x = law.to_derivation @ state + law.derivation_offset
            u = self._function(*x)
            if law.torque_limit is not None:
                u = _clip(u, law.torque_limit, T)
            output.SetAtIndex(0, u)

    return Impl


def _clip_float(u: float, limit: float | None) -> float:
    # min/max would turn a NaN into −limit (every comparison with NaN is false) and hide it.
    return u if limit is None or math.isnan(u) else min(limit, max(-limit, u))


def _clip(u, limit: float, scalar: type):
    if scalar is float:
        return _clip_float(float(u), limit)
    import pydrake.math as drake_math

    return drake_math.max(AutoDiffXd(-limit), drake_math.min(AutoDiffXd(limit), u))


def _python_controller(spec: ClosedLoopSpec, wiring: _PlantWiring):
    from pydrake.systems.framework import LeafSystem

    n, control = spec.n, spec.python_control
    to_derivation, offset = wiring.to_derivation, wiring.derivation_offset

    class PythonController(LeafSystem):
        """u = sat(python_control(q, v)); input ``plant_state`` (2n), output ``u`` (1); floats only."""

        def __init__(self) -> None:
            super().__init__()
            self.DeclareVectorInputPort("plant_state", 2 * n)
            self.DeclareVectorOutputPort("u", 1, self._calc_u, prerequisites_of_calc={self.all_input_ports_ticket()})

        def _calc_u(self, context, output) -> None:
            x = to_derivation @ self.get_input_port(0).Eval(context) + offset
            output.SetAtIndex(0, spec.saturate(_call_python_control(control, x, n)))

    return PythonController()


def _call_python_control(control, x: NDArray[np.float64], n: int) -> float:
    try:
        value = control(x[:n].copy(), x[n:].copy())
        return float(value)
    except Exception as error:  # noqa: BLE001 - a user's callable: any failure is bad input, in one line
        raise InputError(f"the python controller failed at x = {np.round(x, 6).tolist()}: "
                         f"{type(error).__name__}: {_first_line(error)}") from None


def _symbolic_controller(spec: ClosedLoopSpec, wiring: _PlantWiring):
    """u = sat(law(x(s))) as a ``SymbolicVectorSystem`` (:func:`symbolic_function_system`).

    The ∫u² state is a system of its own fed by u, as in leaf mode: a state ė = u² in this system
    would make Drake evaluate the law's tree three times per derivative (twice in u·u, once for
    the output), measured 2.4× slower on the paper file's runs.
    """
    from pydrake import symbolic

    n = spec.n
    plant_state = [symbolic.Variable(f"s{index}") for index in range(2 * n)]
    derivation = []
    for row, offset in zip(wiring.to_derivation, wiring.derivation_offset):
        coordinate = symbolic.Expression(float(offset))
        for coefficient, variable in zip(row, plant_state):
            if coefficient != 0.0:
                coordinate = coordinate + float(coefficient) * variable
        derivation.append(coordinate)
    u = sympy_to_drake(spec.control, dict(zip((*spec.q, *spec.v), derivation)))
    if spec.torque_limit is not None:
        u = symbolic.max(-spec.torque_limit, symbolic.min(spec.torque_limit, u))
    return symbolic_function_system(plant_state, [u])


def _resolve_mode(spec: ClosedLoopSpec, mode: str) -> str:
    if mode not in ("auto", "symbolic", "leaf"):
        raise InputError(f"unknown mode {mode!r}; expected 'auto', 'symbolic' or 'leaf'")
    if spec.python_control is not None:
        if mode == "symbolic":
            raise InputError("a python controller has no expression for Drake to evaluate: use mode 'leaf' or 'auto'")
        return "leaf"
    if mode == "auto":
        try:
            sympy_to_drake(spec.control, {symbol: 0.0 for symbol in (*spec.q, *spec.v)})
        except InputError:
            return "leaf"  # lambdify knows more functions (sign, Heaviside, Mod …) than the tree walk
        return "symbolic"
    return mode


# -- the diagram ---------------------------------------------------------------------------------


@dataclass
class DerivationClosedLoop:
    """A built diagram and its handles (see the module docstring)."""

    diagram: Any
    plant: Any
    controller: Any
    effort: Any  # the system whose one continuous state is ∫u² dt, fed by the controller's u
    wiring: _PlantWiring
    mode: str

    def set_derivation_state(self, context, x: NDArray[np.float64]) -> None:
        """Set the plant's state (in the root ``context``) from a derivation state x."""
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositionsAndVelocities(plant_context, self.wiring.plant_state(np.asarray(x, dtype=float)))

    def derivation_state(self, context) -> NDArray[np.float64]:
        state = self.plant.GetPositionsAndVelocities(self.plant.GetMyContextFromRoot(context))
        return self.wiring.to_derivation @ state + self.wiring.derivation_offset

    def u(self, context) -> float:
        return float(self.controller.get_output_port(0).Eval(self.controller.GetMyContextFromRoot(context))[0])

    def integral_u_squared(self, context) -> float:
        return float(self.effort.GetMyContextFromRoot(context).get_continuous_state_vector().GetAtIndex(0)) / EFFORT_SCALE

    def plant_state_indices(self) -> NDArray[np.int64]:
        """Where the plant's state sits in the diagram's continuous state vector."""
        return subsystem_state_indices(self.diagram, self.plant)


def build_derivation_closed_loop(spec: ClosedLoopSpec, *, mode: Mode = "auto") -> DerivationClosedLoop:
    """The closed-loop diagram of ``spec`` (module docstring); ``mode`` as in :func:`simulate_closed_loop`."""
    from pydrake import symbolic
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import MatrixGain, SymbolicVectorSystem

    from qtoolkit.robots.drake_adapter import parse_into_plant

    mode = _resolve_mode(spec, mode)
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    plant.set_name("plant")
    parse_into_plant(spec.robot.path, plant, gravity=spec.robot.gravity)
    wiring = _wire_plant(spec, plant)
    if mode == "symbolic":
        controller = _symbolic_controller(spec, wiring)
    elif spec.python_control is not None:
        controller = _python_controller(spec, wiring)
    else:
        law = _CompiledLaw(sp.sympify(spec.control), (*spec.q, *spec.v), wiring.to_derivation,
                           wiring.derivation_offset, spec.torque_limit)
        controller = DerivationLawController_[float](law)
    controller = builder.AddSystem(controller)
    controller.set_name(f"{mode}_controller")
    builder.Connect(plant.get_state_output_port(), controller.get_input_port(0))
    to_joint = builder.AddSystem(MatrixGain(wiring.input_column.reshape(-1, 1)))
    to_joint.set_name(f"sigma_to_{wiring.input_name}")
    builder.Connect(controller.get_output_port(0), to_joint.get_input_port())
    builder.Connect(to_joint.get_output_port(), wiring.input_port)
    energy, applied = symbolic.Variable("integral_u_squared"), symbolic.Variable("u")
    effort = builder.AddSystem(SymbolicVectorSystem(state=[energy], input=[applied],
                                                    dynamics=[EFFORT_SCALE * (applied * applied)], output=[energy]))
    effort.set_name("integral_u_squared")
    builder.Connect(controller.get_output_port(0), effort.get_input_port(0))
    return DerivationClosedLoop(builder.Build(), plant, controller, effort, wiring, mode)


# -- Drake runs ----------------------------------------------------------------------------------


def simulate_closed_loop(
    spec: ClosedLoopSpec, x0: ArrayLike, duration: float, *, mode: Mode = "auto",
    integrator: str = DEFAULT_INTEGRATOR, accuracy: float = DEFAULT_ACCURACY, max_step: float = DEFAULT_MAX_STEP,
    divergence_bound: float = DIVERGENCE_BOUND, max_steps: int = MAX_STEPS,
) -> ClosedLoopRun:
    """Integrate the closed loop with Drake's ``Simulator`` from the derivation state ``x0``.

    Parameters
    ----------
    spec : ClosedLoopSpec
    x0 : (2n,)
        Initial (q, v) in the derivation's coordinates.
    duration : float
        Simulated time [s].
    mode : {"auto", "symbolic", "leaf"}
        The controller system (module docstring); ``auto`` is ``symbolic`` for an expression that
        :func:`qtoolkit.model.drake_expressions.sympy_to_drake` converts, ``leaf`` otherwise.
    integrator, accuracy, max_step : str, float, float [s]
        A Drake scheme (``GetIntegrationSchemes``), its target accuracy, its largest step.
    divergence_bound : float
        The run stops as diverged when a component of x (rad, m, rad/s, m/s) exceeds it in
        magnitude, or x or u is not finite, or the integrator fails; the figures up to then are kept.
    max_steps : int
        The run also stops (diverged) after this many steps (:data:`MAX_STEPS`).

    Returns
    -------
    ClosedLoopRun
        Every integrator step (times, x, u), ∫u² dt from the diagram's integrated state.
    """
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import EventStatus

    x0 = _check_state(x0, spec.n)
    duration, accuracy = _positive(duration, "duration"), _positive(accuracy, "accuracy")
    max_step, divergence_bound = _positive(max_step, "max_step"), _positive(divergence_bound, "divergence_bound")
    check_integrator(integrator)
    built = build_derivation_closed_loop(spec, mode=mode)
    context = built.diagram.CreateDefaultContext()
    built.set_derivation_state(context, x0)
    simulator = Simulator(built.diagram, context)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme=integrator, max_step_size=max_step, accuracy=accuracy,
                                         use_error_control=True), simulator)
    # The root context lives as long as the simulator, and so do its subsystems' contexts: fetch
    # them once, so that the per-step record costs a few microseconds.
    plant_context = built.plant.GetMyContextFromRoot(context)
    u_port, controller_context = built.controller.get_output_port(0), built.controller.GetMyContextFromRoot(context)
    effort_context = built.effort.GetMyContextFromRoot(context)
    to_derivation, derivation_offset = built.wiring.to_derivation, built.wiring.derivation_offset
    times: list[float] = []
    plant_states: list[NDArray[np.float64]] = []
    inputs: list[float] = []
    integrals: list[float] = []
    stop = {"message": ""}
    succeeded = EventStatus.Succeeded()

    def record(root_context):
        plant_state = plant_context.get_continuous_state_vector().CopyToVector()
        try:
            u = float(u_port.Eval(controller_context)[0])
        except InputError:
            raise
        except (RuntimeError, ValueError) as error:  # Drake's symbolic evaluation refuses NaN and domain errors
            u, stop["message"] = float("nan"), f"u could not be evaluated: {_first_line(error)}"
        times.append(root_context.get_time())
        plant_states.append(plant_state)
        inputs.append(u)
        integrals.append(effort_context.get_continuous_state_vector().GetAtIndex(0) / EFFORT_SCALE)
        magnitudes = [abs(value) for value in (to_derivation @ plant_state + derivation_offset).tolist()]
        if not (math.isfinite(sum(magnitudes)) and math.isfinite(u)):  # a NaN or inf anywhere makes the sum so
            stop["message"] = stop["message"] or "the state or u became non-finite"
        elif max(magnitudes) > divergence_bound:
            stop["message"] = f"the state left |x_i| <= {divergence_bound:g}"
        elif len(times) > max_steps:
            stop["message"] = f"the run took more than {max_steps} steps (the integrator is resolving a blow-up)"
        if stop["message"]:
            return EventStatus.ReachedTermination(built.diagram, stop["message"])
        return succeeded

    simulator.set_monitor(record)
    started = time.perf_counter()
    try:
        simulator.Initialize()
        if not stop["message"]:
            simulator.AdvanceTo(duration)
    except InputError:
        raise
    except (RuntimeError, ValueError) as error:  # Drake's NaN checks, symbolic domain errors, step-size failures
        stop["message"] = stop["message"] or f"the integrator failed: {_first_line(error)}"
    wall_time = time.perf_counter() - started
    message = f"{stop['message']} at t = {times[-1] if times else 0.0:.6g} s" if stop["message"] else ""
    states = np.reshape(plant_states, (-1, 2 * spec.n)) @ to_derivation.T + derivation_offset
    return _finished_run(
        times, states, inputs, integrals[-1] if integrals else 0.0,
        wall_time_s=wall_time, steps=int(simulator.get_integrator().get_num_steps_taken()),
        integrator=f"{integrator} ({describe_integrator(simulator.get_integrator())})", accuracy=accuracy,
        mode=built.mode, diverged=bool(message), message=message,
    )


# -- the independent closed loop: Pinocchio and scipy --------------------------------------------


def control_law(spec: ClosedLoopSpec) -> Callable[[NDArray[np.float64]], float]:
    """u(x), saturated, at one derivation state x (2n): the expression compiled for the math module
    (NaN outside its domain), or the ``python`` callable (its failures an :class:`InputError`)."""
    n = spec.n
    if spec.control is not None:
        law = _nan_outside_domain(compile_plain((*spec.q, *spec.v), sp.sympify(spec.control), backend="math"))

        def raw_u(x):
            return float(law(*x))
    else:
        def raw_u(x):
            return _call_python_control(spec.python_control, x, n)

    def u_of(x: NDArray[np.float64]) -> float:
        return spec.saturate(raw_u(x))

    return u_of


def pinocchio_closed_loop(spec: ClosedLoopSpec) -> tuple[Callable[[NDArray[np.float64]], NDArray[np.float64]],
                                                         Callable[[NDArray[np.float64]], float]]:
    r"""(ẋ(x), u(x)) of the closed loop on Pinocchio's dynamics, in the derivation's coordinates.

    .. math::

        \dot q = v, \qquad
        \dot v = A^{-1}\,\mathrm{aba}\bigl(A q + o,\; A v,\; \sigma\,\mathrm{sat}(u)\,e_k - D A v\bigr)

    with the URDF's damping D folded into τ, as :mod:`qtoolkit.robots.joint_space` does
    (Pinocchio does not apply it). Shares nothing with the Drake diagram but the URDF file.
    """
    from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model

    robot, n = spec.robot, spec.n
    model = build_pinocchio_model(robot.document, gravity=robot.gravity)
    adapter = PinocchioAdapter(model)
    ids = [model.getJointId(name) for name in robot.joint_names]
    if any(index >= model.njoints for index in ids) or model.nv != n:
        raise InputError(f"{robot.path}: Pinocchio's model does not have the chain's {n} joints")
    velocity_indices = [model.joints[index].idx_v for index in ids]
    damping = np.asarray(model.damping, dtype=float)[velocity_indices]
    matrix, inverse = spec.joint_map.a, spec.joint_map.inverse
    offset = np.asarray(spec.joint_map.offset, dtype=float)
    actuated = np.zeros(n)
    actuated[velocity_indices[robot.actuated]] = spec.sigma
    u_of = control_law(spec)

    def xdot(x: NDArray[np.float64]) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        joint_rates = matrix @ x[n:]
        displacement = np.zeros(n)
        displacement[velocity_indices] = matrix @ x[:n] + offset
        velocity = np.zeros(n)
        velocity[velocity_indices] = joint_rates
        tau = actuated * u_of(x)
        tau[velocity_indices] -= damping * joint_rates
        accelerations = adapter.forward_dynamics(adapter.integrate_from_neutral(displacement), velocity, tau)
        return np.concatenate([x[n:], inverse @ accelerations[velocity_indices]])

    return xdot, u_of


def scipy_closed_loop(
    spec: ClosedLoopSpec, x0: ArrayLike, duration: float, *, method: str = REFERENCE_METHOD,
    rtol: float = REFERENCE_TOLERANCE, atol: float = REFERENCE_TOLERANCE, divergence_bound: float = DIVERGENCE_BOUND,
    max_steps: int = MAX_STEPS,
) -> ClosedLoopRun:
    """The same closed loop integrated by scipy's ``solve_ivp`` on Pinocchio's dynamics.

    The state is extended by e with ė = u², so ∫u² dt is integrated, not summed. Every accepted
    step is recorded (``t_eval`` is not used); ``dense_output`` gives the run's ``dense`` x(t),
    and the peaks are taken over the steps and :data:`PEAK_SAMPLES_PER_STEP` points inside each.
    A terminal event stops the run at ``divergence_bound``; a non-finite u or state makes the
    solver fail, which ends the run with the steps so far (diverged, no exception), and so does
    the right-hand side returning NaN after ``max_steps`` evaluations.
    """
    from scipy.integrate import solve_ivp

    if method not in SCIPY_METHODS:
        raise InputError(f"unknown scipy method {method!r}; expected one of {', '.join(SCIPY_METHODS)}")
    n = spec.n
    x0 = _check_state(x0, n)
    duration, rtol, atol = _positive(duration, "duration"), _positive(rtol, "rtol"), _positive(atol, "atol")
    divergence_bound = _positive(divergence_bound, "divergence_bound")
    xdot, u_of = pinocchio_closed_loop(spec)
    description = f"scipy solve_ivp {method} (rtol {rtol:g}, atol {atol:g}), Pinocchio dynamics"
    evaluations = [0]

    def extended(_t, y):
        evaluations[0] += 1
        with np.errstate(all="ignore"):  # a diverging run is reported, not warned about
            x = y[:-1]
            if evaluations[0] > max_steps or not np.all(np.isfinite(x)):
                return np.full(y.shape, np.nan)
            u = u_of(x)
            return np.append(xdot(x), u * u)

    def bounded(_t, y):
        return divergence_bound - np.max(np.abs(y[:-1]))

    bounded.terminal = True
    started = time.perf_counter()
    if not np.all(np.isfinite(extended(0.0, np.append(x0, 0.0)))):
        # solve_ivp's first step from a NaN derivative is NaN, and its step loop would never end.
        return _finished_run([0.0], x0[None, :], [u_of(x0)], 0.0, wall_time_s=time.perf_counter() - started, steps=0,
                             integrator=description, accuracy=rtol, mode="scipy", diverged=True,
                             message="the state or u became non-finite at t = 0 s")
    solution = solve_ivp(extended, (0.0, duration), np.append(x0, 0.0), method=method, rtol=rtol, atol=atol,
                         dense_output=True, events=bounded)
    wall_time = time.perf_counter() - started
    states = solution.y[:-1].T
    with np.errstate(all="ignore"):
        inputs = np.array([u_of(x) if np.all(np.isfinite(x)) else np.nan for x in states])
    message = ""
    if solution.status == 1:
        message = f"the state left |x_i| <= {divergence_bound:g} at t = {solution.t[-1]:.6g} s"
    elif solution.status == -1 and evaluations[0] > max_steps:
        message = f"the run took more than {max_steps} evaluations at t = {solution.t[-1]:.6g} s"
    elif solution.status == -1:
        message = f"the integrator failed at t = {solution.t[-1]:.6g} s: {solution.message}"
    run = _finished_run(
        solution.t, states, inputs, solution.y[-1, -1], wall_time_s=wall_time, steps=len(solution.t) - 1,
        integrator=description, accuracy=rtol, mode="scipy", diverged=bool(message), message=message,
        dense=None if solution.sol is None else (lambda t, sol=solution.sol: sol(t)[:-1]),
    )
    _include_peaks_between_steps(run, u_of, n)
    return run


def _include_peaks_between_steps(run: ClosedLoopRun, u_of, n: int) -> None:
    """Raise the run's peaks to those at :data:`PEAK_SAMPLES_PER_STEP` dense-output points inside each step."""
    if len(run.times) < 2 or run.dense is None:
        return
    fractions = np.arange(1, PEAK_SAMPLES_PER_STEP + 1) / (PEAK_SAMPLES_PER_STEP + 1)
    inside = (run.times[:-1, None] + np.diff(run.times)[:, None] * fractions).ravel()
    states = run.dense(inside).T
    states = states[np.all(np.isfinite(states), axis=1)]
    if not len(states):
        return
    inputs = np.array([u_of(x) for x in states])
    inputs = inputs[np.isfinite(inputs)]
    if inputs.size:
        run.peak_abs_u = float(np.nanmax([run.peak_abs_u, np.abs(inputs).max()]))
    run.peak_abs_rates = np.maximum(run.peak_abs_rates, np.abs(states[:, n:]).max(axis=0))


# -- linearisation -------------------------------------------------------------------------------


def _similarity(wiring: _PlantWiring, matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """A plant-state Jacobian expressed in the derivation's coordinates: T J T⁻¹ (x = T s + c)."""
    transform = wiring.to_derivation
    return transform @ matrix @ np.linalg.inv(transform)


def linearize_open_loop(
    spec: ClosedLoopSpec, at: ArrayLike, *, u: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(A, B) of ẋ ≈ A δx + B δu at the derivation state ``at`` and input u, by Drake's ``Linearize``
    of the plant with u entering as σ u on the actuated joint (no controller, no saturation).

    ``at`` need not be an equilibrium: the Jacobians are returned wherever they are taken (as by
    :func:`linearize_closed_loop`); whether ``at`` is an equilibrium is the caller's question.
    """
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder, OutputPortSelection
    from pydrake.systems.primitives import Linearize, MatrixGain

    from qtoolkit.robots.drake_adapter import parse_into_plant

    at = _check_state(at, spec.n)
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step=0.0))
    parse_into_plant(spec.robot.path, plant, gravity=spec.robot.gravity)
    wiring = _wire_plant(spec, plant)
    to_joint = builder.AddSystem(MatrixGain(wiring.input_column.reshape(-1, 1)))
    builder.Connect(to_joint.get_output_port(), wiring.input_port)
    builder.ExportInput(to_joint.get_input_port(), "u")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), wiring.plant_state(at))
    diagram.get_input_port(0).FixValue(context, [float(u)])
    linear = Linearize(diagram, context, input_port_index=diagram.get_input_port(0).get_index(),
                       output_port_index=OutputPortSelection.kNoOutput,
                       equilibrium_check_tolerance=_NO_EQUILIBRIUM_CHECK)
    return _similarity(wiring, linear.A()), wiring.to_derivation @ linear.B()


def linearize_closed_loop(spec: ClosedLoopSpec, at: ArrayLike, *, mode: Mode = "auto") -> NDArray[np.float64]:
    """The (2n, 2n) Jacobian of the closed loop at the derivation state ``at``, in its coordinates.

    An expression controller: Drake's ``Linearize`` of the diagram (the plant's state fixed at
    ``at``, no inputs left; the plant's block of its A, since the ∫u² state feeds nothing back),
    through ``AutoDiffXd`` of the controller that ``mode`` selects (as in
    :func:`simulate_closed_loop`), then ``T A T⁻¹`` with x = T s + c. Where the saturation is active its slope is zero; exactly at the
    limit Drake's derivative of min/max is NaN. A ``python`` controller cannot be differentiated
    by Drake: A + B ∂u/∂x from :func:`linearize_open_loop` and central differences of u
    (:data:`CENTRAL_DIFFERENCE_STEP`).
    """
    from pydrake.systems.framework import InputPortSelection, OutputPortSelection
    from pydrake.systems.primitives import Linearize

    at = _check_state(at, spec.n)
    mode = _resolve_mode(spec, mode)
    if spec.python_control is not None:
        u_of = control_law(spec)
        open_a, open_b = linearize_open_loop(spec, at, u=u_of(at))  # ∂(g(x) u)/∂x enters A where u ≠ 0
        gradient = np.empty(2 * spec.n)
        for index in range(2 * spec.n):
            step = np.zeros(2 * spec.n)
            step[index] = CENTRAL_DIFFERENCE_STEP
            gradient[index] = (u_of(at + step) - u_of(at - step)) / (2 * CENTRAL_DIFFERENCE_STEP)
        return open_a + open_b @ gradient.reshape(1, -1)
    built = build_derivation_closed_loop(spec, mode=mode)
    context = built.diagram.CreateDefaultContext()
    built.set_derivation_state(context, at)
    linear = Linearize(built.diagram, context, input_port_index=InputPortSelection.kNoInput,
                       output_port_index=OutputPortSelection.kNoOutput,
                       equilibrium_check_tolerance=_NO_EQUILIBRIUM_CHECK)
    plant = built.plant_state_indices()
    return _similarity(built.wiring, linear.A()[np.ix_(plant, plant)])

r"""Drake's energy-based swing-up (Spong) for the acrobot, re-implemented for any :class:`AcrobotParams`.

``pydrake.examples.AcrobotSpongController`` (Drake v1.51.1,
``examples/acrobot/spong_controller.h``) designs its balancing LQR and its energy target on an
*internal* ``AcrobotPlant`` with Drake's default parameters, whatever plant it is connected to.
This module re-implements the same algorithm with the design model as an argument, so that it
can be designed on the paper's Table I acrobot, and wraps Drake's own controller for comparison.

The algorithm, in Drake's state θ = (θ1, θ2, θ̇1, θ̇2) (θ1 from the *downward* vertical; see
:mod:`qtoolkit.core.conventions`), with θ° = (π, 0, 0, 0) the upright:

1. Wrap the angles as Drake's ``math::wrap_to`` does: θ1 to [0, 2π), θ2 to [−π, π) (half-open
   on the *right*, unlike :func:`qtoolkit.core.conventions.wrap_angle`'s (−π, π]); call the result θ̄.
2. Balancing cost :math:`J = (\bar\theta - \theta^\circ)^T S (\bar\theta - \theta^\circ)`, with S
   the Riccati solution of the LQR problem for the plant linearised at θ° with
   :math:`Q = \mathrm{diag}(10, 10, 1, 1)`, :math:`R = 1`.
3. If :math:`J <` ``balancing_threshold``: :math:`u = K (\theta^\circ - \bar\theta)`.
4. Otherwise, partial feedback linearisation of the elbow plus energy pumping, evaluated at the
   *unwrapped* θ (Drake uses the raw θ2 in the PD term, so an elbow that has turned by 2π is
   driven back, not to the nearest multiple of 2π):

   .. math::

       y = -k_p \theta_2 - k_d \dot\theta_2,\qquad
       u_p = \frac{a_2 b_1 + y}{a_3} + b_2,\qquad
       u_e = -k_e (E - E_\mathrm{up}) \dot\theta_2,\qquad u = u_p + u_e,

   where :math:`[a_1, a_2; a_2, a_3] = M^{-1}`, :math:`b = C(q, \dot q)\dot q - \tau_g(q) + B_d
   \dot q` is Drake's ``DynamicsBiasTerm`` (damping included), E the total energy and
   :math:`E_\mathrm{up}` its value at rest upright.
5. Saturate to ±20 N·m (hard-coded in Drake).

The design model's dynamics (M, bias, energy) are the toolkit's own Lagrangian equations
(:func:`qtoolkit.model.derivation.derive_physical`, which other tests check against ``AcrobotPlant``),
assembled symbolically by :func:`swing_up_expressions` and compiled; the LQR comes from Drake's
``Linearize`` and ``LinearQuadraticRegulator`` on an ``AcrobotPlant`` with the design parameters
set. States are converted only by :func:`qtoolkit.core.conventions.drake_theta_to_paper` and
:func:`qtoolkit.core.conventions.paper_to_drake_theta`.

The whole switched law is also one sympy expression (:attr:`SpongLaw.law_in_paper_x`: the wraps
by floor, the switch a ``Piecewise``, the saturation ``Min``/``Max``, K and S as numbers), which
:class:`SpongControllerSpec` gives Drake as a ``SymbolicVectorSystem``
(:func:`qtoolkit.model.drake_expressions.symbolic_function_system`): Drake evaluates it in C++ (no
Python per step) and differentiates it for ``AutoDiffXd``.

Where the closed loop cannot start (the hanging equilibrium, u = 0 there; the set θ2 = θ̇2 = 0,
invariant under the swing-up branch when the design model is the plant) is computed by
:mod:`qtoolkit.studies.comparison.start`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from functools import cached_property, lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import PAPER_UPRIGHT, drake_theta_to_paper, paper_to_drake_theta
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model.codegen import compile_expressions, compile_plain

__all__ = [
    "DRAKE_SOURCE", "DRAKE_LQR_STATE_WEIGHTS", "DRAKE_LQR_INPUT_WEIGHT", "DRAKE_TORQUE_BOUND",
    "DRAKE_UPRIGHT_THETA", "SpongControllerParameters", "BalancingLqr", "balancing_lqr", "drake_wrap_to",
    "drake_wrap_theta", "drake_wrap_to_expression", "swing_up_expressions", "SpongLaw", "SpongControllerSpec",
    "DrakeSpongControllerSpec"
]

#: Where the algorithm and the constants below were read.
DRAKE_SOURCE = "Drake v1.51.1, examples/acrobot/spong_controller.h (AcrobotSpongController)"
#: Diagonal of the LQR state weight Q, hard-coded in AcrobotSpongController's constructor.
DRAKE_LQR_STATE_WEIGHTS: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
#: The LQR input weight R (a 1×1 matrix), hard-coded likewise.
DRAKE_LQR_INPUT_WEIGHT = 1.0
#: |u| bound of the final saturation in CalcControlTorque [N·m], hard-coded likewise.
DRAKE_TORQUE_BOUND = 20.0
#: Drake's upright state θ° (the linearisation point and the LQR set point).
DRAKE_UPRIGHT_THETA = paper_to_drake_theta(PAPER_UPRIGHT)


@dataclass(frozen=True)
class SpongControllerParameters:
    """Gains of the Spong swing-up and its balancing switch.

    The first four are Drake's ``SpongControllerParams`` (same names); the rest are constants
    that Drake hard-codes (:data:`DRAKE_LQR_STATE_WEIGHTS`, ...), kept as fields so that the
    design is visible, never changed silently.

    Parameters
    ----------
    k_e : float
        Energy-shaping gain [s] (u_e = −k_e (E − E_up) θ̇2).
    k_p, k_d : float
        PD gains of the elbow's partial feedback linearisation [s⁻², s⁻¹].
    balancing_threshold : float
        The LQR takes over where the cost-to-go (θ̄ − θ°)ᵀ S (θ̄ − θ°) is below this value
        (dimensionless in Drake's documentation; S's units follow Q's).
    lqr_state_weights : 4 floats
        Diagonal of Q.
    lqr_input_weight : float
        R.
    torque_bound : float
        The output is saturated to ±torque_bound [N·m].
    """

    k_e: float
    k_p: float
    k_d: float
    balancing_threshold: float
    lqr_state_weights: tuple[float, float, float, float] = DRAKE_LQR_STATE_WEIGHTS
    lqr_input_weight: float = DRAKE_LQR_INPUT_WEIGHT
    torque_bound: float = DRAKE_TORQUE_BOUND

    def __post_init__(self) -> None:
        weights = tuple(float(value) for value in self.lqr_state_weights)
        object.__setattr__(self, "lqr_state_weights", weights)
        if len(weights) != 4:
            raise InputError(f"lqr_state_weights must be 4 numbers, got {len(weights)}")
        scalars = {name: getattr(self, name) for name in ("k_e", "k_p", "k_d", "balancing_threshold",
                                                           "lqr_input_weight", "torque_bound")}
        for name, value in {**scalars, "lqr_state_weights": weights}.items():
            values = value if isinstance(value, tuple) else (value,)
            if not all(math.isfinite(float(item)) for item in values):
                raise InputError(f"SpongControllerParameters.{name} must be finite, got {value!r}")
        for name in ("k_e", "k_p", "k_d"):
            if scalars[name] < 0:  # Drake's documented domain is [0, +Inf]
                raise InputError(f"SpongControllerParameters.{name} must not be negative, got {scalars[name]!r}")
        for name in ("balancing_threshold", "lqr_input_weight", "torque_bound"):
            if scalars[name] <= 0:
                raise InputError(f"SpongControllerParameters.{name} must be positive, got {scalars[name]!r}")
        if any(weight < 0 for weight in weights):
            raise InputError(f"lqr_state_weights must not be negative, got {weights}")
        for name, value in scalars.items():
            object.__setattr__(self, name, float(value))

    @classmethod
    def drake_default(cls) -> "SpongControllerParameters":
        """Drake's defaults: the gains read from ``pydrake.examples.SpongControllerParams()``."""
        from pydrake.examples import SpongControllerParams

        defaults = SpongControllerParams()
        return cls(k_e=defaults.k_e(), k_p=defaults.k_p(), k_d=defaults.k_d(),
                   balancing_threshold=defaults.balancing_threshold())


@dataclass(frozen=True)
class BalancingLqr:
    """The balancing LQR: ``u = K (θ° − θ)`` near the upright, cost-to-go ``(θ − θ°)ᵀ S (θ − θ°)``.

    ``A`` and ``B`` are Drake's linearisation of ``AcrobotPlant`` at θ° with u = 0, in Drake's θ
    (so K and S act on θ deviations; the same matrices act on paper-x deviations since the two
    differ by a constant offset only).
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    Q: NDArray[np.float64]
    R: NDArray[np.float64]
    K: NDArray[np.float64]
    S: NDArray[np.float64]


def _read_only(array: ArrayLike) -> NDArray[np.float64]:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@lru_cache(maxsize=None)
def balancing_lqr(params: AcrobotParams, controller_parameters: SpongControllerParameters) -> BalancingLqr:
    """Drake's ``Linearize`` of an ``AcrobotPlant`` with ``params`` at the upright, then
    ``LinearQuadraticRegulator`` with the controller's Q and R (cached; the arrays are read-only)."""
    from pydrake.examples import AcrobotPlant
    from pydrake.systems.controllers import LinearQuadraticRegulator
    from pydrake.systems.primitives import Linearize

    from qtoolkit.robots.drake_adapter import set_acrobot_plant_parameters

    plant = AcrobotPlant()
    context = plant.CreateDefaultContext()
    set_acrobot_plant_parameters(plant, context, params)
    context.SetContinuousState(DRAKE_UPRIGHT_THETA)
    plant.get_input_port(0).FixValue(context, [0.0])
    linear = Linearize(plant, context)
    Q = np.diag(controller_parameters.lqr_state_weights)
    R = np.array([[controller_parameters.lqr_input_weight]])
    K, S = LinearQuadraticRegulator(linear.A(), linear.B(), Q, R)
    return BalancingLqr(*(_read_only(array) for array in (linear.A(), linear.B(), Q, R, K, S)))


def drake_wrap_to(value: ArrayLike, low: float, high: float) -> NDArray[np.float64]:
    """Drake's ``math::wrap_to``: value + k (high − low) in the half-open [low, high).

    Kept here, not in :mod:`qtoolkit.core.conventions`, because it is part of the Spong algorithm
    (its interval differs from the toolkit's (−π, π] on purpose: the comparison must be with
    Drake's arithmetic, including its floor formula).
    """
    value = np.asarray(value, dtype=float)
    span = high - low
    return value - span * np.floor((value - low) / span)


def drake_wrap_theta(theta: ArrayLike) -> NDArray[np.float64]:
    """θ̄: θ1 wrapped to [0, 2π), θ2 to [−π, π), rates untouched (step 1 of the algorithm)."""
    wrapped = np.array(theta, dtype=float, copy=True)
    wrapped[..., 0] = drake_wrap_to(wrapped[..., 0], 0.0, 2.0 * np.pi)
    wrapped[..., 1] = drake_wrap_to(wrapped[..., 1], -np.pi, np.pi)
    return wrapped


def drake_wrap_to_expression(value, low, high):
    """:func:`drake_wrap_to` as a sympy expression, the same floor formula: value − (high − low) ⌊(value − low) / (high − low)⌋."""
    import sympy as sp

    span = high - low
    return value - span * sp.floor((value - low) / span)


@lru_cache(maxsize=None)
def swing_up_expressions():
    """The swing-up terms (u_p, u_e) as sympy expressions, from the toolkit's derived model.

    Built from :func:`qtoolkit.model.derivation.derive_physical` (M, h, φ, B q̇, T, V in the paper's
    x, physical parameters), with θ2 = x2 and θ̇2 = x4, and written in Drake's arrangement
    ``(a2 b1 + y) / a3 + b2`` with a2 = (M⁻¹)12 = −M12/det M and a3 = (M⁻¹)22 = M11/det M.
    E_up is V at the upright, x = 0. Returns ``(expressions, arguments)`` with arguments
    ``(x1, x2, x3, x4, m1, ..., b2, k_e, k_p, k_d)``.
    """
    import sympy as sp

    from qtoolkit.core import notation
    from qtoolkit.model import derivation

    model = derivation.derive_physical()
    k_e, k_p, k_d = sp.symbols(("k_e", "k_p", "k_d"), nonnegative=True)
    x1, x2, x3, x4 = notation.STATE
    mass = model.mass_matrix
    bias = model.bias + model.gravity + model.damping  # Drake's DynamicsBiasTerm
    determinant = mass[0, 0] * mass[1, 1] - mass[0, 1] * mass[1, 0]
    a2 = -mass[0, 1] / determinant
    a3 = mass[0, 0] / determinant
    elbow_acceleration = -k_p * x2 - k_d * x4
    partial_feedback_linearisation = (a2 * bias[0] + elbow_acceleration) / a3 + bias[1]
    energy = model.kinetic_energy + model.potential_energy
    upright_energy = model.potential_energy.subs({x1: 0, x2: 0})
    energy_pumping = -k_e * (energy - upright_energy) * x4
    arguments = (*notation.STATE, *derivation.PHYSICAL_PARAMETERS, k_e, k_p, k_d)
    return (partial_feedback_linearisation, energy_pumping), arguments


@lru_cache(maxsize=None)
def _compiled_swing_up():
    expressions, arguments = swing_up_expressions()
    return compile_expressions(list(expressions), arguments)


class SpongLaw:
    """The Spong swing-up + LQR balancing law designed on one acrobot model.

    Parameters
    ----------
    params : AcrobotParams
        The design model: it gives M, the bias (damping included, as Drake's
        ``DynamicsBiasTerm``), the energy, the energy target and the LQR.
    controller_parameters : SpongControllerParameters
        Gains, threshold, LQR weights and torque bound.

    The ``*_theta`` methods take Drake's θ of shape (..., 4), unwrapped, and are vectorised numpy;
    :attr:`law_in_paper_x` is the same law as one sympy expression, from which the Drake system
    (:meth:`make_drake_law`) and the one-state path (:meth:`torque_paper_single`) are generated.
    """

    def __init__(self, params: AcrobotParams, controller_parameters: SpongControllerParameters) -> None:
        from qtoolkit.model import derivation

        if not isinstance(params, AcrobotParams):
            raise InputError(f"SpongLaw needs AcrobotParams, got {type(params).__name__}")
        if not isinstance(controller_parameters, SpongControllerParameters):
            kind = type(controller_parameters).__name__
            raise InputError(f"SpongLaw needs SpongControllerParameters, got {kind}")
        self.params = params
        self.controller_parameters = controller_parameters
        self.lqr = balancing_lqr(params, controller_parameters)
        self._swing_up_vectorised = _compiled_swing_up()
        self._constants = (*(getattr(params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS),
                           controller_parameters.k_e, controller_parameters.k_p, controller_parameters.k_d)
        self._scalar_law = None
        self._drake_law = None

    def __repr__(self) -> str:
        return f"SpongLaw({self.params!r}, {self.controller_parameters!r})"

    @staticmethod
    def _theta(theta: ArrayLike) -> NDArray[np.float64]:
        theta = np.asarray(theta, dtype=float)
        if theta.ndim == 0 or theta.shape[-1] != 4:
            raise InputError(f"Drake θ states of shape (..., 4) expected, got shape {theta.shape}")
        return theta

    def balancing_cost_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """(θ̄ − θ°)ᵀ S (θ̄ − θ°), shape (...)."""
        deviation = drake_wrap_theta(self._theta(theta)) - DRAKE_UPRIGHT_THETA
        return np.einsum("...i,ij,...j->...", deviation, self.lqr.S, deviation)

    def balancing_theta(self, theta: ArrayLike) -> NDArray[np.bool_]:
        """True where the LQR branch is active (cost below the threshold)."""
        return self.balancing_cost_theta(theta) < self.controller_parameters.balancing_threshold

    def lqr_torque_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """The balancing branch K (θ° − θ̄) [N·m], before saturation, shape (...)."""
        deviation = DRAKE_UPRIGHT_THETA - drake_wrap_theta(self._theta(theta))
        return deviation @ self.lqr.K[0]

    def swing_up_terms_theta(self, theta: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The two terms of the swing-up branch, (u_p, u_e) [N·m], each of shape (...).

        u_p is the elbow's partial feedback linearisation, u_e the energy pumping; their sum can
        be much smaller than either (which sets the rounding error of the sum).
        """
        x = drake_theta_to_paper(self._theta(theta))
        terms = self._swing_up_vectorised(*np.moveaxis(x, -1, 0), *self._constants)
        return terms[..., 0], terms[..., 1]

    def swing_up_torque_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """The swing-up branch u_p + u_e [N·m], before saturation, shape (...)."""
        partial_feedback_linearisation, energy_pumping = self.swing_up_terms_theta(theta)
        return partial_feedback_linearisation + energy_pumping

    def torque_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """u [N·m] at Drake states θ (..., 4): the switched law, saturated; shape (...)."""
        theta = self._theta(theta)
        unsaturated = np.where(self.balancing_theta(theta), self.lqr_torque_theta(theta),
                               self.swing_up_torque_theta(theta))
        bound = self.controller_parameters.torque_bound
        return np.clip(unsaturated, -bound, bound)  # NaN passes through, as in Drake's if-chain

    def torque_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """u [N·m] at paper states x (..., 4)."""
        return self.torque_theta(paper_to_drake_theta(np.asarray(x, dtype=float)))

    @cached_property
    def law_in_paper_x(self):
        """u(x1, x2, x3, x4) [N·m] as one sympy expression with numbers: the switched, saturated law.

        Steps 1–5 of the module docstring: θ1 = x1 + π and θ2 = x2 wrapped by
        :func:`drake_wrap_to_expression`, the cost (θ̄ − θ°)ᵀ S (θ̄ − θ°), a ``Piecewise`` choosing
        K (θ° − θ̄) below the threshold and u_p + u_e (:func:`swing_up_expressions`) otherwise, and
        ``Max(−bound, Min(bound, ·))``. The Drake system (:meth:`make_drake_law`) and the scalar
        path (:meth:`torque_theta_single`) are generated from it; the vectorised ``*_theta``
        methods are the independent numpy arithmetic that the tests compare with Drake's controller.
        """
        import sympy as sp

        from qtoolkit.core import notation

        x1, x2, x3, x4 = notation.STATE
        expressions, arguments = swing_up_expressions()
        numbers = {symbol: sp.Float(float(value), precision=53)
                   for symbol, value in zip(arguments[4:], self._constants)}
        swing_up = (expressions[0] + expressions[1]).xreplace(numbers)
        # π as the double Drake's controller uses (M_PI), not sympy's exact π: θ1 = x1 + π then
        # cancels exactly against the −π of θ° and of x1 = θ1 − π, as in the float arithmetic.
        pi = sp.Float(math.pi, precision=53)
        wrapped = (drake_wrap_to_expression(x1 + pi, 0, 2 * pi), drake_wrap_to_expression(x2, -pi, pi), x3, x4)
        deviation = [angle - sp.Float(float(upright), precision=53) for angle, upright in zip(wrapped, DRAKE_UPRIGHT_THETA)]
        cost = sp.Add(*(deviation[i] * sp.Add(*(float(self.lqr.S[i, j]) * deviation[j] for j in range(4)))
                        for i in range(4)))
        balancing = -sp.Add(*(float(gain) * entry for gain, entry in zip(self.lqr.K[0], deviation)))
        threshold = sp.Float(self.controller_parameters.balancing_threshold, precision=53)
        unsaturated = sp.Piecewise((balancing, cost < threshold), (swing_up, True))
        bound = sp.Float(self.controller_parameters.torque_bound, precision=53)
        return sp.Max(-bound, sp.Min(bound, unsaturated, evaluate=False), evaluate=False)

    def make_drake_law(self):
        """(θ variables, u as a ``pydrake.symbolic.Expression`` of them): :attr:`law_in_paper_x` at
        x = (θ1 − π, θ2, θ̇1, θ̇2), converted once per law."""
        if self._drake_law is None:
            from pydrake import symbolic

            from qtoolkit.core import notation
            from qtoolkit.model.drake_expressions import sympy_to_drake

            theta = [symbolic.Variable(f"theta{index + 1}") for index in range(4)]
            paper_x = [theta[0] - math.pi, *(symbolic.Expression(variable) for variable in theta[1:])]
            self._drake_law = theta, sympy_to_drake(self.law_in_paper_x, dict(zip(notation.STATE, paper_x)))
        return self._drake_law

    def torque_paper_single(self, x1: float, x2: float, x3: float, x4: float) -> float:
        """u [N·m] at one paper state: :attr:`law_in_paper_x` compiled for the ``math`` module
        (numpy's per-call overhead on 4-vectors would dominate a one-state integrator). A test
        checks that it agrees with the vectorised :meth:`torque_theta`."""
        if self._scalar_law is None:
            from qtoolkit.core import notation

            self._scalar_law = compile_plain(notation.STATE, self.law_in_paper_x, backend="math", cse=True)
        return float(self._scalar_law(x1, x2, x3, x4))

    def torque_theta_single(self, theta: Sequence[float]) -> float:
        """:meth:`torque_paper_single` at one Drake state θ (4 floats), x1 = θ1 − π."""
        theta1, theta2, rate1, rate2 = theta
        return self.torque_paper_single(theta1 - math.pi, theta2, rate1, rate2)


@lru_cache(maxsize=32)
def _cached_law(params: AcrobotParams, controller_parameters: SpongControllerParameters) -> SpongLaw:
    return SpongLaw(params, controller_parameters)


class _SpongSpec:
    """What both Spong ControllerSpecs share: u at paper states through ``torque_theta``, and the extras."""

    #: How the controller is designed, in the run's record.
    design = ""

    def torque_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """u at paper states x (..., 4) (the ±torque_bound saturation is part of the law)."""
        return self.torque_theta(paper_to_drake_theta(np.asarray(x, dtype=float)))

    @property
    def extras(self) -> dict:
        """What a run records about this controller."""
        parameters = self.controller_parameters
        spong_parameters = {**asdict(parameters), "lqr_state_weights": list(parameters.lqr_state_weights)}
        return {"design": self.design, "design_params": self.params.as_dict(),
                "spong_parameters": spong_parameters}


class SpongControllerSpec(_SpongSpec):
    """The re-implemented Spong controller, designed on ``params`` (ControllerSpec protocol).

    Parameters
    ----------
    params : AcrobotParams
        The design model (see :class:`SpongLaw`).
    controller_parameters : SpongControllerParameters, optional
        Defaults to :meth:`SpongControllerParameters.drake_default` (Drake's gains, Q, R,
        threshold and ±20 N·m), which is what makes this the same algorithm as Drake's.
    name : str
        Label in tables, default ``"spong"``.
    """

    design = "re-implementation"

    def __init__(self, params: AcrobotParams, *,
                 controller_parameters: SpongControllerParameters | None = None, name: str = "spong") -> None:
        self.name = name
        self.params = params
        if controller_parameters is None:
            controller_parameters = SpongControllerParameters.drake_default()
        self.controller_parameters = controller_parameters
        self.law = _cached_law(params, controller_parameters)

    def __repr__(self) -> str:
        return f"SpongControllerSpec(name={self.name!r}, params={self.params!r})"

    def law_in_paper_x(self):
        """u(x) as a sympy expression with numbers (:meth:`SpongLaw.law_in_paper_x`)."""
        return self.law.law_in_paper_x

    def make_system(self):
        """A new ``SymbolicVectorSystem`` evaluating :attr:`SpongLaw.law_in_paper_x` in C++: input 0
        Drake's θ (4), output 0 the elbow torque (1) [N·m] (Drake's controller names them
        ``acrobot_state`` and ``elbow_torque``; a SymbolicVectorSystem ``u0`` and ``y0``)."""
        from qtoolkit.model.drake_expressions import symbolic_function_system

        theta, torque = self.law.make_drake_law()
        return symbolic_function_system(theta, [torque])

    def torque_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """u at Drake states θ (..., 4)."""
        return self.law.torque_theta(theta)

    def scalar_torque_paper(self, x1: float, x2: float, x3: float, x4: float) -> float:
        """u at one paper state: the fast path that :mod:`qtoolkit.sim.reference` uses."""
        return self.law.torque_paper_single(x1, x2, x3, x4)


class DrakeSpongControllerSpec(_SpongSpec):
    """Drake's own ``pydrake.examples.AcrobotSpongController`` (ControllerSpec protocol).

    Its design model is always Drake's default acrobot (``params`` records it:
    :meth:`AcrobotParams.drake_default`), with its default ``SpongControllerParams``.
    :meth:`torque_theta` evaluates the controller's output port with the input port fixed,
    one state at a time.
    """

    name = "drake_spong"
    design = "Drake's AcrobotSpongController (internal default acrobot)"

    def __init__(self) -> None:
        from pydrake.examples import AcrobotSpongController

        self.params = AcrobotParams.drake_default()
        self.controller_parameters = SpongControllerParameters.drake_default()
        self._controller = AcrobotSpongController()
        self._context = self._controller.CreateDefaultContext()
        self._output = self._controller.get_output_port(0)
        # The input's value is fixed once and then rewritten in place: GetMutableData() tells the
        # context that the input changed (its cached output is recomputed), and skips allocating a
        # new fixed value per call (measured: 7.8 -> 3.2 us a call, the same torques on 20 000
        # random states).
        self._fixed_input = self._controller.get_input_port(0).FixValue(self._context, np.zeros(4))

    def __repr__(self) -> str:
        return "DrakeSpongControllerSpec()"

    def make_system(self):
        """A new ``AcrobotSpongController`` (input ``acrobot_state`` θ, output ``elbow_torque``)."""
        from pydrake.examples import AcrobotSpongController

        return AcrobotSpongController()

    def torque_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        """u at Drake states θ (..., 4), through the controller's output port."""
        theta = SpongLaw._theta(theta)
        out = np.empty(theta.shape[:-1])
        for index in np.ndindex(theta.shape[:-1]):
            out[index] = self._torque_at(theta[index])
        return out

    def _torque_at(self, theta) -> float:
        """u at one Drake state θ (4 values), through the output port."""
        self._fixed_input.GetMutableData().get_mutable_value().SetFromVector(theta)
        return float(self._output.Eval(self._context)[0])

    def scalar_torque_paper(self, x1: float, x2: float, x3: float, x4: float) -> float:
        """u at one paper state (through the output port). The reference integrator calls this at
        every evaluation: the state goes to the port directly, θ1 = x1 + π as in
        :func:`~qtoolkit.core.conventions.paper_to_drake_theta` (the same double addition), without
        the array path's checks and loop (measured 9.5 -> 8.3 us a call with a new fixed input
        value each time, bit-identical on 20 000 random states; the rest is Drake's Eval)."""
        return self._torque_at([float(x1) + math.pi, float(x2), float(x3), float(x4)])

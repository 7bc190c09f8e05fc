r"""Symbolic models of three underactuated systems with one input: acrobot, pendubot, cart-pole.

Each is derived from its Lagrangian with sympy (nothing typed in), in the coordinates that its
bundled URDF uses for its joints, so that the symbolic and the URDF-loaded models can be compared
state by state. For every system the state is x = (x1, x2, x3, x4) = (q1, q2, q̇1, q̇2) with the
symbols of :mod:`qtoolkit.core.notation`, and the equations are (formed by
:func:`qtoolkit.model.derivation.euler_lagrange`)

.. math::

    M(q)\ddot q + h(q, \dot q) + \phi(q) = B u, \qquad
    \dot x = f(x) + g(x) u, \quad
    f = \begin{pmatrix} \dot q \\ -M^{-1}(h + \phi) \end{pmatrix},\quad
    g = \begin{pmatrix} 0 \\ M^{-1} B \end{pmatrix},

with h the centrifugal and Coriolis terms (Christoffel symbols of M), φ = ∂V/∂q and B the
column that selects the actuated joint. No damping: the premise of the paper.

``acrobot``
    The paper's acrobot: the toolkit's derivation :func:`qtoolkit.model.derivation.derive_physical`
    (x1 from the upward vertical, x2 the elbow angle), elbow actuated, B = (0, 1).
``pendubot``
    The same two links (the same Lagrangian), *shoulder* actuated, B = (1, 0).
``cartpole``
    A cart on a horizontal rail (x1 its position [m], actuated by a horizontal force) carrying a
    pole on an unactuated hinge (x2 its angle from the upward vertical, positive towards +x):
    centre of mass of the pole at (x1 + l sin x2, l cos x2). B = (1, 0).

The two-link systems use :meth:`qtoolkit.core.params.AcrobotParams.table1` by default (the paper's
Table I with the toolkit's uniform-rod assumption lc = l/2); the cart-pole uses
:class:`CartPoleParams` (cart 1 kg, pole 0.1 kg and 1 m long, a uniform rod).

Parameter values enter the symbolic models as *exact rationals* (the shortest decimal of each
float, :func:`qtoolkit.core.numerics.decimal_rational`: 0.083 → 83/1000), which is what the
bundled URDF files state, so that the exact Lie engine of :mod:`qtoolkit.lie.brackets` works over
the rationals. ``parameters="symbols"`` keeps the parameters as symbols instead, for statements
valid for every parameter value: the lumped constants c1–c5 and g for the two-link systems
(:func:`qtoolkit.model.derivation.derive_lumped`, M and V of every planar two-link arm), m_c, m_p,
l_p, I_p and g for the cart-pole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Literal

import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.errors import InputError
from qtoolkit.core.notation import x1, x2, x3, x4
from qtoolkit.core.numerics import decimal_rational
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model import derivation

__all__ = [
    "CARTPOLE_SYMBOLS", "COORDINATES", "STATES", "SYSTEM_NAMES", "VELOCITIES", "CartPoleParams",
    "ParameterMode", "SymbolicSystem", "acrobot_system", "cartpole_lagrangian", "cartpole_system",
    "named_system", "pendubot_system"
]

STATES = (x1, x2, x3, x4)
COORDINATES = (x1, x2)
VELOCITIES = (x3, x4)

#: Cart-pole parameter symbols: cart mass, pole mass, hinge-to-CoM distance, pole inertia about
#: its centre of mass (gravity is :data:`qtoolkit.core.notation.g`).
cart_mass, pole_mass, pole_com, pole_inertia = CARTPOLE_SYMBOLS = sp.symbols("m_c m_p l_p I_p", positive=True)

#: The names of the systems, in the order tables list them.
SYSTEM_NAMES = ("acrobot", "pendubot", "cartpole")

ParameterMode = Literal["values", "symbols"]


@dataclass(frozen=True)
class CartPoleParams:
    """Parameters of the cart-pole, SI units.

    Parameters
    ----------
    cart_mass : float
        Mass of the cart [kg]. Its rotational inertia never enters (the cart only translates).
    pole_mass : float
        Mass of the pole [kg].
    pole_length : float
        Length of the pole [m] (for drawings and the URDF's geometry; not in the dynamics).
    pole_com : float
        Distance from the hinge to the pole's centre of mass [m].
    pole_inertia : float
        Moment of inertia of the pole about *its centre of mass*, about the hinge axis [kg·m²].
    g : float
        Gravitational acceleration [m/s²].
    """

    cart_mass: float = 1.0
    pole_mass: float = 0.1
    pole_length: float = 1.0
    pole_com: float = 0.5
    pole_inertia: float = 0.1 * 1.0**2 / 12.0  # uniform rod: m L² / 12
    g: float = 9.81

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"CartPoleParams.{field.name} must be a finite number, got {value!r}")
            object.__setattr__(self, field.name, float(value))
            if field.name != "g" and value <= 0.0:
                raise InputError(f"CartPoleParams.{field.name} must be positive, got {value!r}")
        if self.g < 0.0:
            raise InputError(f"CartPoleParams.g must not be negative, got {self.g!r}")
        if self.pole_com > self.pole_length:
            raise InputError(f"CartPoleParams.pole_com = {self.pole_com!r} m lies outside the pole "
                             f"(length {self.pole_length!r} m)")


@dataclass(frozen=True)
class SymbolicSystem:
    """An input-affine mechanical system ẋ = f(x) + g(x) u as sympy matrices.

    ``states`` are (x1, x2, x3, x4); ``angle_states`` those that are angles (entering only
    through sin and cos), which the exact Lie engine treats with t = tan(x/2).
    ``drift`` f and ``input_field`` g are 4×1; ``mass_matrix`` M(q), ``bias`` h(q, q̇) and
    ``gravity`` φ(q) are the terms of M q̈ + h + φ = B u with ``input_matrix`` B (2×1).
    ``parameter_values`` maps each parameter symbol to its exact rational value (empty when the
    parameters are kept as symbols).
    """

    name: str
    title: str
    actuated_joint: str
    states: tuple[sp.Symbol, ...]
    angle_states: tuple[sp.Symbol, ...]
    mass_matrix: sp.Matrix
    bias: sp.Matrix
    gravity: sp.Matrix
    input_matrix: sp.Matrix
    drift: sp.Matrix
    input_field: sp.Matrix
    parameter_values: dict[sp.Symbol, sp.Rational]

    @property
    def state_kinds(self) -> tuple[str, ...]:
        """"angle" or "position" for q1, q2, then "rate" for q̇1, q̇2 (see :func:`qtoolkit.lie.brackets.sample_states`)."""
        coordinates = tuple("angle" if state in self.angle_states else "position" for state in COORDINATES)
        return coordinates + ("rate", "rate")

    @property
    def parameter_symbols(self) -> tuple[sp.Symbol, ...]:
        """Symbols left in f and g (none when the parameters were given values)."""
        free = (self.drift.free_symbols | self.input_field.free_symbols) - set(self.states)
        return tuple(sorted(free, key=str))


def _check_mode(parameters: str) -> None:
    if parameters not in ("values", "symbols"):
        raise InputError(f"parameters must be 'values' or 'symbols', got {parameters!r}")


def _system(
    model: derivation.LagrangianSystem, values: dict[sp.Symbol, sp.Rational], **description: object
) -> SymbolicSystem:
    """The terms of ``model``, with ``values`` substituted (none: parameters kept as symbols)."""
    undamped = {notation.b1: 0, notation.b2: 0}
    matrices = (model.mass_matrix, model.bias, model.gravity, model.f.subs(undamped), model.g)
    if values:
        matrices = tuple(matrix.subs(values) for matrix in matrices)
    mass, bias, gravity, drift, input_field = matrices
    return SymbolicSystem(
        states=STATES, mass_matrix=mass, bias=bias, gravity=gravity, input_matrix=model.input_matrix,
        drift=drift, input_field=input_field, parameter_values=values, **description,
    )


#: The two-link systems: the actuation column B and the name of the actuated joint.
_TWO_LINK_ACTUATION = {
    "acrobot": (derivation.ELBOW_ACTUATED, "elbow"),
    "pendubot": (sp.Matrix([1, 0]), "shoulder"),
}


def _two_link_system(name: str, params: AcrobotParams | None, parameters: ParameterMode) -> SymbolicSystem:
    _check_mode(parameters)
    params = AcrobotParams.table1() if params is None else params
    if params.b1 != 0.0 or params.b2 != 0.0:
        raise InputError(f"the symbolic {name} is undamped (the paper's premise); got b1 = {params.b1}, "
                         f"b2 = {params.b2} N·m·s/rad")
    input_matrix, actuated = _TWO_LINK_ACTUATION[name]
    # With symbols, the lumped constants c1–c5 keep the expressions small enough for exact
    # brackets (in m1 … I2 the third-order brackets swell beyond minutes).
    if parameters == "values":
        model = derivation.derive_physical()
        values = {symbol: decimal_rational(getattr(params, str(symbol))) for symbol in notation.PHYSICAL}
        values[notation.g] = decimal_rational(params.g)
    else:
        model, values = derivation.derive_lumped(), {}
    if name != "acrobot":
        # The same Lagrangian as the acrobot's derivation, another joint actuated.
        model = derivation.euler_lagrange(
            model.kinetic_energy, model.potential_energy, parameters=model.parameters, input_matrix=input_matrix
        )
    title = f"{name}, Table I links ({actuated} actuated)" if params == AcrobotParams.table1() else name
    return _system(model, values, name=name, title=title, actuated_joint=actuated, angle_states=(x1, x2))


@lru_cache(maxsize=None)
def acrobot_system(
    params: AcrobotParams | None = None, *, parameters: ParameterMode = "values"
) -> SymbolicSystem:
    """The acrobot (elbow actuated), Table I parameters unless given."""
    return _two_link_system("acrobot", params, parameters)


@lru_cache(maxsize=None)
def pendubot_system(
    params: AcrobotParams | None = None, *, parameters: ParameterMode = "values"
) -> SymbolicSystem:
    """The pendubot: the acrobot's links with the *shoulder* actuated. Table I unless given."""
    return _two_link_system("pendubot", params, parameters)


@lru_cache(maxsize=None)
def cartpole_lagrangian() -> tuple[sp.Expr, sp.Expr]:
    """T and V of the cart-pole in x1 (cart position) and x2 (pole angle from the upward vertical)."""
    pole_centre = sp.Matrix([x1 + pole_com * sp.sin(x2), pole_com * sp.cos(x2)])
    pole_velocity = pole_centre.diff(x1) * x3 + pole_centre.diff(x2) * x4
    kinetic = sp.Rational(1, 2) * (
        cart_mass * x3**2 + pole_mass * (pole_velocity.T * pole_velocity)[0] + pole_inertia * x4**2
    )
    kinetic = sp.expand(sp.trigsimp(sp.expand(kinetic)))
    potential = notation.g * pole_mass * pole_centre[1]
    return kinetic, sp.expand(potential)


@lru_cache(maxsize=None)
def cartpole_system(
    params: CartPoleParams | None = None, *, parameters: ParameterMode = "values"
) -> SymbolicSystem:
    """The cart-pole (cart force actuated), :class:`CartPoleParams` defaults unless given."""
    _check_mode(parameters)
    params = CartPoleParams() if params is None else params
    kinetic, potential = cartpole_lagrangian()
    symbols = (*CARTPOLE_SYMBOLS, notation.g)
    model = derivation.euler_lagrange(kinetic, potential, parameters=symbols, input_matrix=sp.Matrix([1, 0]))
    names = ("cart_mass", "pole_mass", "pole_com", "pole_inertia", "g")
    values = {symbol: decimal_rational(getattr(params, name)) for symbol, name in zip(symbols, names)}
    values = values if parameters == "values" else {}
    title = "cart-pole (cart 1 kg, pole 0.1 kg × 1 m uniform rod; cart force actuated)"
    return _system(
        model, values, name="cartpole", title=title if params == CartPoleParams() else "cart-pole",
        actuated_joint="cart", angle_states=(x2,),
    )


def named_system(name: str, *, parameters: ParameterMode = "values") -> SymbolicSystem:
    """One of :data:`SYSTEM_NAMES` with its default parameters; InputError for another name."""
    builders = {"acrobot": acrobot_system, "pendubot": pendubot_system, "cartpole": cartpole_system}
    if name not in builders:
        raise InputError(f"unknown system {name!r} (choose from {', '.join(SYSTEM_NAMES)})")
    return builders[name](parameters=parameters)

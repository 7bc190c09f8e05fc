r"""The three robot kinds a derivation file can ask qtoolkit to generate: ``[robot] kind = "…"``.

A *kind* robot has no URDF of its own: its URDF is generated from the file's ``[parameters]``
(by :mod:`qtoolkit.robots.urdf_gen`, a later stage), so the file must declare the parameters
that the kind needs, under the names below. This module says which names, how they map onto
the fields of the parameter classes (:class:`qtoolkit.core.params.AcrobotParams` and
``qtoolkit.model.systems.CartPoleParams``; the latter lives in a later stage, so the mapping
returns plain ``field name → value`` dicts that the caller converts) and what the generated
joints are (as :mod:`qtoolkit.robots.urdf_gen` writes them)::

    acrobot, pendubot                      cartpole

       o   link 2: CoM lc2 from the elbow      o   pole: CoM l_p from the hinge, length L_p
       |                                       |
       o   elbow, joint 2 (relative angle)     |
       |                                       |
       |   link 1: CoM lc1 from the shoulder   o   hinge 'pole', joint 2
    ---o---  shoulder, joint 1              [cart] ---> rail 'cart', joint 1, along +x

* both two-link joints and the pole's hinge turn about +y, and every link points along +z at
  zero: zero is *upright*, and a positive angle tips the link towards +x (x = l sin q,
  z = l cos q). Joint 2 of the two-link arms is the elbow angle relative to link 1;
* the cart's joint is its displacement along +x [m]; the pole's angle is from the *upward*
  vertical, positive towards +x;
* the acrobot is actuated at the elbow, the pendubot at the shoulder, the cart-pole at the cart
  (a horizontal force [N]);
* I1, I2 and I_p are moments of inertia about each link's *centre of mass*, about the joint axis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from qtoolkit.core.errors import InputError

__all__ = ["KINDS", "KIND_NAMES", "STANDARD_GRAVITY", "KindSpec", "kind_field_values", "missing_parameters"]

#: g [m/s²] when a kind's file does not declare it: standard gravity, as URDF loaders assume.
STANDARD_GRAVITY = 9.81

_TWO_LINK_CONVENTION = (
    "joint 1 'shoulder' is the angle of link 1 from the upward vertical, joint 2 'elbow' the angle "
    "of link 2 relative to link 1 [rad]; both turn about +y and are zero with the arm upright, a "
    "positive angle tipping the link towards +x (x = l sin q1, z = l cos q1)"
)


@dataclass(frozen=True)
class KindSpec:
    """What one generated kind needs and what it generates.

    Attributes
    ----------
    name : str
        ``"acrobot"``, ``"pendubot"`` or ``"cartpole"``.
    joint_names : tuple of str
        The generated URDF's joints, from the base.
    joint_kinds : tuple of str
        Their URDF types: ``"continuous"`` (an angle [rad]) or ``"prismatic"`` (a displacement [m]).
    actuated_joint : str
        The joint the single input drives.
    required : tuple of str
        Parameter names the file must declare.
    optional : dict of str to float
        Parameter names that may be declared, with the value used when they are not.
    derived_defaults : dict of str to (str, float)
        Parameter names whose value, when not declared, is a multiple of another's:
        ``{"L_p": ("l_p", 2.0)}`` is L_p = 2 l_p (a uniform rod).
    nonnegative : tuple of str
        Parameters that may be zero (damping); every other must be positive.
    convention : str
        The generated joints' zero and directions, in words.
    params_class : str
        The parameter class the fields belong to.
    field_of : dict of str to str
        Parameter name → field name of ``params_class``.
    """

    name: str
    joint_names: tuple[str, ...]
    joint_kinds: tuple[str, ...]
    actuated_joint: str
    required: tuple[str, ...]
    optional: dict[str, float]
    convention: str
    params_class: Literal["AcrobotParams", "CartPoleParams"]
    field_of: dict[str, str]
    derived_defaults: dict[str, tuple[str, float]] = field(default_factory=dict)
    nonnegative: tuple[str, ...] = ()

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Every name the kind reads: required, then optional, then derived."""
        return (*self.required, *self.optional, *self.derived_defaults)


def _two_link(name: str, actuated_joint: str) -> KindSpec:
    required = ("m1", "m2", "l1", "l2", "lc1", "lc2", "I1", "I2")
    optional = {"g": STANDARD_GRAVITY, "b1": 0.0, "b2": 0.0}
    return KindSpec(
        name=name, joint_names=("shoulder", "elbow"), joint_kinds=("continuous", "continuous"),
        actuated_joint=actuated_joint, required=required, optional=optional,
        convention=f"{_TWO_LINK_CONVENTION}; the {actuated_joint} is actuated (a torque [N·m])",
        params_class="AcrobotParams", field_of={name: name for name in (*required, *optional)},
        nonnegative=("b1", "b2"),
    )


#: The kinds by name.
KINDS: dict[str, KindSpec] = {
    "acrobot": _two_link("acrobot", "elbow"),
    "pendubot": _two_link("pendubot", "shoulder"),
    "cartpole": KindSpec(
        name="cartpole", joint_names=("cart", "pole"), joint_kinds=("prismatic", "continuous"),
        actuated_joint="cart", required=("m_c", "m_p", "l_p", "I_p"), optional={"g": STANDARD_GRAVITY},
        convention=(
            "joint 1 'cart' is the cart's displacement along +x [m], actuated by a horizontal force [N]; "
            "joint 2 'pole' is the pole's angle from the upward vertical [rad], about +y, positive "
            "towards +x (pole CoM at x + l_p sin q2, height l_p cos q2), unactuated"
        ),
        params_class="CartPoleParams",
        field_of={"m_c": "cart_mass", "m_p": "pole_mass", "l_p": "pole_com", "I_p": "pole_inertia",
                  "g": "g", "L_p": "pole_length"},
        derived_defaults={"L_p": ("l_p", 2.0)},
    ),
}
#: The kind names, in the order help texts list them.
KIND_NAMES = tuple(KINDS)


def _spec(kind: str) -> KindSpec:
    if kind not in KINDS:
        raise InputError(f"unknown robot kind {kind!r} (choose from {', '.join(KIND_NAMES)})")
    return KINDS[kind]


def missing_parameters(kind: str, names: Mapping[str, object] | tuple[str, ...]) -> tuple[str, ...]:
    """The required parameters of ``kind`` that ``names`` lacks, in the kind's order."""
    return tuple(name for name in _spec(kind).required if name not in names)


def kind_field_values(kind: str, parameters: Mapping[str, float], *, where: str = "") -> dict[str, float]:
    """Field name → value of the kind's parameter class, from a file's ``[parameters]``.

    Declared values are taken as they are; optional ones get their default and derived ones
    their multiple (see :class:`KindSpec`). Parameters the kind does not read are ignored.

    Raises
    ------
    qtoolkit.core.errors.InputError
        For an unknown kind, a missing required parameter or a non-finite value; the message
        starts with ``where`` when given.
    """
    spec = _spec(kind)
    prefix = f"{where}: " if where else ""
    missing = missing_parameters(kind, parameters)
    if missing:
        raise InputError(f"{prefix}robot kind {kind!r} needs the parameter(s) {', '.join(missing)} in [parameters]")
    values: dict[str, float] = {}
    for name in spec.parameter_names:
        if name in parameters:
            value = parameters[name]
        elif name in spec.optional:
            value = spec.optional[name]
        else:
            source, factor = spec.derived_defaults[name]
            value = factor * values[spec.field_of[source]]  # sources are required: already read
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputError(f"{prefix}parameters.{name}: must be a finite number, got {value!r}")
        values[spec.field_of[name]] = float(value)
    return values

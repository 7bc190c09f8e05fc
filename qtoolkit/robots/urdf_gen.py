r"""The one URDF generator: the acrobot, the pendubot and the cart-pole, from their parameters.

``python -m qtoolkit.robots.urdf_gen`` writes the three bundled files of
:data:`qtoolkit.robots.registry.BUNDLED_URDF_FILES` (tests check that they are current):
``urdf/acrobot_table1.urdf`` (:func:`bundled_acrobot_urdf_text`), ``urdf/pendubot_table1.urdf``
(:func:`pendubot_urdf_text`) and ``urdf/cartpole.urdf`` (:func:`cartpole_urdf_text`). Their
joint coordinates are the coordinates of :mod:`qtoolkit.model.systems` (see
:mod:`qtoolkit.core.conventions`)::

        +z (up)  o  link 2 tip, at z = l1 + l2 when upright
                 |
                 |  link 2: centre of mass at lc2 along +z of the elbow frame
                 o  elbow (continuous, axis +y), at z = l1 in the link 1 frame
                 |
                 |  link 1: centre of mass at lc1 along +z of the shoulder frame
        ---------o---------  shoulder (continuous, axis +y), at the base origin

* two-link arms (acrobot, pendubot): both joint axes are +y and both links point along +z at
  zero, so zero is upright and a positive angle tips the arm towards +x:
  x_link = l sin x1, z_link = l cos x1, as in :func:`qtoolkit.model.derivation.derive_physical`.
  Each link's inertia is given about its centre of mass with ``iyy = ixx = I`` (the joint axis);
  ``izz``, about the link's own axis, never enters planar dynamics and is set small and
  positive so that the tensor passes Drake's physical validity checks (principal moments
  positive, triangle inequality): :data:`ACROBOT_AXIAL_INERTIA_FRACTION` · I for the acrobot,
  :data:`PENDUBOT_AXIAL_INERTIA` for the pendubot;
* the cart-pole: a prismatic joint along +x (the cart position x1 [m]) and a hinge about +y (the
  pole angle x2 from the upward vertical); the pole's ``izz`` is
  :data:`CARTPOLE_POLE_AXIAL_INERTIA`, the cart's inertia that of a box of
  :data:`CART_BOX_DIMENSIONS` (it never enters: the cart only translates);
* the actuated joint is the one named by the file's single ``<transmission>`` (Drake's format:
  ``<actuator>`` and ``<joint>`` children): the acrobot's elbow, the pendubot's shoulder, the
  cart;
* the acrobot's joint damping b1, b2 is written as ``<dynamics damping>`` (Drake applies it,
  Pinocchio only parses it); the other two are undamped;
* the root link is left free: loaders fix it to the world (Pinocchio without a root joint,
  :func:`qtoolkit.robots.drake_adapter.load_multibody_acrobot` by welding it).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Literal
from xml.sax.saxutils import escape

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_atomically
from qtoolkit.core.params import TABLE1_ASSUMPTION, AcrobotParams
from qtoolkit.model.systems import CartPoleParams
from qtoolkit.robots.registry import BUNDLED_URDF_FILES, URDF_DIRECTORY

__all__ = [
    "ACROBOT_AXIAL_INERTIA_FRACTION", "ACROBOT_VISUAL_RADIUS", "CARTPOLE_POLE_AXIAL_INERTIA",
    "CART_BOX_DIMENSIONS", "CART_RAIL_LIMIT", "GENERATORS", "GENERATOR_PARAMETERS", "PENDUBOT_AXIAL_INERTIA", "acrobot_urdf_text",
    "bundled_acrobot_urdf_text", "cartpole_urdf_text", "pendubot_urdf_text", "two_link_urdf_text",
    "write_bundled_urdfs", "write_urdf"
]

#: The acrobot's izz / I of each link (the moment about the link's own axis; irrelevant for
#: planar motion, small enough for that, positive for Drake's checks).
ACROBOT_AXIAL_INERTIA_FRACTION = 1e-3
#: Radius [m] of the cylinders drawn for the acrobot's links (visual only).
ACROBOT_VISUAL_RADIUS = 0.025
#: izz [kg·m²] of each pendubot link, a thin rod along z: small, positive, and enough for
#: Drake's triangle-inequality check of rotational inertias.
PENDUBOT_AXIAL_INERTIA = 1e-6
#: izz [kg·m²] of the cart-pole's pole, a thin rod along z (as :data:`PENDUBOT_AXIAL_INERTIA`).
CARTPOLE_POLE_AXIAL_INERTIA = 1e-6
#: Size [m] (along x, y, z) of the box whose inertia the cart is given.
CART_BOX_DIMENSIONS = (0.3, 0.2, 0.1)
#: The cart's rail limits, written into the prismatic joint's ``<limit>`` (position [m], effort
#: [N], velocity [m/s]): far beyond any motion, since the dynamics have no limits.
CART_RAIL_LIMIT = "1e6"

#: This module's import path, which the generated files name (``__name__`` is ``"__main__"``
#: when it runs as ``python -m``).
_MODULE = __spec__.name if __spec__ is not None else __name__


def _number(value: float) -> str:
    # repr is the shortest text that reads back to the same double, so the URDF carries the
    # parameters exactly (0.083 stays "0.083").
    return repr(float(value))


def _xml_comment(text: str) -> str:
    if "--" in text:
        raise InputError("a URDF comment must not contain '--'")
    return f"<!-- {text} -->"


def _inertial(mass: float, com_z: float, ixx: float, iyy: float, izz: float, indent: str) -> str:
    return (
        f"{indent}<inertial>\n"
        f'{indent}  <origin xyz="0 0 {_number(com_z)}" rpy="0 0 0"/>\n'
        f'{indent}  <mass value="{_number(mass)}"/>\n'
        f'{indent}  <inertia ixx="{_number(ixx)}" ixy="0" ixz="0" iyy="{_number(iyy)}" iyz="0" '
        f'izz="{_number(izz)}"/>\n'
        f"{indent}</inertial>\n"
    )


def _link(name: str, mass: float, com_z: float, ixx: float, iyy: float, izz: float) -> str:
    return f'  <link name="{name}">\n' + _inertial(mass, com_z, ixx, iyy, izz, "    ") + "  </link>\n"


def _joint(
    name: str, kind: str, parent: str, child: str, *, z: str = "0", axis: str = "0 1 0", extra: str = ""
) -> str:
    """A joint whose origin is ``z`` [m] (text, as written) above its parent's frame."""
    return (
        f'  <joint name="{name}" type="{kind}">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="0 0 {z}" rpy="0 0 0"/>\n'
        f'    <axis xyz="{axis}"/>\n'
        f"{extra}"
        "  </joint>\n"
    )


def _transmission(joint: str, actuator: str) -> str:
    return (
        f'  <transmission type="SimpleTransmission" name="{joint}_transmission">\n'
        f'    <actuator name="{actuator}"/>\n'
        f'    <joint name="{joint}"/>\n'
        f"    <mechanicalReduction>1</mechanicalReduction>\n"
        f"  </transmission>\n"
    )


# -- the acrobot ---------------------------------------------------------------------------------------


def _acrobot_link(name: str, mass: float, centre: float, inertia: float, length: float) -> str:
    return (
        f'  <link name="{name}">\n'
        + _inertial(mass, centre, inertia, inertia, ACROBOT_AXIAL_INERTIA_FRACTION * inertia, "    ")
        + "    <visual>\n"
        f'      <origin xyz="0 0 {_number(length / 2)}" rpy="0 0 0"/>\n'
        "      <geometry>\n"
        f'        <cylinder length="{_number(length)}" radius="{_number(ACROBOT_VISUAL_RADIUS)}"/>\n'
        "      </geometry>\n"
        "    </visual>\n"
        "  </link>\n"
    )


def _acrobot_joint(name: str, parent: str, child: str, height: float, damping: float) -> str:
    dynamics = f'    <dynamics damping="{_number(damping)}"/>\n'
    return _joint(name, "continuous", parent, child, z=_number(height), extra=dynamics)


def acrobot_urdf_text(
    params: AcrobotParams, *, robot_name: str = "acrobot", comments: tuple[str, ...] = ()
) -> str:
    """URDF text of the planar acrobot with ``params`` (see the module docstring for the frames).

    Parameters
    ----------
    params : AcrobotParams
        Masses, lengths, centres of mass, inertias about the centres of mass, damping. Gravity
        is not part of a URDF (loaders use 9.81 m/s² along −z).
    robot_name : str
        The ``<robot name>``.
    comments : tuple of str
        Lines written as XML comments after the declaration (``--`` is not allowed in them).

    Returns
    -------
    str
        The URDF, ending with a newline.
    """
    if not isinstance(params, AcrobotParams):
        raise TypeError(f"acrobot_urdf_text needs AcrobotParams, got {type(params).__name__}")
    header = [_xml_comment(line) for line in comments]
    body = (
        f'<robot name="{escape(robot_name)}">\n'
        '  <link name="base"/>\n'
        + _acrobot_link("upper_link", params.m1, params.lc1, params.I1, params.l1)
        + _acrobot_link("lower_link", params.m2, params.lc2, params.I2, params.l2)
        + _acrobot_joint("shoulder", "base", "upper_link", 0.0, params.b1)
        + _acrobot_joint("elbow", "upper_link", "lower_link", params.l1, params.b2)
        + _transmission("elbow", "elbow")
        + "</robot>\n"
    )
    return "\n".join(['<?xml version="1.0"?>', *header, body])


def bundled_acrobot_urdf_text() -> str:
    """The text that ``urdf/acrobot_table1.urdf`` must contain: Table I, with its assumption."""
    return acrobot_urdf_text(
        AcrobotParams.table1(),
        robot_name="acrobot_table1",
        comments=(
            f"Generated by {_MODULE}.bundled_acrobot_urdf_text() from AcrobotParams.table1(); "
            f"do not edit, regenerate with `python -m {_MODULE}`.",
            "The paper's Table I acrobot: l1 = 1 m, l2 = 2 m, m1 = 1 kg, m2 = 2 kg, "
            "I1 = 0.083 kg m^2, I2 = 0.667 kg m^2 (about the centres of mass), no damping.",
            "Assumption: " + TABLE1_ASSUMPTION,
            "Joint angles are the paper's (x1, x2): axes +y, links along +z, zero = upright; "
            "only the elbow is actuated.",
        ),
    )


# -- the pendubot and the cart-pole ----------------------------------------------------------------------


def two_link_urdf_text(
    params: AcrobotParams, *, actuated_joint: Literal["shoulder", "elbow"], robot_name: str, header: str
) -> str:
    """URDF text of an undamped planar two-link arm (joints ``shoulder`` and ``elbow``, about +y),
    each link's izz :data:`PENDUBOT_AXIAL_INERTIA`."""
    if actuated_joint not in ("shoulder", "elbow"):
        raise InputError(f"actuated_joint must be 'shoulder' or 'elbow', got {actuated_joint!r}")
    if params.b1 != 0.0 or params.b2 != 0.0:
        raise InputError("the generated two-link URDFs are undamped; got b1, b2 ≠ 0")
    return (
        '<?xml version="1.0"?>\n'
        f"<!--\n{header}\n-->\n"
        f'<robot name="{robot_name}">\n'
        '  <link name="base"/>\n'
        + _link("link1", params.m1, params.lc1, params.I1, params.I1, PENDUBOT_AXIAL_INERTIA)
        + _link("link2", params.m2, params.lc2, params.I2, params.I2, PENDUBOT_AXIAL_INERTIA)
        + _joint("shoulder", "continuous", "base", "link1")
        + _joint("elbow", "continuous", "link1", "link2", z=_number(params.l1))
        + _transmission(actuated_joint, f"{actuated_joint}_actuator")
        + "</robot>\n"
    )


def pendubot_urdf_text(params: AcrobotParams | None = None) -> str:
    """The pendubot: Table I links (unless given), shoulder actuated."""
    params = AcrobotParams.table1() if params is None else params
    values = ", ".join(f"{name} = {value:g}" for name, value in params.as_dict().items())
    header = (
        f"  Generated by {_MODULE}.pendubot_urdf_text (python -m {_MODULE});\n"
        "  do not edit. The pendubot: the paper's Table I links with the SHOULDER actuated.\n"
        f"  Parameters (SI): {values}.\n"
        f"  {TABLE1_ASSUMPTION}\n"
        "  Joint angles are the paper's x1 (from the upward vertical) and x2 (elbow); I about the CoM."
    )
    return two_link_urdf_text(params, actuated_joint="shoulder", robot_name="pendubot_table1", header=header)


def cartpole_urdf_text(params: CartPoleParams | None = None) -> str:
    """The cart-pole of :class:`qtoolkit.model.systems.CartPoleParams` (defaults unless given)."""
    params = CartPoleParams() if params is None else params
    length, width, height = CART_BOX_DIMENSIONS
    header = (
        f"  Generated by {_MODULE}.cartpole_urdf_text (python -m {_MODULE});\n"
        "  do not edit. A cart on a rail along +x (prismatic joint 'cart', actuated by a force)\n"
        "  carrying a pole on an unactuated hinge about +y ('pole', angle from the upward vertical).\n"
        f"  Parameters (SI): cart mass {params.cart_mass:g} kg, pole mass {params.pole_mass:g} kg,\n"
        f"  pole length {params.pole_length:g} m, hinge to pole CoM {params.pole_com:g} m,\n"
        f"  pole inertia about its CoM {params.pole_inertia:.6g} kg m^2 (uniform rod m L^2/12 by default).\n"
        f"  The cart's inertia tensor (a {length:g} x {width:g} x {height:g} m box) never enters: the cart only translates."
    )
    cart_inertia = {
        "ixx": params.cart_mass * (width**2 + height**2) / 12.0,
        "iyy": params.cart_mass * (length**2 + height**2) / 12.0,
        "izz": params.cart_mass * (length**2 + width**2) / 12.0,
    }
    limit = CART_RAIL_LIMIT
    return (
        '<?xml version="1.0"?>\n'
        f"<!--\n{header}\n-->\n"
        '<robot name="cartpole">\n'
        '  <link name="rail"/>\n'
        + _link("cart", params.cart_mass, 0.0, cart_inertia["ixx"], cart_inertia["iyy"], cart_inertia["izz"])
        + _link("pole", params.pole_mass, params.pole_com, params.pole_inertia, params.pole_inertia,
                CARTPOLE_POLE_AXIAL_INERTIA)
        + _joint("cart", "prismatic", "rail", "cart", axis="1 0 0",
                 extra=f'    <limit lower="-{limit}" upper="{limit}" effort="{limit}" velocity="{limit}"/>\n')
        + _joint("pole", "continuous", "cart", "pole")
        + _transmission("cart", "cart_actuator")
        + "</robot>\n"
    )


# -- the bundled files -----------------------------------------------------------------------------------

#: The generator of each bundled file of :data:`qtoolkit.robots.registry.BUNDLED_URDF_FILES`.
#: The parameters each bundled file is generated from.
GENERATOR_PARAMETERS: dict[str, Callable[[], object]] = {
    "acrobot": AcrobotParams.table1, "pendubot": AcrobotParams.table1, "cartpole": CartPoleParams,
}
GENERATORS: dict[str, Callable[[], str]] = {
    "acrobot": bundled_acrobot_urdf_text, "pendubot": pendubot_urdf_text, "cartpole": cartpole_urdf_text,
}


def write_urdf(path: str | Path, text: str) -> Path:
    """Write URDF text atomically (see :mod:`qtoolkit.core.files`); the folder must exist."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"cannot write {path}: folder {path.parent} does not exist")
    return write_atomically(path, text)


def write_bundled_urdfs(directory: Path = URDF_DIRECTORY) -> list[Path]:
    """(Re)write the bundled URDFs into ``directory``; returns their paths."""
    return [write_urdf(Path(directory) / BUNDLED_URDF_FILES[name], generate()) for name, generate in GENERATORS.items()]


def main() -> int:
    """Regenerate the bundled URDFs."""
    for path in write_bundled_urdfs():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

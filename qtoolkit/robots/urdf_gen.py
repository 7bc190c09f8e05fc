r"""Generate a planar acrobot URDF from :class:`~qtoolkit.core.params.AcrobotParams`.

The generated robot is built so that its joint angles *are* the paper's (x1, x2) (see
:mod:`qtoolkit.core.conventions`)::

        +z (up)  o  link 2 tip, at z = l1 + l2 when upright
                 |
                 |  lower_link: centre of mass at lc2 along +z of the elbow frame
                 o  elbow (continuous, axis +y, actuated), at z = l1 in the upper_link frame
                 |
                 |  upper_link: centre of mass at lc1 along +z of the shoulder frame
        ---------o---------  shoulder (continuous, axis +y), at the base origin

* both joint axes are +y and both links point along +z at zero, so zero is upright and a
  positive angle tips the arm towards +x: x_link = l sin x1, z_link = l cos x1, as in
  :func:`qtoolkit.model.derivation.derive_physical`;
* each link's inertia is given about its centre of mass with ``iyy = I`` (the joint axis) and
  ``ixx = I``; ``izz`` (about the link's own axis) never enters planar dynamics and is set to
  the small positive ``AXIAL_INERTIA_FRACTION * I`` so that the tensor passes Drake's physical
  validity checks (principal moments positive, triangle inequality);
* only the elbow is actuated, declared by a ``<transmission>`` as in Drake's ``Acrobot.urdf``;
* joint damping b1, b2 is written as ``<dynamics damping>`` (Drake applies it, Pinocchio only
  parses it);
* the root link ``base`` is left free: loaders fix it to the world (Pinocchio without a root
  joint, :class:`qtoolkit.robots.drake_adapter.DrakeMultibodyEvaluator` by welding it).

``urdf/acrobot_table1.urdf`` is this module's output for :meth:`AcrobotParams.table1`;
regenerate it with ``python -m qtoolkit.robots.urdf_gen`` (a test checks that the file is current).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import escape

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import write_atomically
from qtoolkit.core.params import TABLE1_ASSUMPTION, AcrobotParams

#: izz / I of each link (the moment about the link's own axis; irrelevant for planar motion).
AXIAL_INERTIA_FRACTION = 1e-3
#: Radius [m] of the cylinders drawn for the links (visual only).
VISUAL_RADIUS = 0.025

#: The bundled Table I URDF, in the repository's ``urdf/`` folder.
BUNDLED_URDF_PATH = Path(__file__).resolve().parents[2] / "urdf" / "acrobot_table1.urdf"


def bundled_urdf_path() -> Path:
    """Path of ``urdf/acrobot_table1.urdf``; :class:`InputError` if the file is missing."""
    if not BUNDLED_URDF_PATH.is_file():
        raise InputError(
            f"the bundled URDF {BUNDLED_URDF_PATH} is missing; regenerate it with "
            "`python -m qtoolkit.robots.urdf_gen`"
        )
    return BUNDLED_URDF_PATH


def _number(value: float) -> str:
    # repr is the shortest text that reads back to the same double, so the URDF carries the
    # parameters exactly (0.083 stays "0.083").
    return repr(float(value))


def _xml_comment(text: str) -> str:
    if "--" in text:
        raise InputError("a URDF comment must not contain '--'")
    return f"<!-- {text} -->"


def _link(name: str, mass: float, centre: float, inertia: float, length: float) -> str:
    axial = AXIAL_INERTIA_FRACTION * inertia
    return f"""  <link name="{name}">
    <inertial>
      <origin xyz="0 0 {_number(centre)}" rpy="0 0 0"/>
      <mass value="{_number(mass)}"/>
      <inertia ixx="{_number(inertia)}" ixy="0" ixz="0" iyy="{_number(inertia)}" iyz="0" izz="{_number(axial)}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 {_number(length / 2)}" rpy="0 0 0"/>
      <geometry>
        <cylinder length="{_number(length)}" radius="{_number(VISUAL_RADIUS)}"/>
      </geometry>
    </visual>
  </link>
"""


def _joint(name: str, parent: str, child: str, height: float, damping: float) -> str:
    return f"""  <joint name="{name}" type="continuous">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="0 0 {_number(height)}" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="{_number(damping)}"/>
  </joint>
"""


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
        + _link("upper_link", params.m1, params.lc1, params.I1, params.l1)
        + _link("lower_link", params.m2, params.lc2, params.I2, params.l2)
        + _joint("shoulder", "base", "upper_link", 0.0, params.b1)
        + _joint("elbow", "upper_link", "lower_link", params.l1, params.b2)
        + """  <transmission type="SimpleTransmission" name="elbow_transmission">
    <actuator name="elbow"/>
    <joint name="elbow"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
"""
    )
    return "\n".join(['<?xml version="1.0"?>', *header, body])


def bundled_urdf_text() -> str:
    """The text that ``urdf/acrobot_table1.urdf`` must contain: Table I, with its assumption."""
    return acrobot_urdf_text(
        AcrobotParams.table1(),
        robot_name="acrobot_table1",
        comments=(
            "Generated by qtoolkit.robots.urdf_gen.bundled_urdf_text() from AcrobotParams.table1(); "
            "do not edit, regenerate with `python -m qtoolkit.robots.urdf_gen`.",
            "The paper's Table I acrobot: l1 = 1 m, l2 = 2 m, m1 = 1 kg, m2 = 2 kg, "
            "I1 = 0.083 kg m^2, I2 = 0.667 kg m^2 (about the centres of mass), no damping.",
            "Assumption: " + TABLE1_ASSUMPTION,
            "Joint angles are the paper's (x1, x2): axes +y, links along +z, zero = upright; "
            "only the elbow is actuated.",
        ),
    )


def write_urdf(path: str | Path, text: str) -> Path:
    """Write URDF text atomically (see :mod:`qtoolkit.core.files`); the folder must exist."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"cannot write {path}: folder {path.parent} does not exist")
    return write_atomically(path, text)


def main() -> int:
    """Regenerate ``urdf/acrobot_table1.urdf``."""
    path = write_urdf(BUNDLED_URDF_PATH, bundled_urdf_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The MuJoCo adapter: every term of the equations of motion against Pinocchio on the bundled and
example-robot-data URDFs, each pitfall of MuJoCo's URDF importer that the adapter handles, and
the URDFs it refuses."""

from __future__ import annotations

from functools import cache

import mujoco
import numpy as np
import pinocchio
import pytest

from qtoolkit.core.errors import InputError
from qtoolkit.robots.drake_adapter import drake_acrobot_urdf_path
from qtoolkit.robots.mujoco_adapter import (
    DISABLED,
    MUJOCO_VERSION,
    MujocoChain,
    mujoco_urdf_text,
)
from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model
from qtoolkit.robots.registry import URDF_DIRECTORY, example_robot_data_urdf_path
from qtoolkit.robots.urdf_io import UrdfDocument, parse_urdf_text, read_urdf

#: Gravity [m/s²] of every model here: not 9.81, so that a model keeping a default would show.
GRAVITY = 9.7
#: Samples per robot, and their seed.
SAMPLES = 20
SEED = 20250611
#: Relative agreement of MuJoCo and Pinocchio, relative to the largest magnitude the quantity
#: takes over the samples: both are exact rigid-body algorithms in double precision, which agree
#: to ~3e-15 (measured); a wrong frame, inertia, sign or joint map misses by far more.
RELATIVE_AGREEMENT = 1e-10
#: Step [rad, m] of the central differences of the potential energy, and their relative
#: tolerance: truncation h² V''' ~ 1e-12 plus rounding eps V / h ~ 1e-10, relative to |φ|.
FINITE_DIFFERENCE_STEP = 1e-6
FINITE_DIFFERENCE_TOLERANCE = 1e-7

#: Rotated inertials with products of inertia, tilted joint frames and axes, joints declared out
#: of chain order: the inertia-treatment test (a link frame and its principal axes never coincide).
ROTATED_INERTIA_URDF = """<?xml version="1.0"?>
<robot name="rotated_inertia">
  <link name="base"/>
  <link name="first">
    <inertial>
      <origin xyz="0.1 -0.05 0.4" rpy="0.3 -0.7 1.1"/>
      <mass value="1.3"/>
      <inertia ixx="0.05" iyy="0.04" izz="0.03" ixy="0.004" ixz="-0.003" iyz="0.002"/>
    </inertial>
  </link>
  <link name="second">
    <inertial>
      <origin xyz="-0.02 0.03 0.6" rpy="-1.2 0.4 2.5"/>
      <mass value="0.8"/>
      <inertia ixx="0.09" iyy="0.07" izz="0.04" ixy="-0.006" ixz="0.005" iyz="-0.004"/>
    </inertial>
  </link>
  <link name="third">
    <inertial>
      <origin xyz="0.05 0.01 0.2" rpy="0.9 1.3 -0.4"/>
      <mass value="0.5"/>
      <inertia ixx="0.011" iyy="0.013" izz="0.007" ixy="0.001" ixz="0.0015" iyz="-0.002"/>
    </inertial>
  </link>
  <joint name="slider" type="prismatic">
    <parent link="second"/>
    <child link="third"/>
    <origin xyz="0 0.1 0.9" rpy="0.5 0 -0.3"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-2" upper="2" effort="10" velocity="10"/>
  </joint>
  <joint name="hip" type="continuous">
    <parent link="base"/>
    <child link="first"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.2 -0.1 0.4"/>
    <axis xyz="0 0.6 0.8"/>
  </joint>
  <joint name="knee" type="revolute">
    <parent link="first"/>
    <child link="second"/>
    <origin xyz="0.05 0 0.8" rpy="-0.3 0.6 0.1"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
    <dynamics damping="0.15"/>
  </joint>
</robot>
"""

#: Every other pitfall of the importer at once: an implicit ``world`` link (Drake's style), mesh
#: files that do not exist, narrow and degenerate limits, dry friction, a massive link and a
#: massless link welded by fixed joints, and a ``<mujoco>`` element asking for the compiler
#: options that would replace declared inertias.
PITFALLS_URDF = """<?xml version="1.0"?>
<robot name="pitfalls">
  <mujoco><compiler balanceinertia="true" inertiafromgeom="true" fusestatic="true" discardvisual="false"/></mujoco>
  <link name="base">
    <visual><geometry><mesh filename="package://no_such_package/meshes/base.stl"/></geometry></visual>
    <collision><geometry><mesh filename="meshes/missing_base.dae"/></geometry></collision>
  </link>
  <link name="cart">
    <inertial>
      <origin xyz="0.02 0 0.01" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><box size="0.3 0.2 0.1"/></geometry></collision>
  </link>
  <link name="payload">
    <inertial>
      <origin xyz="0 0.1 0.05" rpy="0.2 0.3 0.4"/>
      <mass value="0.4"/>
      <inertia ixx="0.003" iyy="0.002" izz="0.004" ixy="0.0002" ixz="0" iyz="-0.0001"/>
    </inertial>
    <collision><geometry><mesh filename="package://no_such_package/meshes/payload.stl"/></geometry></collision>
  </link>
  <link name="bracket"/>
  <link name="arm">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.06" iyy="0.06" izz="0.001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual><geometry><cylinder length="1" radius="0.02"/></geometry></visual>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0.01 0.3" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.0005" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="weld" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
  </joint>
  <joint name="rail" type="prismatic">
    <parent link="base"/>
    <child link="cart"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.05" effort="100" velocity="10"/>
    <dynamics damping="0.2" friction="0.3"/>
  </joint>
  <joint name="payload_mount" type="fixed">
    <parent link="cart"/>
    <child link="payload"/>
    <origin xyz="0.1 0 0.05" rpy="0 0 0.5"/>
  </joint>
  <joint name="bracket_mount" type="fixed">
    <parent link="cart"/>
    <child link="bracket"/>
    <origin xyz="0 0.05 0.1" rpy="0.1 0 0"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="bracket"/>
    <child link="arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="10" velocity="10"/>
    <dynamics damping="0.05" friction="0.4"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0" effort="0" velocity="0"/>
  </joint>
</robot>
"""


def _locate(name: str) -> UrdfDocument:
    if name in ("acrobot_table1", "pendubot_table1", "cartpole"):
        return read_urdf(URDF_DIRECTORY / f"{name}.urdf")
    if name.startswith("double_pendulum"):
        return read_urdf(example_robot_data_urdf_path(f"{name}.urdf"))
    if name == "drake_acrobot":
        return read_urdf(drake_acrobot_urdf_path())
    return parse_urdf_text({"rotated_inertia": ROTATED_INERTIA_URDF, "pitfalls": PITFALLS_URDF}[name],
                           path=f"{name}.urdf")


ROBOTS = ("acrobot_table1", "pendubot_table1", "cartpole", "double_pendulum", "double_pendulum_continuous",
          "drake_acrobot", "rotated_inertia", "pitfalls")
QUANTITIES = ("mass_matrix", "coriolis", "gravity_torque", "accelerations", "kinetic_energy")


class PinocchioReference:
    """Pinocchio's terms of one URDF, in the joint coordinates and order of a :class:`MujocoChain`.

    Pinocchio's velocity indices are found by joint name; continuous joints' (cos, sin)
    configurations come from ``integrate_from_neutral``; Pinocchio does not apply damping, so the
    accelerations take τ − D v with D from Pinocchio's own reading of the URDF.
    """

    def __init__(self, document: UrdfDocument, joint_names: tuple[str, ...]) -> None:
        self.model = build_pinocchio_model(document, gravity=GRAVITY)
        self.adapter = PinocchioAdapter(self.model)
        self.indices = [self.model.joints[self.model.getJointId(name)].idx_v for name in joint_names]
        assert self.model.nv == len(joint_names)
        self.damping = np.array(self.model.damping)[self.indices]

    def _velocity(self, values) -> np.ndarray:
        out = np.zeros(self.model.nv)
        out[self.indices] = values
        return out

    def _configuration(self, q) -> np.ndarray:
        return self.adapter.integrate_from_neutral(self._velocity(q))

    def mass_matrix(self, q) -> np.ndarray:
        return self.adapter.mass_matrix(self._configuration(q))[np.ix_(self.indices, self.indices)]

    def coriolis(self, q, v) -> np.ndarray:
        return self.adapter.bias(self._configuration(q), self._velocity(v))[self.indices]

    def gravity_torque(self, q) -> np.ndarray:
        return self.adapter.gravity_torque(self._configuration(q))[self.indices]

    def accelerations(self, q, v, tau) -> np.ndarray:
        return self.adapter.forward_dynamics(
            self._configuration(q), self._velocity(v), self._velocity(tau - self.damping * v))[self.indices]

    def kinetic_energy(self, q, v) -> float:
        return float(pinocchio.computeKineticEnergy(self.model, self.adapter.data, self._configuration(q),
                                                    self._velocity(v)))

    def potential_energy(self, q) -> float:
        return float(pinocchio.computePotentialEnergy(self.model, self.adapter.data, self._configuration(q)))


@cache
def chain_of(name: str) -> MujocoChain:
    return MujocoChain.from_urdf(_locate(name), gravity=GRAVITY)


@cache
def reference_of(name: str) -> PinocchioReference:
    return PinocchioReference(_locate(name), chain_of(name).joint_names)


@cache
def states_of(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, v, τ), each (SAMPLES, n): q uniform in [−π, π) (rad or m), v normal with σ = 3, τ uniform in ±5."""
    rng = np.random.default_rng(SEED)
    n = len(chain_of(name).joint_names)
    return (rng.uniform(-np.pi, np.pi, (SAMPLES, n)), rng.normal(0.0, 3.0, (SAMPLES, n)),
            rng.uniform(-5.0, 5.0, (SAMPLES, n)))


def _arguments(quantity: str, q, v, tau) -> tuple:
    return {"mass_matrix": (q,), "gravity_torque": (q,), "potential_energy": (q,), "coriolis": (q, v),
            "kinetic_energy": (q, v), "accelerations": (q, v, tau)}[quantity]


def assert_agree(mine: np.ndarray, reference: np.ndarray, *, what: str) -> None:
    scale = max(float(np.max(np.abs(reference))), np.finfo(float).tiny)
    np.testing.assert_allclose(mine, reference, rtol=RELATIVE_AGREEMENT, atol=RELATIVE_AGREEMENT * scale,
                               err_msg=what)


@pytest.mark.parametrize("quantity", QUANTITIES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_agrees_with_pinocchio(robot: str, quantity: str) -> None:
    chain, reference = chain_of(robot), reference_of(robot)
    mine, theirs = [], []
    for q, v, tau in zip(*states_of(robot)):
        arguments = _arguments(quantity, q, v, tau)
        mine.append(getattr(chain, quantity)(*arguments))
        theirs.append(getattr(reference, quantity)(*arguments))
    assert_agree(np.array(mine), np.array(theirs), what=f"{robot} {quantity}")


@pytest.mark.parametrize("robot", ROBOTS)
def test_potential_energy_agrees_with_pinocchio_up_to_a_constant(robot: str) -> None:
    """MuJoCo counts static links welded to the world, Pinocchio does not: a constant offset."""
    chain, reference = chain_of(robot), reference_of(robot)
    q_samples = states_of(robot)[0]
    mine = np.array([chain.potential_energy(q) for q in q_samples])
    theirs = np.array([reference.potential_energy(q) for q in q_samples])
    scale = float(np.max(np.abs(theirs)))
    assert np.ptp(mine - theirs) <= RELATIVE_AGREEMENT * scale
    assert np.ptp(theirs) > 0.1 * scale  # the samples move the masses: the comparison has content


@pytest.mark.parametrize("robot", ROBOTS)
def test_accelerations_are_the_equations_of_motion_and_nothing_else(robot: str) -> None:
    """q̈ = M⁻¹(τ − C v − D v − φ) from the chain's own terms: no limit, friction or contact force."""
    chain = chain_of(robot)
    for q, v, tau in zip(*states_of(robot)):
        expected = np.linalg.solve(chain.mass_matrix(q),
                                   tau - chain.coriolis(q, v) - chain.damping_force(v) - chain.gravity_torque(q))
        assert_agree(chain.accelerations(q, v, tau), expected, what=robot)


@pytest.mark.parametrize("robot", ROBOTS)
def test_gravity_torque_is_plus_the_gradient_of_the_potential_energy(robot: str) -> None:
    chain = chain_of(robot)
    for q in states_of(robot)[0][:5]:
        steps = FINITE_DIFFERENCE_STEP * np.eye(len(q))
        gradient = np.array([(chain.potential_energy(q + step) - chain.potential_energy(q - step))
                             / (2 * FINITE_DIFFERENCE_STEP) for step in steps])
        phi = chain.gravity_torque(q)
        np.testing.assert_allclose(phi, gradient, rtol=0,
                                   atol=FINITE_DIFFERENCE_TOLERANCE * max(float(np.max(np.abs(phi))), 1.0))


@pytest.mark.parametrize("robot", ROBOTS)
def test_coriolis_is_quadratic_in_the_rates_and_kinetic_energy_is_half_v_m_v(robot: str) -> None:
    chain = chain_of(robot)
    q, v, _ = (samples[0] for samples in states_of(robot))
    assert np.array_equal(chain.coriolis(q, np.zeros_like(v)), np.zeros_like(v))  # gravity really disabled
    assert_agree(chain.coriolis(q, 2 * v), 4 * chain.coriolis(q, v), what=robot)
    assert chain.kinetic_energy(q, v) == pytest.approx(0.5 * v @ chain.mass_matrix(q) @ v,
                                                       rel=RELATIVE_AGREEMENT)


@pytest.mark.parametrize(("robot", "names", "kinds", "damping"), [
    ("acrobot_table1", ("shoulder", "elbow"), ("revolute", "revolute"), (0.0, 0.0)),
    ("pendubot_table1", ("shoulder", "elbow"), ("revolute", "revolute"), (0.0, 0.0)),
    ("cartpole", ("cart", "pole"), ("prismatic", "revolute"), (0.0, 0.0)),
    ("double_pendulum", ("joint1", "joint2"), ("revolute", "revolute"), (0.05, 0.05)),
    ("double_pendulum_continuous", ("joint1", "joint2"), ("revolute", "revolute"), (0.05, 0.05)),
    ("drake_acrobot", ("shoulder", "elbow"), ("revolute", "revolute"), (0.1, 0.1)),
    ("rotated_inertia", ("hip", "knee", "slider"), ("revolute", "revolute", "prismatic"), (0.0, 0.15, 0.0)),
    ("pitfalls", ("rail", "shoulder", "elbow"), ("prismatic", "revolute", "revolute"), (0.2, 0.05, 0.0)),
])
def test_joints_in_chain_order_and_their_damping(robot, names, kinds, damping) -> None:
    chain = chain_of(robot)
    assert chain.joint_names == names
    assert chain.joint_kinds == kinds
    assert np.array_equal(chain.damping, damping)
    assert np.array_equal(chain.damping, reference_of(robot).damping)
    v = np.arange(1.0, len(names) + 1.0)
    assert np.allclose(chain.damping_force(v), np.array(damping) * v, rtol=1e-15, atol=0)


def test_declared_inertias_reach_mujoco_as_written() -> None:
    """Each body's principal inertia, rotated back, is the URDF tensor rotated by its rpy (to rounding)."""
    document, chain = _locate("rotated_inertia"), chain_of("rotated_inertia")
    for link in document.root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        rpy = [float(value) for value in inertial.find("origin").get("rpy").split()]
        rotation = pinocchio.rpy.rpyToMatrix(*rpy)
        entries = {key: float(value) for key, value in inertial.find("inertia").attrib.items()}
        declared = np.array([[entries["ixx"], entries["ixy"], entries["ixz"]],
                             [entries["ixy"], entries["iyy"], entries["iyz"]],
                             [entries["ixz"], entries["iyz"], entries["izz"]]])
        body = chain.model.body(link.get("name"))
        principal_axes = np.zeros(9)
        mujoco.mju_quat2Mat(principal_axes, body.iquat)
        principal_axes = principal_axes.reshape(3, 3)
        compiled = principal_axes @ np.diag(body.inertia) @ principal_axes.T
        np.testing.assert_allclose(compiled, rotation @ declared @ rotation.T, rtol=0,
                                   atol=1e-14 * np.max(np.abs(declared)))
        assert float(body.mass[0]) == float(inertial.find("mass").get("value"))


def test_the_compiled_model_has_no_geometry_limits_armature_or_constraints() -> None:
    chain = chain_of("pitfalls")
    model = chain.model
    assert model.ngeom == 0
    assert not np.any(model.jnt_limited)
    assert np.array_equal(model.dof_armature, np.zeros(3))
    assert model.opt.disableflags & DISABLED == DISABLED
    assert np.array_equal(model.dof_frictionloss[[model.joint(name).dofadr[0] for name in chain.joint_names]],
                          [0.3, 0.4, 0.0])  # read by the importer, and inert only because constraints are off
    assert {model.body(index).name for index in range(model.nbody)} == {
        "world", "base", "cart", "payload", "bracket", "arm", "forearm"}  # no fusion: one body per link
    text = mujoco_urdf_text(_locate("pitfalls"))
    assert 'balanceinertia="false"' in text and 'fusestatic="false"' in text and "<limit" not in text


def test_the_pitfall_states_lie_outside_the_declared_limits() -> None:
    """So that the agreement on ``pitfalls`` shows limits exert no force, also outside the range."""
    q = states_of("pitfalls")[0]
    assert np.mean(np.abs(q[:, 0]) > 0.05) > 0.5 and np.mean(np.abs(q[:, 1]) > 0.1) > 0.5
    assert np.all(q[:, 2] != 0.0)


_LINK = ('<link name="{0}"><inertial><mass value="1"/><origin xyz="0 0 0.5"/>'
         '<inertia ixx="0.1" iyy="0.1" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
_INVALID_INERTIA_LINK = ('<link name="a"><inertial><mass value="1"/>'
                         '<inertia ixx="1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _joint(name: str, kind: str, parent: str, child: str, extra: str = "") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 1 0"/>{extra}</joint>')


def _robot(*parts: str) -> str:
    return '<robot name="r">' + "".join(parts) + "</robot>"


_BASE = '<link name="base"/>'

#: Each bad URDF, and what its one-line error must say.
BAD_URDFS = {
    "malformed_xml": ('<robot name="r"><link name="a"></robot>', "malformed XML"),
    "floating": (_robot(_BASE, _LINK.format("a"), _joint("j", "floating", "base", "a")), "'floating'"),
    "planar": (_robot(_BASE, _LINK.format("a"), _joint("j", "planar", "base", "a")), "'planar'"),
    "branch": (_robot(_BASE, _LINK.format("a"), _LINK.format("b"), _LINK.format("c"),
                      _joint("j1", "continuous", "base", "a"), _joint("j2", "continuous", "a", "b"),
                      _joint("j3", "continuous", "a", "c")), "serial chain"),
    "mimic": (_robot(_BASE, _LINK.format("a"), _LINK.format("b"), _joint("j1", "continuous", "base", "a"),
                     _joint("j2", "continuous", "a", "b", '<mimic joint="j1"/>')), "mimics"),
    "two_roots": (_robot(_BASE, _LINK.format("a"), _LINK.format("loose"), _joint("j1", "continuous", "base", "a")),
                  "2 root links"),
    "no_joint": (_robot(_LINK.format("a")), "no revolute"),
    "massless_moving_link": (_robot(_BASE, '<link name="a"/>', _LINK.format("b"), _joint("j1", "continuous", "base", "a"),
                                    _joint("j2", "continuous", "a", "b")), "MuJoCo could not compile"),
    "undefined_link": (_robot(_BASE, _joint("j1", "continuous", "base", "a")), "MuJoCo could not compile"),
    "repeated_link": (_robot(_BASE, _LINK.format("a"), _LINK.format("a"), _joint("j1", "continuous", "base", "a")),
                      "MuJoCo could not compile"),
    "invalid_inertia": (_robot(_BASE, _INVALID_INERTIA_LINK, _joint("j1", "continuous", "base", "a")),
                        "physically invalid inertia"),
}


@pytest.mark.parametrize("case", BAD_URDFS)
def test_bad_urdfs_raise_one_line_input_errors(case: str) -> None:
    text, reason = BAD_URDFS[case]
    with pytest.raises(InputError) as caught:
        MujocoChain.from_urdf(parse_urdf_text(text, path=f"{case}.urdf"), gravity=GRAVITY)
    message = str(caught.value)
    assert reason in message and f"{case}.urdf" in message and "\n" not in message


def test_bad_inputs_raise_input_errors() -> None:
    chain = chain_of("acrobot_table1")
    with pytest.raises(InputError, match="shape"):
        chain.mass_matrix([0.1, 0.2, 0.3])
    with pytest.raises(InputError, match="finite"):
        chain.accelerations([0.1, np.nan], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(InputError, match="gravity"):
        MujocoChain.from_urdf(_locate("acrobot_table1"), gravity=float("inf"))


def test_outputs_are_copies() -> None:
    chain = chain_of("double_pendulum")
    q, v, tau = (samples[0] for samples in states_of("double_pendulum"))
    first = chain.accelerations(q, v, tau)
    damping = chain.damping
    damping[:] = 7.0
    chain.mass_matrix(q + 1.0)
    assert np.array_equal(chain.accelerations(q, v, tau), first)
    assert np.array_equal(chain.damping, [0.05, 0.05])


def test_version_is_the_installed_one() -> None:
    assert MUJOCO_VERSION == mujoco.__version__

"""Symbolic models of the acrobot, pendubot and cart-pole; their URDFs; the Pinocchio loader.

The symbolic models (sympy Lagrangians) and the URDF models loaded with Pinocchio are two
independent derivations of the same dynamics: they must agree to rounding (rtol 1e-11; the
exact-rational parameters of the symbolic models and the URDF's decimal strings are the same
numbers to ~1e-17).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.conventions import drake_theta_to_paper
from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import decimal_rational
from qtoolkit.core.params import AcrobotParams
from qtoolkit.lie import brackets as lie
from qtoolkit.model import derivation, jets, systems
from qtoolkit.model.codegen import compile_expressions, compile_matrix
from qtoolkit.robots.rigid_body_fields import RigidBodyInputAffineSystem
from qtoolkit.robots.registry import BUNDLED_URDF_FILES, bundled_urdf_path
from qtoolkit.robots.urdf_gen import GENERATORS, cartpole_urdf_text, two_link_urdf_text

NAMES = systems.SYSTEM_NAMES


@lru_cache(maxsize=None)
def body(name: str) -> RigidBodyInputAffineSystem:
    return RigidBodyInputAffineSystem(bundled_urdf_path(name))


@lru_cache(maxsize=None)
def compiled(name: str, term: str):
    model = systems.named_system(name)
    matrix = getattr(model, term)
    return compile_matrix(matrix, model.states)


def states(name: str, count: int = 25, seed: int = 3) -> np.ndarray:
    return lie.sample_states(systems.named_system(name).state_kinds, count, seed=seed)


# -- the bundled URDF files --------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_bundled_urdf_is_the_generators_output(name):
    assert bundled_urdf_path(name).read_text(encoding="utf-8") == GENERATORS[name]()


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_bundled_urdf_marks_exactly_one_actuated_joint(name):
    loaded = body(name)
    assert loaded.actuated_joint == systems.named_system(name).actuated_joint


def test_unknown_bundled_system():
    with pytest.raises(InputError, match="unknown system"):
        bundled_urdf_path("quadrotor")


# -- Pinocchio = sympy ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("term", ["mass_matrix", "gravity", "bias"])
def test_loaded_terms_equal_the_symbolic_model(name, term):
    x = states(name)
    loaded = body(name)
    expected = compiled(name, term)(*x.T)
    if term == "mass_matrix":
        got = np.array([loaded.mass_matrix(state[:2]) for state in x])
    elif term == "gravity":
        got = np.array([loaded.gravity_torque(state[:2]) for state in x])[..., None]
    else:
        got = np.array([loaded.bias(state[:2], state[2:]) for state in x])[..., None]
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("field", ["drift", "input_field"])
def test_loaded_vector_fields_equal_the_symbolic_model(name, field):
    x = states(name)
    expected = compiled(name, field)(*x.T)[..., 0]
    got = body(name).f(x) if field == "drift" else body(name).g(x)
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("field", ["drift", "input_field"])
def test_pinocchio_jacobians_equal_the_symbolic_jacobians(name, field):
    model = systems.named_system(name)
    jacobian = getattr(model, field).jacobian(sp.Matrix(model.states))
    expected = compile_matrix(jacobian, model.states)(*states(name).T)
    _, _, f_jacobian, g_jacobian = body(name).first_order(states(name))
    got = f_jacobian if field == "drift" else g_jacobian
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())


@pytest.mark.parametrize("name", NAMES)
def test_interpolant_reproduces_pinocchio(name):
    loaded = body(name)
    assert loaded.interpolation_residual < 1e-12
    x = states(name, count=10, seed=9)
    mass, gravity, christoffel = loaded.interpolated_terms(x[:, :2])
    for index, state in enumerate(x):
        np.testing.assert_allclose(mass[index], loaded.mass_matrix(state[:2]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(gravity[index], loaded.gravity_torque(state[:2]), rtol=1e-12, atol=1e-11)
        bias = np.einsum("ijk,j,k->i", christoffel[index], state[2:], state[2:])
        np.testing.assert_allclose(bias, loaded.bias(state[:2], state[2:]), rtol=1e-12, atol=1e-11)


@pytest.mark.parametrize("name", NAMES)
def test_jets_are_the_taylor_coefficients_of_the_symbolic_drift(name):
    # Up to order 3 (what ad_f^3 g needs): every coefficient c_α = ∂^α f / α! against sympy.
    model = systems.named_system(name)
    x0 = states(name, count=2, seed=13)
    f_jet, _ = body(name).taylor_jets(x0, 3)
    basis = jets.monomial_basis(4, 3)
    derivatives = []
    for exponent in basis.exponents:
        derivative = model.drift
        for symbol, power in zip(model.states, exponent):
            if power:
                derivative = derivative.diff(symbol, int(power))
        derivatives.append(derivative / math.prod(math.factorial(int(power)) for power in exponent))
    expected = compile_matrix(sp.Matrix.hstack(*derivatives), model.states)(*x0.T)  # (2, 4, M)
    np.testing.assert_allclose(f_jet.coefficients, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("name", NAMES)
def test_first_order_jets_are_pinocchios(name):
    loaded = body(name)
    f_jet, g_jet = loaded.taylor_jets(states(name, count=4), 2)
    assert loaded.first_order_consistency < 1e-12
    f, g, f_jacobian, g_jacobian = loaded.first_order(states(name, count=4))
    np.testing.assert_array_equal(f_jet.value, f)
    np.testing.assert_array_equal(g_jet.gradient, g_jacobian)


def test_derivative_outputs_are_copies_not_views_of_pinocchio_data():
    loaded = body("acrobot")
    x = states("acrobot", count=3)
    together = loaded.first_order(x)
    one_by_one = [loaded.first_order(x[index : index + 1]) for index in range(3)]
    for part, arrays in enumerate(together):
        np.testing.assert_array_equal(arrays, np.concatenate([single[part] for single in one_by_one]))


# -- the symbolic models themselves -----------------------------------------------------------------


def test_general_lagrangian_reproduces_the_acrobot_derivation():
    physical = derivation.derive_physical()
    undamped_model = derivation.euler_lagrange(
        physical.kinetic_energy, physical.potential_energy, parameters=physical.parameters,
        input_matrix=sp.Matrix([0, 1]),
    )
    drift, input_field = undamped_model.f, undamped_model.g
    undamped = {notation.b1: 0, notation.b2: 0}
    arguments = (*notation.STATE, *derivation.PHYSICAL_PARAMETERS[:8])
    values = [getattr(AcrobotParams.table1(), str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS[:8]]
    x = states("acrobot")
    for mine, theirs in ((drift, physical.f.subs(undamped)), (input_field, physical.g)):
        got = compile_expressions(list(mine), arguments)(*x.T, *values)
        expected = compile_expressions(list(theirs), arguments)(*x.T, *values)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_general_lagrangian_on_a_one_dof_pendulum():
    # T = ½ m l² q̇², V = m g l cos q (q from the upward vertical): q̈ = (g / l) sin q.
    q, v, mass, length, gravity = sp.symbols("q v m l g", positive=True)
    pendulum = derivation.euler_lagrange(
        mass * length**2 * v**2 / 2, mass * gravity * length * sp.cos(q), parameters=(mass, length, gravity),
        input_matrix=sp.Matrix([1]), coordinates=(q,), velocities=(v,),
    )
    drift, input_field = pendulum.f, pendulum.g
    assert sp.simplify(drift - sp.Matrix([v, gravity / length * sp.sin(q)])) == sp.zeros(2, 1)
    assert sp.simplify(input_field - sp.Matrix([0, 1 / (mass * length**2)])) == sp.zeros(2, 1)


def test_pendubot_and_acrobot_share_their_lagrangian():
    acrobot, pendubot = systems.acrobot_system(), systems.pendubot_system()
    assert (acrobot.mass_matrix - pendubot.mass_matrix).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (acrobot.gravity - pendubot.gravity).applyfunc(sp.simplify) == sp.zeros(2, 1)
    assert pendubot.input_matrix == sp.Matrix([1, 0]) and acrobot.input_matrix == sp.Matrix([0, 1])


def test_cartpole_mass_matrix_is_the_textbook_one():
    # [[m_c + m_p, m_p l cos θ], [m_p l cos θ, m_p l² + I]] (e.g. Tedrake, Underactuated Robotics,
    # ch. 3, whose point-mass pole has I = 0).
    p = systems.CartPoleParams()
    theta = 0.7
    expected = np.array(
        [
            [p.cart_mass + p.pole_mass, p.pole_mass * p.pole_com * np.cos(theta)],
            [p.pole_mass * p.pole_com * np.cos(theta), p.pole_mass * p.pole_com**2 + p.pole_inertia],
        ]
    )
    model = systems.cartpole_system()
    got = np.array(model.mass_matrix.subs(notation.x2, theta).evalf(), dtype=float)
    np.testing.assert_allclose(got, expected, rtol=1e-14)


def test_exact_rational_parameters():
    assert decimal_rational(0.083) == sp.Rational(83, 1000)
    assert systems.acrobot_system().parameter_values[notation.I1] == sp.Rational(83, 1000)


@pytest.mark.parametrize(
    "changes, message",
    [({"pole_mass": 0.0}, "positive"), ({"pole_com": 2.0}, "outside the pole"), ({"g": float("nan")}, "finite")],
)
def test_cartpole_params_are_validated(changes, message):
    with pytest.raises(InputError, match=message):
        systems.CartPoleParams(**changes)


def test_unknown_system_name():
    with pytest.raises(InputError, match="unknown system"):
        systems.named_system("unicycle")


def test_damped_two_link_params_are_refused_by_the_symbolic_models():
    with pytest.raises(InputError, match="undamped"):
        systems.pendubot_system(AcrobotParams.table1().replace(b1=0.1))


# -- the loader on other URDFs ----------------------------------------------------------------------


def test_drake_acrobot_urdf_damping_enters_f():
    from qtoolkit.robots.drake_adapter import drake_acrobot_urdf_path
    from qtoolkit.model.dynamics import AcrobotModel

    loaded = RigidBodyInputAffineSystem(drake_acrobot_urdf_path())
    undamped = RigidBodyInputAffineSystem(drake_acrobot_urdf_path(), include_damping=False)
    params = AcrobotParams.drake_default()
    theta = lie.sample_states(("angle", "angle", "rate", "rate"), 10, seed=4)
    x = drake_theta_to_paper(theta)  # Drake's URDF joint angles: θ1 = x1 + π, θ2 = x2
    np.testing.assert_allclose(loaded.f(theta), AcrobotModel(params).f(x), rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(
        undamped.f(theta), AcrobotModel(params.replace(b1=0.0, b2=0.0)).f(x), rtol=1e-11, atol=1e-11
    )
    assert loaded.damping.tolist() == [params.b1, params.b2]


def telescoping_arm_urdf() -> str:
    """A revolute shoulder followed by a prismatic joint along the link: M depends on d²."""
    return """<?xml version="1.0"?>
<robot name="telescope">
  <link name="base"/>
  <link name="sleeve"><inertial><origin xyz="0 0 0.3"/><mass value="1.5"/>
    <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.001"/></inertial></link>
  <link name="rod"><inertial><origin xyz="0 0 0.4"/><mass value="0.7"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.001"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="sleeve"/>
    <axis xyz="0 1 0"/><limit lower="-4" upper="4" effort="10" velocity="10"/></joint>
  <joint name="slide" type="prismatic"><parent link="sleeve"/><child link="rod"/>
    <origin xyz="0 0 0.6"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="10"/></joint>
  <transmission name="t"><actuator name="a"/><joint name="slide"/></transmission>
</robot>
"""


def test_prismatic_joint_inside_the_chain_is_interpolated_exactly(tmp_path):
    path = tmp_path / "telescope.urdf"
    path.write_text(telescoping_arm_urdf())
    loaded = RigidBodyInputAffineSystem(path)
    assert loaded.joint_kinds == ("revolute", "prismatic")
    assert loaded.interpolation_residual < 1e-12
    loaded.taylor_jets(lie.sample_states(loaded.state_kinds, 5, seed=1), 3)
    assert loaded.first_order_consistency < 1e-12


# -- bad URDFs: one line, InputError ---------------------------------------------------------------


def _two_link(transmissions: str) -> str:
    text = two_link_urdf_text(AcrobotParams.table1(), actuated_joint="elbow", robot_name="t", header="t")
    start = text.index("  <transmission")
    end = text.index("</robot>")
    return text[:start] + transmissions + text[end:]


BAD_URDFS = {
    "no_transmission": (_two_link(""), "not input-affine with one input"),
    "two_transmissions": (
        _two_link(
            '<transmission name="a"><joint name="shoulder"/></transmission>\n'
            '<transmission name="b"><joint name="elbow"/></transmission>\n'
        ),
        "not input-affine with one input",
    ),
    "unknown_joint": (
        _two_link('<transmission name="a"><joint name="wrist"/></transmission>\n'),
        "not input-affine with one input",
    ),
    "three_joints": (
        _two_link('<transmission name="a"><joint name="elbow"/></transmission>\n').replace(
            "</robot>",
            '<link name="link3"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
            '</inertial></link><joint name="wrist" type="continuous"><parent link="link2"/>'
            '<child link="link3"/><axis xyz="0 1 0"/></joint></robot>',
        ),
        "not a two-degree-of-freedom chain",
    ),
    "planar_joint": (
        _two_link('<transmission name="a"><joint name="elbow"/></transmission>\n').replace(
            '<joint name="shoulder" type="continuous">', '<joint name="shoulder" type="planar">'
        ),
        "is not revolute, continuous or prismatic",
    ),
    "massless": (
        _two_link('<transmission name="a"><joint name="elbow"/></transmission>\n')
        .replace('mass value="1.0"', 'mass value="0.0"')
        .replace('mass value="2.0"', 'mass value="0.0"')
        .replace('"0.083"', '"0"')
        .replace('"0.667"', '"0"')
        .replace('"1e-06"', '"0"'),
        "not positive definite",
    ),
    "malformed": ("<robot><link name='a'>", "malformed XML"),
}


@pytest.mark.parametrize("case", sorted(BAD_URDFS))
def test_bad_urdfs_raise_one_line_input_errors(case, tmp_path):
    text, message = BAD_URDFS[case]
    path = tmp_path / f"{case}.urdf"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as raised:
        RigidBodyInputAffineSystem(path)
    assert "\n" not in str(raised.value)


def test_missing_urdf(tmp_path):
    with pytest.raises(InputError, match="not found"):
        RigidBodyInputAffineSystem(tmp_path / "absent.urdf")


def test_cartpole_urdf_states_its_parameters():
    text = cartpole_urdf_text()
    assert "cart mass 1 kg" in text and "pole mass 0.1 kg" in text and "Generated by" in text
    assert set(BUNDLED_URDF_FILES) == set(NAMES)

"""The Lie-bracket engines: algebraic identities, known answers, and symbolic = numeric on three systems.

Tolerances: the jet engine and the exact engine are both exact up to rounding, so agreement is
asserted at rtol 1e-9 (measured ~1e-14); identities on jets at 1e-12 relative to the size of
the terms.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from qtoolkit.core.params import AcrobotParams
from qtoolkit.lie import brackets as lie
from qtoolkit.lie.involutivity import DISTRIBUTION_DEPTH, INVOLUTIVITY_DEPTH, symbolic_engine
from qtoolkit.model import jets, systems
from qtoolkit.model.codegen import compile_expressions
from qtoolkit.model.jets import Jet

a, b, c = ABC = sp.symbols("a b c", real=True)

# -- random vector fields, built identically as sympy expressions and as jets -------------------


def random_recipe(
    rng: np.random.Generator, *, dimension: int = 3, terms: int = 3, trig: bool = True, max_power: int = 2
):
    """Per component: terms coef · x^α · trig(w · x), α_i ≤ max_power, w ∈ {−1, 0, 1},
    trig ∈ {1, sin, cos} (only 1 when ``trig`` is False: polynomial fields)."""
    kinds = ("one", "sin", "cos") if trig else ("one",)
    return [
        [
            (
                int(rng.integers(-3, 4)) or 1,
                tuple(int(e) for e in rng.integers(0, max_power + 1, dimension)),
                kinds[int(rng.integers(0, len(kinds)))],
                tuple(int(w) for w in rng.integers(-1, 2, dimension)),
            )
            for _ in range(terms)
        ]
        for _ in range(dimension)
    ]


def random_angle_recipe(rng: np.random.Generator, *, terms: int = 3):
    """Fields the exact engine accepts, with a, b angles and c not: coef · c^p · trig(w_a a + w_b b)."""
    return [
        [
            (
                int(rng.integers(-3, 4)) or 1,
                (0, 0, int(rng.integers(0, 3))),
                ("one", "sin", "cos")[int(rng.integers(0, 3))],
                (int(rng.integers(-1, 2)), int(rng.integers(-1, 2)), 0),
            )
            for _ in range(terms)
        ]
        for _ in range(3)
    ]


def recipe_sympy(recipe) -> sp.Matrix:
    components = []
    for component in recipe:
        total = sp.Integer(0)
        for coefficient, exponent, trig, frequency in component:
            monomial = sp.Mul(*(symbol**power for symbol, power in zip(ABC, exponent)))
            argument = sum(w * symbol for w, symbol in zip(frequency, ABC))
            factor = {"one": sp.Integer(1), "sin": sp.sin(argument), "cos": sp.cos(argument)}[trig]
            total += coefficient * monomial * factor
        components.append(total)
    return sp.Matrix(components)


def recipe_jet(recipe, x0: np.ndarray, order: int) -> Jet:
    point = Jet.point(x0, order=order)
    coordinates = [point[..., i] for i in range(x0.shape[-1])]
    components = []
    for component in recipe:
        total = coordinates[0] * 0.0
        for coefficient, exponent, trig, frequency in component:
            term = coordinates[0] * 0.0 + float(coefficient)
            for coordinate, power in zip(coordinates, exponent):
                for _ in range(power):
                    term = term * coordinate
            argument = sum((coordinate * float(w) for coordinate, w in zip(coordinates, frequency)), coordinates[0] * 0.0)
            if trig == "sin":
                term = term * jets.sin(argument)
            elif trig == "cos":
                term = term * jets.cos(argument)
            total = total + term
        components.append(total)
    return jets.stack(components, axis=-1)


SEEDS = [0, 1, 2, 3]


@pytest.fixture(scope="module")
def points() -> np.ndarray:
    return np.random.default_rng(7).uniform(-1.5, 1.5, (6, 3))


# -- the sign convention --------------------------------------------------------------------------


def test_sign_convention_symbolic():
    # [∂/∂a, a ∂/∂b] = ∂/∂b: vector fields as derivations, [X, Y]φ = X(Yφ) − Y(Xφ).
    assert lie.lie_bracket(sp.Matrix([1, 0]), sp.Matrix([0, a]), (a, b)) == sp.Matrix([0, 1])


def test_sign_convention_jets():
    x0 = np.array([[0.3, -0.4]])
    point = Jet.point(x0, order=1)
    X = jets.stack([point[..., 0] * 0.0 + 1.0, point[..., 0] * 0.0], axis=-1)
    Y = jets.stack([point[..., 0] * 0.0, point[..., 0]], axis=-1)
    np.testing.assert_allclose(lie.jet_bracket(X, Y).value, [[0.0, 1.0]], rtol=0, atol=1e-15)


# -- identities, symbolic ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_antisymmetry_symbolic(seed):
    rng = np.random.default_rng(seed)
    X, Y = recipe_sympy(random_recipe(rng)), recipe_sympy(random_recipe(rng))
    total = lie.lie_bracket(X, Y, ABC) + lie.lie_bracket(Y, X, ABC)
    assert total.applyfunc(sp.expand) == sp.zeros(3, 1)


@pytest.mark.parametrize("seed", SEEDS)
def test_jacobi_identity_symbolic_polynomial_fields(seed):
    rng = np.random.default_rng(seed)
    # Small (multilinear) fields: sympy's Matrix products of larger ones take seconds each.
    X, Y, Z = (recipe_sympy(random_recipe(rng, trig=False, terms=2, max_power=1)) for _ in range(3))
    bracket = lambda U, V: lie.lie_bracket(U, V, ABC)  # noqa: E731
    total = bracket(X, bracket(Y, Z)) + bracket(Y, bracket(Z, X)) + bracket(Z, bracket(X, Y))
    assert total.applyfunc(sp.expand) == sp.zeros(3, 1)


@pytest.fixture(scope="module")
def angle_field() -> lie.RationalFunctionField:
    return lie.RationalFunctionField(ABC, angle_states=(a, b))


@pytest.mark.parametrize("seed", SEEDS)
def test_jacobi_identity_exact_trigonometric_fields(seed, angle_field):
    # Trigonometric fields in the exact engine (sympy's expand of nested brackets in sin/cos
    # form is too slow for a test).
    rng = np.random.default_rng(seed)
    X, Y, Z = (angle_field.vector(recipe_sympy(random_angle_recipe(rng, terms=2))) for _ in range(3))
    bracket = angle_field.bracket
    terms = (bracket(X, bracket(Y, Z)), bracket(Y, bracket(Z, X)), bracket(Z, bracket(X, Y)))
    assert all(sum(parts, angle_field.field.zero) == angle_field.field.zero for parts in zip(*terms))
    assert any(part != angle_field.field.zero for part in terms[0])  # not trivially zero


@pytest.mark.parametrize("seed", SEEDS)
def test_antisymmetry_exact_trigonometric_fields(seed, angle_field):
    rng = np.random.default_rng(seed)
    X, Y = (angle_field.vector(recipe_sympy(random_angle_recipe(rng))) for _ in range(2))
    assert all(p + q == angle_field.field.zero for p, q in zip(angle_field.bracket(X, Y), angle_field.bracket(Y, X)))


@pytest.mark.parametrize("seed", SEEDS)
def test_exact_brackets_equal_plain_sympy_brackets(seed, angle_field, points):
    rng = np.random.default_rng(seed)
    X, Y = (recipe_sympy(random_angle_recipe(rng)) for _ in range(2))
    expected = compile_expressions(list(lie.lie_bracket(X, Y, ABC)), ABC)(*points.T)
    got = angle_field.evaluate(angle_field.bracket(angle_field.vector(X), angle_field.vector(Y)), points)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def lie_derivative(function: sp.Expr, X: sp.Matrix, states) -> sp.Expr:
    """L_X φ = (∂φ/∂x) X."""
    return (sp.Matrix([function]).jacobian(sp.Matrix(states)) * X)[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_bracket_is_the_commutator_of_derivations(seed):
    rng = np.random.default_rng(seed)
    X, Y = recipe_sympy(random_recipe(rng, trig=False)), recipe_sympy(random_recipe(rng, trig=False))
    function = recipe_sympy(random_recipe(rng, terms=2))[0]
    left = lie_derivative(function, lie.lie_bracket(X, Y, ABC), ABC)
    right = lie_derivative(lie_derivative(function, Y, ABC), X, ABC) - lie_derivative(
        lie_derivative(function, X, ABC), Y, ABC
    )
    assert sp.expand(left - right) == 0


def test_rotation_and_dilation_commute():
    rotation, dilation = sp.Matrix([-b, a]), sp.Matrix([a, b])
    assert lie.lie_bracket(rotation, dilation, (a, b)) == sp.zeros(2, 1)


def test_rotation_and_dilation_commute_as_jets():
    point = Jet.point(np.random.default_rng(1).normal(size=(5, 2)), order=1)
    first, second = point[..., 0], point[..., 1]
    rotation = jets.stack([-second, first], axis=-1)
    np.testing.assert_allclose(lie.jet_bracket(rotation, point).value, 0.0, rtol=0, atol=1e-15)


def test_coordinate_field_commutes_with_fields_independent_of_its_coordinate():
    X = sp.Matrix([1, 0, 0])
    Y = sp.Matrix([sp.sin(b) * c, b**2, sp.cos(c)])
    assert lie.lie_bracket(X, Y, ABC) == sp.zeros(3, 1)


@pytest.mark.parametrize("seed", SEEDS)
def test_linear_fields_bracket_to_the_matrix_commutator(seed):
    rng = np.random.default_rng(seed)
    A, B = (sp.Matrix(rng.integers(-4, 5, (3, 3)).tolist()) for _ in range(2))
    x = sp.Matrix(ABC)
    assert (lie.lie_bracket(A * x, B * x, ABC) - (B * A - A * B) * x).applyfunc(sp.expand) == sp.zeros(3, 1)


# -- identities and agreement with sympy, jets ---------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_jet_brackets_equal_sympy_brackets(seed, points):
    rng = np.random.default_rng(seed)
    first, second = random_recipe(rng), random_recipe(rng)
    expected = compile_expressions(list(lie.lie_bracket(recipe_sympy(first), recipe_sympy(second), ABC)), ABC)
    got = lie.jet_bracket(recipe_jet(first, points, 1), recipe_jet(second, points, 1)).value
    np.testing.assert_allclose(got, expected(*points.T), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_jet_antisymmetry(seed, points):
    rng = np.random.default_rng(seed)
    X, Y = (recipe_jet(random_recipe(rng), points, 2) for _ in range(2))
    np.testing.assert_allclose(
        (lie.jet_bracket(X, Y) + lie.jet_bracket(Y, X)).coefficients, 0.0, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_jet_jacobi_identity(seed, points):
    rng = np.random.default_rng(seed)
    X, Y, Z = (recipe_jet(random_recipe(rng), points, 2) for _ in range(3))
    bracket = lie.jet_bracket
    terms = [bracket(X, bracket(Y, Z)), bracket(Y, bracket(Z, X)), bracket(Z, bracket(X, Y))]
    scale = max(np.abs(term.value).max() for term in terms)
    total = terms[0] + terms[1] + terms[2]
    # Cancellation of three O(scale) terms: rounding of a few ulps of the scale.
    np.testing.assert_allclose(total.value / scale, 0.0, rtol=0, atol=1e-13)


def test_jet_taylor_coefficients_equal_sympy_derivatives():
    x0 = np.array([[0.4, -0.8, 1.3]])
    expression = sp.sin(a * b) + sp.cos(c) / (sp.Rational(3, 2) + a**2) * b
    point = Jet.point(x0, order=4)
    ja, jb, jc = (point[..., i] for i in range(3))
    jet = jets.sin(ja * jb) + jets.cos(jc) / (ja * ja + 1.5) * jb
    basis = jets.monomial_basis(3, 4)
    for index, exponent in enumerate(basis.exponents):
        derivative = expression
        for symbol, power in zip(ABC, exponent):
            derivative = sp.diff(derivative, symbol, int(power))
        expected = float(derivative.subs(dict(zip(ABC, x0[0])))) / float(np.prod([sp.factorial(int(e)) for e in exponent]))
        assert jet.coefficients[0, index] == pytest.approx(expected, rel=1e-12, abs=1e-13)


def test_jet_solve_is_exact():
    x0 = np.random.default_rng(3).uniform(-1, 1, (4, 3))
    point = Jet.point(x0, order=3)
    ja, jb, jc = (point[..., i] for i in range(3))
    matrix = jets.stack(
        [jets.stack([ja + 3.0, jb * jc], axis=-1), jets.stack([jets.sin(jc), jb * ja + 2.5], axis=-1)], axis=-2
    )
    rhs = jets.stack([jets.cos(ja), jb], axis=-1)
    solution = jets.solve(matrix, rhs)
    residual = jets.matmul(matrix, solution) - rhs
    np.testing.assert_allclose(residual.coefficients, 0.0, rtol=0, atol=1e-13)


# -- the exact engine ------------------------------------------------------------------------------


def test_field_knows_that_sin_squared_plus_cos_squared_is_one():
    space = lie.RationalFunctionField((a, b), angle_states=(a,))
    assert space.convert(sp.sin(a) ** 2 + sp.cos(a) ** 2 - 1) == space.field.zero


def test_field_rejects_an_angle_outside_sin_and_cos():
    space = lie.RationalFunctionField((a, b), angle_states=(a,))
    with pytest.raises(ValueError, match="not rational"):
        space.convert(a * sp.sin(a))


def test_generic_rank_over_the_field_when_points_are_deficient():
    # Columns (1, b) and (a, a b) are parallel everywhere: rank 1 (the point check is not full).
    space = lie.RationalFunctionField((a, b), angle_states=())
    columns = [space.vector(sp.Matrix([1, b])), space.vector(sp.Matrix([a, a * b]))]
    assert space.generic_rank(columns) == 1
    assert space.generic_rank([columns[0], space.vector(sp.Matrix([b, 1]))]) == 2


def test_exact_evaluation_equals_plain_sympy():
    model = systems.cartpole_system()
    engine = symbolic_engine("cartpole")
    states = lie.sample_states(model.state_kinds, 8, seed=5)
    plain = lie.lie_bracket(model.input_field, lie.lie_bracket(model.drift, model.input_field, model.states), model.states)
    expected = compile_expressions(list(plain), model.states)(*states.T)
    np.testing.assert_allclose(engine.space.evaluate(engine.bracket(0, 1), states), expected, rtol=1e-12, atol=1e-12)


def linear_engine(controllable: bool) -> lie.SymbolicLieEngine:
    x = sp.symbols("p1:5", real=True)
    A = sp.Matrix([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1 if controllable else 0], [1, 0, 0, 0]])
    return lie.SymbolicLieEngine(A * sp.Matrix(x), sp.Matrix([0, 0, 0, 1]), x, angle_states=())


@pytest.mark.parametrize("controllable, expected", [(True, True), (False, False)])
def test_linear_systems_known_answer(controllable, expected):
    engine = linear_engine(controllable)
    ranks = {k: engine.exact_distribution(k, involutivity=False).rank for k in range(4)}
    involutive = {k: engine.exact_distribution(k).involutive for k in range(3)}
    assert all(involutive.values())  # constant fields: every bracket vanishes
    assert lie.feedback_linearizable(4, ranks, involutive) is expected


def reaction_wheel_params() -> AcrobotParams:
    """An acrobot whose second link has its centre of mass on the elbow: the reaction-wheel
    (inertia-wheel) pendulum. Its M is constant and it is known to be exactly feedback
    linearizable (e.g. Spong, Corke & Lozano, "Nonlinear control of the reaction wheel pendulum",
    Automatica 37, 2001)."""
    return AcrobotParams.table1().replace(lc2=0.0)


def test_reaction_wheel_pendulum_is_feedback_linearizable_exactly():
    model = systems.acrobot_system(reaction_wheel_params())
    engine = lie.SymbolicLieEngine(model.drift, model.input_field, model.states, angle_states=model.angle_states)
    ranks = {k: engine.exact_distribution(k, involutivity=False).rank for k in range(4)}
    involutive = {k: engine.exact_distribution(k).involutive for k in range(3)}
    assert lie.feedback_linearizable(4, ranks, involutive) is True


def test_reaction_wheel_pendulum_is_feedback_linearizable_numerically(tmp_path):
    from qtoolkit.robots.rigid_body_fields import RigidBodyInputAffineSystem
    from qtoolkit.robots.urdf_gen import two_link_urdf_text

    path = tmp_path / "reaction_wheel.urdf"
    path.write_text(
        two_link_urdf_text(reaction_wheel_params(), actuated_joint="elbow", robot_name="wheel", header="test")
    )
    body = RigidBodyInputAffineSystem(path)
    values = lie.NumericLieEngine(body.taylor_jets).values(
        lie.sample_states(body.state_kinds, 10, seed=2), depth=3, involutivity_depth=2
    )
    ranks = {k: lie.assess_distribution(values, k, involutivity=False).rank for k in range(4)}
    involutive = {k: lie.assess_distribution(values, k).involutive for k in range(3)}
    assert lie.feedback_linearizable(4, ranks, involutive) is True


def flexible_joint_jets(states: np.ndarray, order: int) -> tuple[Jet, Jet]:
    """Spong's single-link flexible-joint arm (feedback linearizable, Spong 1987):
    I q̈1 + m g l sin q1 + k (q1 − q2) = 0, J q̈2 − k (q1 − q2) = u."""
    inertia, rotor, stiffness, weight = 1.3, 0.7, 5.0, 4.0
    point = Jet.point(states, order=order)
    q1, q2, v1, v2 = (point[..., i] for i in range(4))
    drift = jets.stack(
        [v1, v2, (jets.sin(q1) * (-weight) - (q1 - q2) * stiffness) / inertia, (q1 - q2) * (stiffness / rotor)],
        axis=-1,
    )
    zero = q1 * 0.0
    return drift, jets.stack([zero, zero, zero, zero + 1.0 / rotor], axis=-1)


def test_flexible_joint_arm_is_feedback_linearizable_numerically():
    states = lie.sample_states(("angle", "angle", "rate", "rate"), 12, seed=4)
    values = lie.NumericLieEngine(flexible_joint_jets).values(states, depth=3, involutivity_depth=2)
    ranks = {k: lie.assess_distribution(values, k, involutivity=False).rank for k in range(4)}
    involutive = {k: lie.assess_distribution(values, k).involutive for k in range(3)}
    assert ranks == {0: 1, 1: 2, 2: 3, 3: 4}
    assert lie.feedback_linearizable(4, ranks, involutive) is True


# -- deciding rank from singular values ------------------------------------------------------------


def synthetic_values(columns: np.ndarray, bracket: np.ndarray) -> lie.FieldValues:
    return lie.FieldValues(states=np.zeros((1, 3)), generators=columns[None], brackets={(0, 1): bracket[None]})


def test_assessment_counts_singular_values_above_the_relative_tolerance():
    generators = np.array([[1.0, 0.0], [0.0, 1e-6], [0.0, 0.0]])
    inside = synthetic_values(generators, np.array([2.0, 3e-6, 0.0]))
    outside = synthetic_values(generators, np.array([0.0, 0.0, 1e-3]))
    assert lie.assess_distribution(inside, 1).involutive is True
    assert lie.assess_distribution(outside, 1).involutive is False
    assessment = lie.assess_distribution(inside, 1)
    assert assessment.rank == 2
    assert assessment.generator_gap[0] == pytest.approx(1e-6, rel=1e-12)
    # A column 1e-12 of the largest is below the 1e-9 tolerance: rank 1.
    tiny = synthetic_values(np.array([[1.0, 0.0], [0.0, 1e-12], [0.0, 0.0]]), np.zeros(3))
    assert lie.assess_distribution(tiny, 1).rank == 1


def test_assessment_refuses_a_tolerance_outside_the_unit_interval():
    values = synthetic_values(np.eye(3)[:, :2], np.zeros(3))
    with pytest.raises(ValueError, match="rank_tolerance"):
        lie.assess_distribution(values, 1, rank_tolerance=0.0)


@pytest.mark.parametrize(
    "ranks, involutive, expected",
    [
        ({3: 4}, {2: True}, True),
        ({3: 4}, {2: False}, False),
        ({3: 3}, {2: True}, False),
        ({3: 4}, {2: None}, None),
        ({}, {}, None),
    ],
)
def test_feedback_linearizability_rule(ranks, involutive, expected):
    assert lie.feedback_linearizable(4, ranks, involutive) is expected


# -- the three systems: the exact engine's own identities ------------------------------------------


@pytest.mark.parametrize("name", systems.SYSTEM_NAMES)
def test_jacobi_identity_on_the_system_fields_exactly(name):
    # With X = g, Y = [f, g], Z = f: [g, [[f, g], f]] + [[f, g], [f, g]] + [f, [g, [f, g]]] = 0,
    # i.e. [f, [g, [f, g]]] = [g, [f, [f, g]]], exactly in the function field.
    engine = symbolic_engine(name)
    left = engine.space.bracket(engine.f, engine.bracket(0, 1))
    right = engine.bracket(0, 2)
    assert all(x - y == engine.space.field.zero for x, y in zip(left, right))


@pytest.mark.parametrize("name", systems.SYSTEM_NAMES)
def test_configuration_part_of_g_fg_bracket_vanishes(name):
    # For g = (0, M⁻¹B(q)) and f = (v, ·), [g, [f, g]] has no configuration components
    # (its upper half is ∂(−M⁻¹B)/∂v · M⁻¹B = 0): a property of every such mechanical system.
    engine = symbolic_engine(name)
    assert engine.bracket(0, 1)[0] == engine.space.field.zero
    assert engine.bracket(0, 1)[1] == engine.space.field.zero


# -- symbolic = numeric, on all three systems ------------------------------------------------------


@pytest.fixture(scope="module")
def engine_values():
    from qtoolkit.robots.rigid_body_fields import RigidBodyInputAffineSystem
    from qtoolkit.robots.registry import bundled_urdf_path

    out = {}
    for name in systems.SYSTEM_NAMES:
        model = systems.named_system(name)
        states = lie.sample_states(model.state_kinds, 12, seed=11)
        body = RigidBodyInputAffineSystem(bundled_urdf_path(name))
        numeric = lie.NumericLieEngine(body.taylor_jets).values(
            states, depth=DISTRIBUTION_DEPTH, involutivity_depth=INVOLUTIVITY_DEPTH
        )
        symbolic = symbolic_engine(name).values(states, depth=DISTRIBUTION_DEPTH, involutivity_depth=INVOLUTIVITY_DEPTH)
        out[name] = (symbolic, numeric)
    return out


VECTORS = [("ad", k) for k in range(DISTRIBUTION_DEPTH + 1)] + [
    ("bracket", pair) for pair in lie.bracket_pairs(INVOLUTIVITY_DEPTH)
]


@pytest.mark.parametrize("name", systems.SYSTEM_NAMES)
@pytest.mark.parametrize("kind, key", VECTORS, ids=[f"{kind}{key}" for kind, key in VECTORS])
def test_symbolic_and_numeric_engines_agree(engine_values, name, kind, key):
    symbolic, numeric = engine_values[name]
    if kind == "ad":
        expected, got = symbolic.generators[..., key], numeric.generators[..., key]
    else:
        expected, got = symbolic.brackets[key], numeric.brackets[key]
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * scale)


@pytest.mark.parametrize("name", systems.SYSTEM_NAMES)
@pytest.mark.parametrize("k", range(DISTRIBUTION_DEPTH + 1))
def test_engines_reach_the_same_decisions(engine_values, name, k):
    symbolic, numeric = engine_values[name]
    involutivity = k <= INVOLUTIVITY_DEPTH
    from_symbolic = lie.assess_distribution(symbolic, k, involutivity=involutivity)
    from_numeric = lie.assess_distribution(numeric, k, involutivity=involutivity)
    exact = symbolic_engine(name).exact_distribution(k, involutivity=involutivity)
    np.testing.assert_array_equal(from_numeric.ranks, exact.rank)
    np.testing.assert_array_equal(from_symbolic.ranks, exact.rank)
    assert from_numeric.involutive == from_symbolic.involutive == exact.involutive
    assert from_numeric.bracket_in_span == from_symbolic.bracket_in_span == exact.bracket_in_span

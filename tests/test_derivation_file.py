"""Derivation files: the format's validation rules, the bundled derivations and the templates.

* every validation rule refuses its case with ONE line ``"<file>: <key>: <problem>"``;
* the paper's file is the one transcription of Section II: :mod:`qtoolkit.paper.section2` reads
  it, and its expressions renamed to :mod:`qtoolkit.core.notation`'s symbols are section2's,
  term by term and in the printed order (the golden tests pin what the cross-check then finds);
* the textbook pendubot and cart-pole, and the three templates, are *correct*: through their
  ``joints`` map they equal :mod:`qtoolkit.model.systems` at seeded random states.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import exact_rational
from qtoolkit.core.params import AcrobotParams
from qtoolkit.derivations.document import (
    BUNDLED_DERIVATIONS, GROUPS, MAX_FILE_BYTES, Derivation, bundled_derivation_path, derivation_from_text,
    load_bundled_derivation, load_derivation
)
from qtoolkit.derivations.kinds import KINDS, kind_field_values
from qtoolkit.derivations.templates import template_text
from qtoolkit.model import derivation as lagrangian
from qtoolkit.model import systems
from qtoolkit.paper import section2

#: Seed and count of the random states of the numerical comparisons.
SEED = 20240611
STATES = 12
#: Relative tolerance of the numerical comparisons: both sides are exact expressions evaluated
#: in 30-digit arithmetic, so only the float rounding of the states remains.
RELATIVE_TOLERANCE = 1e-12

LABEL = "robot.toml"
BASE = """\
[derivation]
title = "A test robot"
source = "these tests"

[robot]
named = "bundled"

[parameters]
m = 1.0
k = 2.0

[coordinates]
q = ["q1", "q2"]
v = ["v1", "v2"]
u = "tau"

[definitions]
a = "m*q1"
b = "a + k*q2"

[model]
M = [["m", "0"], ["0", "m"]]
bias = ["b", "0"]
"""


def load(text: str, path: str | Path = LABEL) -> Derivation:
    return derivation_from_text(text, path=path)


def edited(*replacements: tuple[str, str], append: str = "") -> str:
    text = BASE
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    return text + append


def refusal(text: str, key: str, path: str | Path = LABEL) -> str:
    """The one-line message refusing ``text``; it names the file and ``key``."""
    with pytest.raises(InputError) as raised:
        load(text, path)
    message = str(raised.value)
    assert "\n" not in message, message
    assert message.startswith(f"{Path(path).name}: {key}: "), message
    return message


# -- a valid file -------------------------------------------------------------------------------------------


def test_a_valid_file_gives_its_parts() -> None:
    derivation = load(BASE)
    assert (derivation.title, derivation.source, derivation.label) == ("A test robot", "these tests", LABEL)
    assert derivation.robot.kind == "named" and derivation.robot.value == "bundled"
    assert derivation.parameters == {"m": 1.0, "k": 2.0}
    assert [str(s) for s in derivation.q] == ["q1", "q2"] and derivation.n == 2
    assert [str(s) for s in derivation.state] == ["q1", "q2", "v1", "v2"]
    assert str(derivation.u) == "tau"
    assert derivation.joints is None and derivation.joint_map() is None
    assert list(derivation.definitions) == ["a", "b"]
    assert list(derivation.groups) == ["M", "bias"]
    assert derivation.where("model.M[1][1]") == "robot.toml: model.M[1][1]"


def test_symbol_assumptions() -> None:
    derivation = load(BASE)
    assert derivation.symbol("m").is_positive
    assert all(symbol.is_real and symbol.is_positive is None for symbol in (*derivation.q, *derivation.v, derivation.u))
    assert derivation.symbol("a").is_real
    with pytest.raises(InputError, match="'zz' is not a declared name"):
        derivation.symbol("zz")


def test_entries_have_one_based_names_and_zero_based_indices() -> None:
    derivation = load(edited(append='kinetic_energy = "m*v1**2/2"\n'))
    names = [(entry.group, entry.index, entry.name) for entry in derivation.entries]
    assert names == [
        ("M", (0, 0), "M[1][1]"), ("M", (0, 1), "M[1][2]"), ("M", (1, 0), "M[2][1]"), ("M", (1, 1), "M[2][2]"),
        ("bias", (0,), "bias[1]"), ("bias", (1,), "bias[2]"), ("kinetic_energy", (), "kinetic_energy"),
    ]
    assert derivation.groups["M"][1].expression.where == "robot.toml: model.M[1][2]"


def test_groups_are_kept_in_the_documented_order_whatever_the_file_order() -> None:
    text = edited(("M = [", 'potential_energy = "k*q1"\nf = ["v1", "v2", "0", "0"]\nM = ['))
    assert list(load(text).groups) == [group for group in GROUPS if group in ("M", "bias", "f", "potential_energy")]


def test_numbers_may_be_written_as_toml_numbers() -> None:
    derivation = load(edited(('M = [["m", "0"], ["0", "m"]]', "M = [[1.5, 0], [0, 0.083]]")))
    assert [entry.expression.expr for entry in derivation.groups["M"]] == [
        sp.Rational(3, 2), 0, 0, sp.Rational(83, 1000)
    ]


def test_decimal_literals_in_a_file_are_exact_rationals() -> None:
    derivation = load(edited(('a = "m*q1"', 'a = "0.083*m*q1"')))
    assert derivation.definitions["a"].expr == sp.Rational(83, 1000) * derivation.symbol("m") * derivation.q[0]


def test_parameter_rationals_are_the_decimals_the_file_states() -> None:
    derivation = load(edited(("k = 2.0", "k = 0.667")))
    assert derivation.parameter_rationals() == {derivation.symbol("m"): 1, derivation.symbol("k"): sp.Rational(667, 1000)}


def test_definitions_stay_symbols_and_expanded_substitutes_them_recursively() -> None:
    derivation = load(BASE)
    a, b = derivation.symbol("a"), derivation.symbol("b")
    m, k = derivation.symbol("m"), derivation.symbol("k")
    q1, q2 = derivation.q
    bias1 = derivation.groups["bias"][0].expression.expr
    assert bias1 == b
    assert derivation.expanded(bias1) == m * q1 + k * q2
    assert derivation.expanded(sp.Matrix([a, b])) == sp.Matrix([m * q1, m * q1 + k * q2])
    assert derivation.expanded_definitions == {"a": m * q1, "b": m * q1 + k * q2}


def test_dependencies_are_transitive_and_in_file_order() -> None:
    text = edited(('b = "a + k*q2"', 'b = "a + k*q2"\nc = "2*q2"\nd = "b*c"\ne = "c + 1"'))
    derivation = load(text)
    symbol = derivation.symbol
    assert derivation.dependencies(symbol("d")) == ("a", "b", "c", "d")  # d itself, and what it uses
    assert derivation.dependencies(symbol("e") * symbol("a")) == ("a", "c", "e")
    assert derivation.dependencies(derivation.q[0]) == ()
    assert derivation.definition_dependencies["d"] == ("a", "b", "c")


def test_joints_give_an_affine_map() -> None:
    derivation = load(edited(('u = "tau"', 'u = "tau"\njoints = ["q1 - pi", "-q2 + pi/2"]')))
    jacobian, offset = derivation.joint_map()
    assert jacobian == sp.Matrix([[1, 0], [0, -1]])
    assert offset == sp.Matrix([-sp.pi, sp.pi / 2])


def test_a_urdf_is_resolved_relative_to_the_file(tmp_path: Path) -> None:
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.urdf").write_text("<robot/>")
    file = tmp_path / "mine.toml"
    file.write_text(edited(('named = "bundled"', 'urdf = "robots/arm.urdf"')))
    robot = load_derivation(file).robot
    assert (robot.kind, robot.value, robot.path) == ("urdf", "robots/arm.urdf", (tmp_path / "robots" / "arm.urdf").resolve())


def test_later_tables_are_accepted_and_kept_raw() -> None:
    derivation = load(BASE + '\n[controller]\nname = "lqr"\n\n[[claims]]\ntext = "stable"\n')
    assert derivation.raw["controller"] == {"name": "lqr"}
    assert derivation.raw["claims"] == [{"text": "stable"}]


def test_unused_declared_parameters_are_allowed() -> None:
    assert load(edited(("k = 2.0", "k = 2.0\nunused = 3.0"))).parameters["unused"] == 3.0


# -- validation: each rule ------------------------------------------------------------------------------------

RULES = [
    # (name, text, key, phrase)
    ("toml syntax", BASE + "x = = 1\n", "TOML syntax error", "at line 24"),
    ("toml nested too deeply", BASE + "x = " + "[" * 100_000 + "]" * 100_000 + "\n", "TOML syntax error",
     "nested too deeply"),
    ("missing [derivation]", BASE.replace('[derivation]\ntitle = "A test robot"\nsource = "these tests"\n', ""),
     "[derivation]", "missing"),
    ("missing title", edited(('title = "A test robot"\n', "")), "derivation.title", "is required"),
    ("empty title", edited(('title = "A test robot"', 'title = "  "')), "derivation.title", "must not be empty"),
    ("title not a string", edited(('title = "A test robot"', "title = 3")), "derivation.title", "must be a string"),
    ("unknown key in [derivation]", edited(('source = "these tests"', 'source = "x"\nauthor = "me"')),
     "derivation.author", "unknown key"),
    ("unknown top-level table", BASE + "\n[extra]\nx = 1\n", "extra", "unknown table"),
    ("unknown top-level key", "version = 2\n" + BASE, "version", "unknown table"),
    ("table not a table", "robot = 3\n" + BASE.replace('[robot]\nnamed = "bundled"\n', ""), "robot", "must be a table"),
    ("missing [robot]", BASE.replace('[robot]\nnamed = "bundled"\n', ""), "[robot]", "missing"),
    ("two robot sources", edited(('named = "bundled"', 'named = "bundled"\nkind = "acrobot"')), "robot",
     "exactly one of urdf, named, kind (got named, kind)"),
    ("no robot source", edited(('named = "bundled"', "")), "robot", "exactly one of"),
    ("unknown key in [robot]", edited(('named = "bundled"', 'named = "bundled"\nmesh = "x"')), "robot.mesh",
     "unknown key"),
    ("unknown kind", edited(('named = "bundled"', 'kind = "hexapod"')), "robot.kind", "not a kind"),
    ("missing urdf", edited(('named = "bundled"', 'urdf = "nowhere.urdf"')), "robot.urdf", "no such file"),
    ("kind without its parameters", edited(('named = "bundled"', 'kind = "pendubot"')), "parameters",
     "needs m1, m2, l1, l2, lc1, lc2, I1, I2"),
    ("infinite parameter", edited(("m = 1.0", "m = inf")), "parameters.m", "must be finite"),
    ("nan parameter", edited(("m = 1.0", "m = nan")), "parameters.m", "must be finite"),
    ("negative parameter", edited(("m = 1.0", "m = -1.0")), "parameters.m", "must be positive"),
    ("zero parameter", edited(("m = 1.0", "m = 0")), "parameters.m", "must be positive"),
    ("boolean parameter", edited(("m = 1.0", "m = true")), "parameters.m", "must be a number"),
    ("string parameter", edited(("m = 1.0", 'm = "1.0"')), "parameters.m", "must be a number"),
    ("negative nonnegative parameter", edited(("k = 2.0", "k = -0.5"), append='\n[parameter_signs]\nk = "nonnegative"\n'),
     "parameters.k", "must be nonnegative"),
    ("sign of an undeclared parameter", BASE + '\n[parameter_signs]\nzz = "real"\n', "parameter_signs.zz",
     "not a parameter"),
    ("unknown sign", BASE + '\n[parameter_signs]\nk = "negative"\n', "parameter_signs.k", "must be one of"),
    ("sign not a string", BASE + '\n[parameter_signs]\nk = ["real"]\n', "parameter_signs.k", "must be one of"),
    ("invalid name", edited(("k = 2.0", '"2k" = 2.0')), "parameters.2k", "not a valid name"),
    ("keyword name", edited(("k = 2.0", "lambda = 2.0")), "parameters.lambda", "not a valid name"),
    ("non-ASCII name", edited(("k = 2.0", '"kₐ" = 2.0')), "parameters.kₐ", "not a valid name"),
    ("function name", edited(('q = ["q1", "q2"]', 'q = ["q1", "sin"]')), "coordinates.q[2]", "reserved"),
    ("pi as a name", edited(("k = 2.0", "pi = 3.14")), "parameters.pi", "reserved"),
    ("E as a name", edited(('u = "tau"', 'u = "E"')), "coordinates.u", "reserved"),
    ("duplicate across tables", edited(('v = ["v1", "v2"]', 'v = ["v1", "m"]')), "coordinates.v[2]",
     "'m' is already declared as a parameter"),
    ("duplicate coordinate", edited(('q = ["q1", "q2"]', 'q = ["q1", "q1"]')), "coordinates.q[2]",
     "already declared as a coordinate"),
    ("definition shadowing a rate", edited(('a = "m*q1"', 'v1 = "m*q1"')), "definitions.v1",
     "already declared as a rate"),
    ("missing q", edited(('q = ["q1", "q2"]\n', "")), "coordinates.q", "is required"),
    ("missing v", edited(('v = ["v1", "v2"]\n', "")), "coordinates.v", "is required"),
    ("missing u", edited(('u = "tau"\n', "")), "coordinates.u", "is required"),
    ("empty q", edited(('q = ["q1", "q2"]', "q = []")), "coordinates.q", "non-empty list"),
    ("q not a list", edited(('q = ["q1", "q2"]', 'q = "q1"')), "coordinates.q", "non-empty list"),
    ("v of another length", edited(('v = ["v1", "v2"]', 'v = ["v1"]')), "coordinates.v",
     "has 1 rates for 2 coordinates"),
    ("u a list", edited(('u = "tau"', 'u = ["tau"]')), "coordinates.u", "one name"),
    ("unknown key in [coordinates]", edited(('u = "tau"', 'u = "tau"\nw = ["x"]')), "coordinates.w",
     "unknown key"),
    ("joints of another length", edited(('u = "tau"', 'u = "tau"\njoints = ["q1"]')), "coordinates.joints",
     "list of 2 expressions"),
    ("joints not affine", edited(('u = "tau"', 'u = "tau"\njoints = ["sin(q1)", "q2"]')),
     "coordinates.joints[1]", "must be affine in q"),
    ("joints not affine (product)", edited(('u = "tau"', 'u = "tau"\njoints = ["q1", "q1*q2"]')),
     "coordinates.joints[2]", "must be affine in q"),
    ("joints using a parameter", edited(('u = "tau"', 'u = "tau"\njoints = ["m*q1", "q2"]')),
     "coordinates.joints[1]", "may use only the coordinates q (q1, q2), not 'm'"),
    ("joints using a rate", edited(('u = "tau"', 'u = "tau"\njoints = ["q1", "v2"]')),
     "coordinates.joints[2]", "not 'v2'"),
    ("joints singular", edited(('u = "tau"', 'u = "tau"\njoints = ["q1 + q2", "2*q1 + 2*q2 - pi"]')),
     "coordinates.joints", "not invertible"),
    ("joints constant", edited(('u = "tau"', 'u = "tau"\njoints = ["q1", "0"]')), "coordinates.joints",
     "not invertible"),
    ("forward definition", edited(('a = "m*q1"\nb = "a + k*q2"', 'a = "b*q1"\nb = "k*q2"')), "definitions.a",
     "uses 'b', which is defined later (a forward reference"),
    ("self-referencing definition", edited(('a = "m*q1"', 'a = "a*q1"')), "definitions.a",
     "circular definition a -> a"),
    ("circular definitions", edited(('a = "m*q1"\nb = "a + k*q2"', 'a = "b*q1"\nb = "a + k*q2"')),
     "definitions.a", "circular definition a -> b -> a"),
    ("circular through three", edited(('a = "m*q1"\nb = "a + k*q2"', 'a = "b*q1"\nb = "c + k*q2"\nc = "a"')),
     "definitions.a", "circular definition a -> b -> c -> a"),
    ("undeclared name in a definition", edited(('a = "m*q1"', 'a = "mass*q1"')), "definitions.a",
     "'mass' is not a declared name"),
    ("definition not an expression", edited(('a = "m*q1"', "a = [1]")), "definitions.a",
     "must be an expression (a string), got a list"),
    ("missing [model]", BASE[: BASE.index("[model]")], "[model]", "missing"),
    ("empty [model]", BASE[: BASE.index("M = [")], "model", "give at least one group"),
    ("unknown group", edited(append='C = [["0", "0"], ["0", "0"]]\n'), "model.C", "unknown key"),
    ("M with 3 rows", edited(('M = [["m", "0"], ["0", "m"]]', 'M = [["m", "0"], ["0", "m"], ["0", "0"]]')),
     "model.M", "must be a 2x2 matrix"),
    ("M with a short row", edited(('M = [["m", "0"], ["0", "m"]]', 'M = [["m", "0"], ["0"]]')), "model.M",
     "got 2 row(s) of 2, 1"),
    ("M a vector", edited(('M = [["m", "0"], ["0", "m"]]', 'M = ["m", "m"]')), "model.M", "2x2 matrix"),
    ("bias too long", edited(('bias = ["b", "0"]', 'bias = ["b", "0", "0"]')), "model.bias",
     "list of 2 expressions"),
    ("f of length n", edited(append='f = ["v1", "v2"]\n'), "model.f", "list of 4 expressions (x = (q, v) has 4"),
    ("g a string", edited(append='g = "0"\n'), "model.g", "list of 4 expressions"),
    ("energy a list", edited(append='kinetic_energy = ["m"]\n'), "model.kinetic_energy", "one expression"),
    ("entry a boolean", edited(('bias = ["b", "0"]', 'bias = ["b", false]')), "model.bias[2]",
     "must be an expression"),
    ("entry an infinite number", edited(('bias = ["b", "0"]', 'bias = ["b", inf]')), "model.bias[2]",
     "must be finite"),
    ("entry a table", edited(('bias = ["b", "0"]', 'bias = ["b", {x = 1}]')), "model.bias[2]",
     "got a table"),
    ("undeclared name in an entry", edited(('M = [["m", "0"], ["0", "m"]]', 'M = [["m", "os"], ["0", "m"]]')),
     "model.M[1][2]", "'os' is not a declared name"),
    ("undeclared function in an entry", edited(('bias = ["b", "0"]', 'bias = ["b", "sec(q1)"]')),
     "model.bias[2]", "a call of 'sec'"),
]


@pytest.mark.parametrize(("text", "key", "phrase"), [rule[1:] for rule in RULES], ids=[rule[0] for rule in RULES])
def test_each_validation_rule_refuses_its_case_in_one_line(text: str, key: str, phrase: str) -> None:
    assert phrase in refusal(text, key)


def test_a_kind_robot_takes_its_parameters_and_zero_damping() -> None:
    params = AcrobotParams.table1().as_dict()
    lines = "\n".join(f"{name} = {value!r}" for name, value in {**params, "b1": 0.0, "b2": 0}.items())
    text = edited(('named = "bundled"', 'kind = "acrobot"'), ("m = 1.0\nk = 2.0", f"m = 1.0\nk = 2.0\n{lines}"))
    derivation = load(text)
    assert derivation.parameter_signs["b1"] == "nonnegative" and derivation.symbol("b2").is_nonnegative
    assert kind_field_values("acrobot", derivation.parameters) == {**params, "b1": 0.0, "b2": 0.0}


def test_zero_damping_of_a_named_robot_needs_a_declared_sign() -> None:
    assert "must be positive" in refusal(edited(("k = 2.0", "k = 2.0\nb1 = 0.0")), "parameters.b1")
    text = edited(("k = 2.0", "k = 2.0\nb1 = 0.0"), append='\n[parameter_signs]\nb1 = "nonnegative"\n')
    assert load(text).symbol("b1").is_nonnegative


def test_a_real_parameter_may_be_negative() -> None:
    derivation = load(edited(("k = 2.0", "k = -2.0")) + '\n[parameter_signs]\nk = "real"\n')
    assert derivation.parameters["k"] == -2.0 and derivation.symbol("k").is_positive is None


def test_kind_field_values_fill_defaults_and_refuse_missing_names() -> None:
    values = kind_field_values("cartpole", {"m_c": 1.0, "m_p": 0.1, "l_p": 0.5, "I_p": 0.01})
    assert values == {"cart_mass": 1.0, "pole_mass": 0.1, "pole_com": 0.5, "pole_inertia": 0.01, "g": 9.81,
                      "pole_length": 1.0}
    with pytest.raises(InputError, match="needs the parameter"):
        kind_field_values("pendubot", {"m1": 1.0})
    with pytest.raises(InputError, match="unknown robot kind"):
        kind_field_values("hexapod", {})


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="derivation file not found: .*absent.toml"):
        load_derivation(tmp_path / "absent.toml")


def test_a_file_over_the_size_limit_is_refused(tmp_path: Path) -> None:
    file = tmp_path / "big.toml"
    file.write_text(BASE + "# " + "x" * MAX_FILE_BYTES + "\n")
    with pytest.raises(InputError, match=r"^big\.toml: the file is larger than"):
        load_derivation(file)
    with pytest.raises(InputError, match="larger than"):
        load(file.read_text(), path=file)


def test_a_file_that_is_not_utf8_is_refused(tmp_path: Path) -> None:
    file = tmp_path / "latin.toml"
    file.write_bytes(BASE.encode() + b"# \xe9\n")
    with pytest.raises(InputError, match=r"^latin\.toml: not UTF-8"):
        load_derivation(file)


# -- code in a file: refused, and nothing runs -------------------------------------------------------------


def _attacks(marker: Path) -> list[str]:
    path = str(marker)
    return [
        f"__import__('os').system('touch {path}')",
        "().__class__.__bases__",
        f"(lambda: open('{path}', 'w'))()",
        f"open('{path}', 'w')",
        f"f'{{open(\\'{path}\\', \\'w\\')}}'",
        "x[0]",
        "q1.real",
        f"system('touch {path}')",
        f"sin(q1, key=open('{path}', 'w'))",
        "2**10**10",
        "(" * 5000 + "q1" + ")" * 5000,
        "1+" * 500_000 + "1",
    ]


@pytest.mark.parametrize("index", range(len(_attacks(Path("marker")))))
def test_code_in_a_model_entry_is_refused_naming_file_and_key(tmp_path: Path, index: int) -> None:
    marker = tmp_path / "marker"
    attack = _attacks(marker)[index].replace("\\", "\\\\").replace('"', '\\"')
    file = tmp_path / "attack.toml"
    file.write_text(edited(('bias = ["b", "0"]', f'bias = ["b", "{attack}"]')))
    with pytest.raises(InputError) as raised:
        load_derivation(file)
    message = str(raised.value)
    assert "\n" not in message and message.startswith("attack.toml: model.bias[2]: "), message[:300]
    assert not marker.exists()


def test_code_in_a_definition_or_joint_is_refused_too(tmp_path: Path) -> None:
    marker = tmp_path / "marker"
    code = f"__import__('os').system('touch {marker}')"
    refusal(edited(('a = "m*q1"', f'a = "{code}"')), "definitions.a")
    refusal(edited(('u = "tau"', f'u = "tau"\njoints = ["{code}", "q2"]')), "coordinates.joints[1]")
    assert not marker.exists()


# -- the bundled derivations ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(BUNDLED_DERIVATIONS))
def test_each_bundled_derivation_loads_and_cites_its_source(name: str) -> None:
    path = bundled_derivation_path(name)
    assert path.is_file() and path.parent.name == "bundled"
    derivation = load_bundled_derivation(name)
    assert derivation.title and len(derivation.source) > 40
    assert derivation.joints is not None


def test_the_textbook_sources_name_their_authors() -> None:
    assert "Spong" in load_bundled_derivation("pendubot_textbook").source
    assert "Tedrake" in load_bundled_derivation("cartpole_textbook").source


def test_an_unknown_bundled_derivation_is_refused() -> None:
    with pytest.raises(InputError, match="unknown bundled derivation"):
        bundled_derivation_path("nope")


def test_bundled_files_are_package_data() -> None:
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert '"derivations/bundled/*.toml"' in pyproject and '"derivations/templates/*.toml"' in pyproject


@pytest.fixture(scope="module")
def paper() -> Derivation:
    return load_bundled_derivation("quotient_paper_section2")


def _to_notation(derivation: Derivation):
    """xreplace map: each parsed symbol → qtoolkit.core.notation's symbol of the same name."""
    symbols = [*derivation.parameter_symbols.values(), *derivation.q, *derivation.v, derivation.u,
               *derivation.definition_symbols.values()]
    renamed = {symbol: getattr(notation, str(symbol)) for symbol in symbols if hasattr(notation, str(symbol))}
    assert set(map(str, symbols)) - set(map(str, renamed)) == {"gamma", "l2"}  # the others are notation's
    return renamed


def test_the_paper_file_states_table_1_and_the_paper_coordinates(paper: Derivation) -> None:
    table1 = AcrobotParams.table1()
    assert paper.parameters == {**{name: getattr(table1, name) for name in paper.parameters}}
    assert paper.robot.kind == "named" and paper.robot.value == "bundled"
    assert [str(s) for s in paper.state] == ["x1", "x2", "x3", "x4"] and str(paper.u) == "u"
    assert paper.joint_map() == (sp.eye(2), sp.zeros(2, 1))
    assert list(paper.groups) == ["f", "g"]


@pytest.mark.parametrize("name", ["c1", "c2", "c3", "c4", "c5"])
def test_the_paper_file_lumped_constants_are_section2s(paper: Derivation, name: str) -> None:
    printed = section2.LUMPED_CONSTANTS_AS_PRINTED[getattr(notation, name)]
    assert paper.definitions[name].expr.xreplace(_to_notation(paper)) == printed


def test_the_paper_file_gamma_is_section2s(paper: Derivation) -> None:
    assert paper.definitions["gamma"].expr.xreplace(_to_notation(paper)) == section2.GAMMA_AS_PRINTED


@pytest.mark.parametrize(("index", "printed_terms"), [
    (2, section2.F3_NUMERATOR_TERMS_AS_PRINTED), (3, section2.F4_NUMERATOR_TERMS_AS_PRINTED),
])
def test_the_paper_file_numerators_are_section2s_term_by_term(paper, index, printed_terms) -> None:
    first_sum = paper.groups["f"][index].expression.sums[0]
    renamed = _to_notation(paper)
    assert len(first_sum) == len(printed_terms)
    for parsed, printed in zip(first_sum, printed_terms):
        assert parsed.xreplace(renamed) == printed


@pytest.mark.parametrize(("group", "index", "printed"), [
    ("f", 0, notation.x3), ("f", 1, notation.x4), ("f", 2, section2.F3_AS_PRINTED), ("f", 3, section2.F4_AS_PRINTED),
    ("g", 0, 0), ("g", 1, 0), ("g", 2, section2.G3_AS_PRINTED), ("g", 3, section2.G4_AS_PRINTED),
])
def test_the_paper_file_fields_are_section2s(paper: Derivation, group: str, index: int, printed) -> None:
    gamma = {paper.symbol("gamma"): paper.definitions["gamma"].expr}
    parsed = paper.groups[group][index].expression.expr
    assert parsed.xreplace(gamma).xreplace(_to_notation(paper)) == printed


def test_the_paper_file_f3_depends_on_every_constant_through_gamma(paper: Derivation) -> None:
    f3 = paper.groups["f"][2].expression.expr
    assert paper.dependencies(f3) == ("c1", "c2", "c3", "c4", "c5", "gamma")


# -- numerical truth: textbook files and templates against qtoolkit.model.systems ------------------------------


def _value(expr: sp.Expr, values: dict) -> float:
    return float(sp.N(expr.xreplace(values), 30))


def _random_states(derivation: Derivation, kinds: tuple[str, ...]) -> list[np.ndarray]:
    """Seeded states (q, v): angles in [-π, π], positions in [-2, 2] m, rates in [-3, 3]."""
    rng = np.random.default_rng(SEED)
    states = []
    for _ in range(STATES):
        q = [rng.uniform(-math.pi, math.pi) if kind == "continuous" else rng.uniform(-2, 2) for kind in kinds]
        states.append(np.array([*q, *rng.uniform(-3.0, 3.0, size=derivation.n)]))
    return states


def _truth(system: systems.SymbolicSystem, energies: tuple[sp.Expr, sp.Expr] | None):
    """The system's terms as functions of a joint state and an input (floats)."""
    joint_symbols = (notation.x1, notation.x2, notation.x3, notation.x4)

    def terms(joint_state: np.ndarray, force: float) -> dict[str, np.ndarray]:
        point = {symbol: exact_rational(value) for symbol, value in zip(joint_symbols, joint_state)}
        evaluate = np.vectorize(lambda expr: _value(expr, point), otypes=[float])
        acceleration = system.drift[2:, 0] + system.input_field[2:, 0] * exact_rational(force)
        matrices = {"M": system.mass_matrix, "bias": system.bias, "gravity": system.gravity,
                    "accelerations": acceleration, "f": system.drift, "g": system.input_field}
        result = {name: evaluate(np.array(matrix.tolist(), dtype=object)) for name, matrix in matrices.items()}
        result = {name: values if name == "M" else values.ravel() for name, values in result.items()}
        if energies is not None:
            result["kinetic_energy"], result["potential_energy"] = (_value(e, point) for e in energies)
        return result

    return terms


def _in_derivation_coordinates(terms: dict, jacobian: np.ndarray) -> dict:
    """Joint-coordinate terms seen in q: M_q = Aᵀ M A, forces Aᵀ ·, q̈ = A⁻¹ q̈_joint, f and g likewise."""
    inverse = np.linalg.inv(jacobian)
    state_inverse = np.kron(np.eye(2), inverse)
    converted = {
        "M": jacobian.T @ terms["M"] @ jacobian, "bias": jacobian.T @ terms["bias"],
        "gravity": jacobian.T @ terms["gravity"], "accelerations": inverse @ terms["accelerations"],
        "f": state_inverse @ terms["f"], "g": state_inverse @ terms["g"],
    }
    return {**terms, **converted}


def _energies(name: str) -> tuple[sp.Expr, sp.Expr] | None:
    if name == "cartpole":
        kinetic, potential = systems.cartpole_lagrangian()
        values = {symbol: sp.Rational(repr(value)) for symbol, value in zip(
            (*systems.CARTPOLE_SYMBOLS, notation.g), (1.0, 0.1, 0.5, 0.1 / 12.0, 9.81))}
    else:
        model = lagrangian.derive_physical()
        kinetic, potential = model.kinetic_energy, model.potential_energy
        table1 = AcrobotParams.table1()
        values = {symbol: sp.Rational(repr(getattr(table1, str(symbol)))) for symbol in (*notation.PHYSICAL, notation.g)}
    return kinetic.xreplace(values), potential.xreplace(values)


CASES = [
    ("pendubot_textbook", "pendubot"), ("cartpole_textbook", "cartpole"),
    ("template:acrobot", "acrobot"), ("template:pendubot", "pendubot"), ("template:cartpole", "cartpole"),
]


def _load_case(case: str) -> Derivation:
    if case.startswith("template:"):
        kind = case.split(":", 1)[1]
        return derivation_from_text(template_text(kind), path=f"{kind}_template.toml")
    return load_bundled_derivation(case)


@pytest.mark.parametrize(("case", "system_name"), CASES)
def test_textbook_files_and_templates_are_correct_through_their_joint_map(case: str, system_name: str) -> None:
    derivation = _load_case(case)
    system = systems.named_system(system_name)
    truth = _truth(system, _energies(system_name))
    jacobian_symbolic, offset_symbolic = derivation.joint_map()
    jacobian = np.array(jacobian_symbolic.tolist(), dtype=float)
    offset = np.array(offset_symbolic, dtype=float).ravel()
    parameters = derivation.parameter_rationals()
    expanded = {entry.name: derivation.expanded(entry.expression.expr).xreplace(parameters)
                for entry in derivation.entries}
    kinds = KINDS[system_name].joint_kinds
    force = 0.7
    checked = 0
    for state in _random_states(derivation, kinds):
        q, v = state[: derivation.n], state[derivation.n:]
        joint_state = np.concatenate([jacobian @ q + offset, jacobian @ v])
        expected = _in_derivation_coordinates(truth(joint_state, force), jacobian)
        point = {symbol: exact_rational(value) for symbol, value in zip(derivation.state, state)}
        point[derivation.u] = exact_rational(force)
        for entry in derivation.entries:
            reference = float(np.asarray(expected[entry.group])[entry.index])
            value = _value(expanded[entry.name], point)
            assert abs(value - reference) <= RELATIVE_TOLERANCE * max(1.0, abs(reference)), (entry.name, state)
            checked += 1
    assert checked == STATES * len(derivation.entries)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_template_is_a_valid_file_of_its_kind_showing_every_group(kind: str) -> None:
    text = template_text(kind)
    derivation = derivation_from_text(text, path=f"{kind}.toml")
    assert derivation.robot.kind == "kind" and derivation.robot.value == kind
    assert list(derivation.groups) == list(GROUPS)
    spec = KINDS[kind]
    assert set(spec.required) <= set(derivation.parameters) <= set(spec.parameter_names)
    assert spec.convention in " ".join(line.lstrip("# ") for line in text.splitlines())  # the kind's own words
    assert all(line.startswith("#") for line in text.split("[derivation]")[0].strip().splitlines())
    kind_field_values(kind, derivation.parameters)


def test_an_unknown_template_is_refused() -> None:
    with pytest.raises(InputError, match="unknown template"):
        template_text("hexapod")

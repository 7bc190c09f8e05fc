"""`qtoolkit check`: bundled derivations, deliberately broken copies, identified maps, departures, the CLI.

Each broken copy is made here from a bundled file by one textual edit; the check must catch it
(the entry or definition disagrees) and locate it with the right suggestion. Nothing is told to
the check: the expected findings are the edits this file made.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from qtoolkit.checks.derivation_check import TOLERANCE, run_check
from qtoolkit.checks.derivation_display import format_check_table
from qtoolkit.checks.mistake_location import candidate_edits
from qtoolkit.derivations.document import bundled_derivation_path, derivation_from_text
from qtoolkit.model.tree_values import TreeEvaluator

#: Fewer states than the default keep the file fast; the verdicts do not depend on it (a wrong
#: term misses at almost every state).
SAMPLES = 60

BUNDLED = {name: bundled_derivation_path(name) for name in ("quotient_paper_section2", "pendubot_textbook", "cartpole_textbook")}


def _text(name: str) -> str:
    if name == "acrobot_template":
        return _template("acrobot")
    return BUNDLED[name].read_text(encoding="utf-8")


def _check(text: str, name: str = "copy.toml", samples: int = SAMPLES):
    """The model check only: the files' claims (runs among them) are tests/test_derivation_claims.py's."""
    return run_check(derivation_from_text(text, path=BUNDLED["pendubot_textbook"].parent / name), samples=samples,
                     claims=False)


def _terms(result) -> dict[str, object]:
    return {term.name: term for term in result.terms}


def _disagreeing(result) -> set[str]:
    return {term.name for term in result.terms if term.verdict == "disagrees"}


def _edited(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, f"the test's edit target {old!r} must occur once"
    return text.replace(old, new)


# -- the bundled derivations ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def paper():
    return _check(_text("quotient_paper_section2"), "paper.toml", samples=200)


def test_the_paper_file_reproduces_the_findings_on_c2_and_f3_and_agrees_on_the_rest(paper):
    terms = _terms(paper)
    assert paper.references["engines_agree"] and paper.references["symbolic"]["agrees"]
    assert paper.exit_code == 0
    # c2 is blamed once, with the swap that the Lagrangian gives (m2 lc2² + I2) ...
    assert terms["c2"].verdict == "disagrees"
    assert "replace m1 by m2" in terms["c2"].suggestion
    assert terms["c2"].residual == "lc2**2*(m1 - m2)"
    # ... f3 also has a term of its own without g ...
    assert "multiply the term c2*c4*sin(x1) by g" in terms["f[3]"].suggestion
    assert terms["f[3]"].located == ["definition c2", "the term c2*c4*sin(x1)"]
    # ... and every other disagreement is c2's alone.
    for name in ("f[4]", "g[3]", "g[4]"):
        assert terms[name].located == ["definition c2"] and terms[name].suggestion is None
    assert {name for name, term in terms.items() if term.group == "definitions" and term.verdict == "agrees"} == {
        "c1", "c3", "c4", "c5", "gamma"}
    assert _disagreeing(paper) == {"c2", "f[3]", "f[4]", "g[3]", "g[4]"}


@pytest.mark.parametrize("name", ["pendubot_textbook", "cartpole_textbook"])
def test_the_textbook_files_agree_with_three_engines_and_the_symbolic_model(name):
    result = _check(_text(name), f"{name}.toml")
    assert result.exit_code == 0
    assert result.references["engines_agree"]
    assert result.references["symbolic"]["agrees"]
    assert set(result.references["versions"]) == {"pinocchio", "drake_multibody", "mujoco"}
    assert not _disagreeing(result)
    assert all(term.max_rel_error <= TOLERANCE for term in result.terms if term.group != "definitions")
    # More than one parameter point was checked, so agreement is not a coincidence of values.
    assert len(result.references["parameter_points"]) == 3


# -- broken copies, each caught and located -----------------------------------------------------------

PENDUBOT_BREAKS = [
    ("sign", '"theta4*g*cos(q1) + theta5*g*cos(q1 + q2)"', '"theta4*g*cos(q1) - theta5*g*cos(q1 + q2)"',
     "gravity[1]", "flip the sign of the term -g*theta5*cos(q1 + q2)"),
    ("missing term", '"theta1 + theta2 + 2*theta3*cos(q2)"', '"theta1 + 2*theta3*cos(q2)"',
     "M[1][1]", "add the missing term theta2"),
    ("missing g", '"theta5*g*cos(q1 + q2)",\n]', '"theta5*cos(q1 + q2)",\n]', "gravity[2]", "by g"),
    ("swapped symbol in a definition", 'theta3 = "m2*l1*lc2"', 'theta3 = "m2*l1*lc1"', "theta3", "replace lc1 by lc2"),
]
CARTPOLE_BREAKS = [
    ("sign", '"m_p*g*l_p*sin(theta)"', '"-m_p*g*l_p*sin(theta)"', "gravity[2]", "flip the sign"),
    ("missing term", '"m_p*l_p**2 + I_p"', '"m_p*l_p**2"', "M[2][2]", "add the missing term I_p"),
    ("missing g", '"m_p*g*l_p*sin(theta)"', '"m_p*l_p*sin(theta)"', "gravity[2]", "by g"),
]
PAPER_BREAKS = [
    ("sign", '"(c1 + c2 + 2*c3*cos(x2))/gamma"', '"(c1 + c2 - 2*c3*cos(x2))/gamma"',
     "g[4]", "flip the sign of the term -2*c3*cos(x2)"),
    ("swapped symbol in a definition", 'c5 = "m2*lc2"', 'c5 = "m2*lc1"', "c5", "replace lc1 by lc2"),
    ("missing factor g", "- c2*c4*g*sin(x1) - c3*c4*g*cos(x2)*sin(x1)", "- c2*c4*g*sin(x1) - c3*c4*cos(x2)*sin(x1)",
     "f[4]", "multiply the term -c3*c4*sin(x1)*cos(x2) by g"),
]


#: The acrobot's own template (a correct derivation, kind acrobot) for the cases the printed paper
#: cannot show (it has no M; a missing term of its rational f and g has no small symbolic form).
ACROBOT_BREAKS = [
    ("missing term", 'm11 = "c1 + c2 + 2*c3*cos(q2)"', 'm11 = "c1 + 2*c3*cos(q2)"', "m11", "add the missing term c2"),
    ("sign", 'phi2 = "-g*c5*sin(q1 + q2)"', 'phi2 = "g*c5*sin(q1 + q2)"', "phi2", "flip the sign"),
]


def _template(kind: str) -> str:
    from qtoolkit.derivations.templates import template_text

    return template_text(kind)


#: Every kind of break runs in `make test` on the pendubot and the cart-pole (under a second each);
#: of the paper's and the acrobot template's (about 2 s each), one each, the rest in the slow suite.
SLOW_BREAKS = frozenset({"paper-swapped symbol in a definition", "paper-missing factor g", "acrobot-sign"})
BREAKS = {f"{name}-{case[0]}": (base, *case) for name, base, cases in [
    ("pendubot", "pendubot_textbook", PENDUBOT_BREAKS), ("cartpole", "cartpole_textbook", CARTPOLE_BREAKS),
    ("paper", "quotient_paper_section2", PAPER_BREAKS), ("acrobot", "acrobot_template", ACROBOT_BREAKS),
] for case in cases}
assert SLOW_BREAKS < set(BREAKS)


@pytest.mark.parametrize(
    ("base", "label", "old", "new", "entry", "suggestion"),
    [pytest.param(*case, id=name, marks=pytest.mark.slow if name in SLOW_BREAKS else ()) for name, case in BREAKS.items()],
)
def test_a_broken_copy_is_caught_and_located(base, label, old, new, entry, suggestion):
    result = _check(_edited(_text(base), old, new))
    term = _terms(result)[entry]
    assert term.verdict == "disagrees", label
    assert term.suggestion is not None and suggestion in term.suggestion, term.suggestion
    if term.group == "definitions":
        # A wrong definition is named once: the entries that use it point at it, not at themselves.
        users = [other for other in result.terms if other.located and f"definition {entry}" in other.located
                 and other.name != entry]
        assert users and all(other.suggestion is None or "definition" not in other.suggestion for other in users)
    baseline = _disagreeing(_check(_text(base)))
    assert _disagreeing(result) - baseline - {entry} <= {
        other.name for other in result.terms if other.located and any(entry in item for item in other.located)
    }


def test_a_symbol_swapped_in_a_cartpole_definition_is_located():
    text = _edited(_text("cartpole_textbook"), '[definitions]' if '[definitions]' in _text("cartpole_textbook") else "[model]",
                   '[definitions]\nJ_t = "m_p*l_p**2 + I_p"\n\n[model]')
    text = _edited(text, '"m_p*l_p**2 + I_p"],', '"J_t"],')
    assert not _disagreeing(_check(text))
    broken = _edited(text, 'J_t = "m_p*l_p**2 + I_p"', 'J_t = "m_c*l_p**2 + I_p"')
    terms = _terms(_check(broken))
    assert "replace m_c by m_p" in terms["J_t"].suggestion
    assert terms["M[2][2]"].located == ["definition J_t"]


@pytest.mark.parametrize(("base", "old", "new"), [
    ("acrobot_template", 'joints = ["q1", "q2"]', 'joints = ["q1 + pi", "q2"]'),
    ("acrobot_template", 'joints = ["q1", "q2"]', 'joints = ["q1", "-q2"]'),
    ("pendubot_textbook", 'joints = ["q1 - pi/2", "q2"]', 'joints = ["q1 + pi/2", "q2"]'),
    ("pendubot_textbook", 'joints = ["q1 - pi/2", "q2"]', 'joints = ["-q1 + pi/2", "q2"]'),
    ("cartpole_textbook", 'joints = ["x", "pi - theta"]', 'joints = ["x", "pi/2 - theta"]'),
    ("cartpole_textbook", 'joints = ["x", "pi - theta"]', 'joints = ["x", "theta - pi"]'),
], ids=["acrobot-offset", "acrobot-direction", "pendubot-offset", "pendubot-direction", "cartpole-offset",
        "cartpole-direction"])
def test_a_wrong_joint_map_is_named_with_the_map_that_fits(base, old, new):
    result = _check(_edited(_text(base), old, new))
    assert result.coordinates["given_fits"] is False
    assert any(note.startswith("coordinates.joints is wrong") for note in result.notes)
    assert not _disagreeing(result), "the check goes on with the map that fits"


@pytest.mark.parametrize(("base", "old", "expected"), [
    ("cartpole_textbook", 'joints = ["x", "pi - theta"]', ["cart = x", "pole = -theta + pi"]),
    ("pendubot_textbook", 'joints = ["q1 - pi/2", "q2"]', ["shoulder = q1 - pi/2", "elbow = q2"]),
], ids=["cartpole-from-the-downward-vertical", "pendubot-from-the-horizontal"])
def test_a_derivation_in_another_convention_has_its_map_identified(base, old, expected):
    result = _check(_edited(_text(base), old, ""))
    assert result.coordinates["identified"] is True
    assert result.coordinates["map"] == expected
    assert not _disagreeing(result)


# -- a real URDF outside the textbook class -------------------------------------------------------------


def _double_pendulum_text() -> str:
    from qtoolkit.derivations.templates import template_text
    from qtoolkit.robots.pinocchio_acrobot import PinocchioAcrobot
    from qtoolkit.robots.registry import robot_urdf_path

    params = PinocchioAcrobot.from_urdf(robot_urdf_path("double_pendulum")).params.as_dict()
    text = template_text("acrobot").replace('kind = "acrobot"', 'named = "double_pendulum"')
    for name, value in params.items():
        text = re.sub(rf"^{name} = [0-9.]+", f"{name} = {value!r}", text, flags=re.M)
    return text


def test_a_urdf_departing_from_the_model_class_is_reported_and_the_check_still_runs():
    result = _check(_double_pendulum_text())
    departure = result.references["model_class_departure"]
    assert 1e-7 < departure["departure"]["link1_centre_offset_m"] < 1e-5  # example-robot-data: 2 µm
    assert not _disagreeing(result)
    qualified = [term for term in result.terms if term.qualification]
    assert qualified and all(term.max_rel_error > TOLERANCE for term in qualified)
    broken = _check(_edited(_double_pendulum_text(), 'h2 = "c3*sin(q2)*dq1**2 + b2*dq2"', 'h2 = "-c3*sin(q2)*dq1**2 + b2*dq2"'))
    assert "flip the sign" in _terms(broken)["h2"].suggestion


# -- the machinery --------------------------------------------------------------------------------


def test_the_tree_evaluator_agrees_with_lambdify():
    x, y, a = sp.symbols("x y a", real=True)
    expression = a * sp.sin(x) ** 2 / (1 + y**2) - sp.atan2(y, x) + sp.sqrt(1 + x**2) * sp.exp(-y) + sp.Abs(x) ** sp.Rational(3, 2)
    rng = np.random.default_rng(1)
    values = {x: rng.normal(size=50), y: rng.normal(size=50), a: 1.7}
    expected = sp.lambdify((x, y, a), expression, "numpy")(values[x], values[y], values[a])
    assert np.allclose(TreeEvaluator(values)(expression), expected, rtol=1e-13, atol=0)
    with pytest.raises(ValueError):
        TreeEvaluator(values)(sp.gamma(x))


def test_candidate_edits_include_the_small_edits_in_preference_order():
    m1, m2, lc2, i2 = sp.symbols("m1 m2 lc2 I2", positive=True)
    edits = list(candidate_edits(m1 * lc2**2 + i2, parameters=(m1, m2, lc2, i2), categories=((m1, m2, lc2, i2),)))
    expressions = [edit.expression for edit in edits]
    assert m2 * lc2**2 + i2 in expressions and -m1 * lc2**2 + i2 in expressions and m1 * lc2**2 in expressions
    assert len(expressions) == len(set(expressions)), "each edited expression once"
    assert edits[0].kind == "flip_sign"


def test_the_engines_disagreeing_is_the_toolkits_fault(monkeypatch):
    from qtoolkit.robots import joint_space

    original = joint_space._MujocoEngine.evaluate

    def skewed(self, q, v, tau):
        return [(mass * (1 + 1e-6), *rest) for mass, *rest in original(self, q, v, tau)]

    monkeypatch.setattr(joint_space._MujocoEngine, "evaluate", skewed)
    result = _check(_text("cartpole_textbook"))
    assert result.exit_code == 1 and not result.references["engines_agree"]
    assert "NOT" in format_check_table(result)


# -- the command line ----------------------------------------------------------------------------------


def _cli(*arguments, cwd=None):
    return subprocess.run([sys.executable, "-m", "qtoolkit", "check", *arguments], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_the_cli_prints_one_json_object_with_the_documented_keys():
    completed = _cli(str(BUNDLED["pendubot_textbook"]), "--json", "--samples", "30", "--no-claims")
    assert completed.returncode == 0, completed.stderr
    document = json.loads(completed.stdout)
    assert {"derivation", "robot", "coordinates", "references", "terms", "summary"} <= set(document)
    assert set(document["terms"][0]) >= {"name", "group", "reference", "max_abs_error", "max_rel_error", "verdict",
                                         "residual", "located", "suggestion"}
    assert document["summary"]["disagree"] == 0


def test_the_cli_table_of_the_paper_names_c2_and_f3():
    completed = _cli(str(BUNDLED["quotient_paper_section2"]), "--samples", "30", "--no-claims")
    assert completed.returncode == 0, completed.stderr
    assert "did you mean c2 = I2 + lc2**2*m2? (replace m1 by m2)" in completed.stdout
    assert "(multiply the term c2*c4*sin(x1) by g)" in completed.stdout


@pytest.mark.parametrize("kind", ["acrobot", "pendubot", "cartpole"])
def test_the_template_is_a_file_that_checks_clean(kind, tmp_path, cli_in_process):
    # The acrobot's template through a real process, as a user asks for it; the others through ``main``.
    completed = _cli("--template", kind) if kind == "acrobot" else cli_in_process("check", "--template", kind)
    assert completed.returncode == 0 and completed.stdout.startswith("#")
    path = tmp_path / f"{kind}.toml"
    path.write_text(completed.stdout, encoding="utf-8")
    result = run_check(derivation_from_text(completed.stdout, path=path), samples=SAMPLES, claims=False)
    assert not _disagreeing(result)


#: Bad files made from the cart-pole file by one edit: (label, old, new, what the one line must name).
BAD_EDITS = [
    ("undeclared name", '"m_c + m_p"', '"m_c + m_q"', "model.M[1][1]"),
    ("call outside the whitelist", '"m_c + m_p"', '"open(m_c)"', "model.M[1][1]"),
    ("attribute", '"m_c + m_p"', '"m_c.real"', "model.M[1][1]"),
    ("lambda", '"m_c + m_p"', '"(lambda: 1)()"', "model.M[1][1]"),
    ("subscript", '"m_c + m_p"', '"m_c[0]"', "model.M[1][1]"),
    ("dunder escape", '"m_c + m_p"', '"().__class__.__bases__"', "model.M[1][1]"),
    ("wrong shape", '"m_p*l_p**2 + I_p"],\n]', '"m_p*l_p**2 + I_p", "0"],\n]', "model.M"),
    ("non-finite parameter", "m_c = 1.0", "m_c = inf", "parameters.m_c"),
    ("non-positive parameter", "m_c = 1.0", "m_c = -1.0", "parameters.m_c"),
    ("unknown key", "[model]", "[model]\nmass = \"1\"", "model.mass"),
    ("two robots", 'named = "cartpole"', 'named = "cartpole"\nkind = "cartpole"', "robot"),
    ("no title", 'title = "Cart-pole', 'titel = "Cart-pole', "title"),
    ("circular definition", "[model]", '[definitions]\na = "b"\nb = "a"\n\n[model]', "definitions"),
    ("forward definition", "[model]", '[definitions]\na = "b + 1"\nb = "m_c"\n\n[model]', "definitions.a"),
    ("huge power", '"m_c + m_p"', '"2**10**10"', "model.M[1][1]"),
]


@pytest.mark.parametrize(("label", "old", "new", "key"), BAD_EDITS, ids=[case[0] for case in BAD_EDITS])
def test_a_bad_file_gets_one_line_naming_file_and_key_and_exit_code_2(label, old, new, key, tmp_path, cli_in_process):
    path = tmp_path / "bad.toml"
    path.write_text(_edited(_text("cartpole_textbook"), old, new), encoding="utf-8")
    _assert_refused(cli_in_process("check", str(path)), label, key)


def test_a_bad_file_through_the_real_process_gets_one_line_and_exit_code_2(tmp_path):
    """One of the cases above in a fresh interpreter, as a user runs it."""
    (label, old, new, key), = [case for case in BAD_EDITS if case[0] == "call outside the whitelist"]
    path = tmp_path / "bad.toml"
    path.write_text(_edited(_text("cartpole_textbook"), old, new), encoding="utf-8")
    _assert_refused(_cli(str(path)), label, key)


def _assert_refused(completed, label, key) -> None:
    assert completed.returncode == 2, label
    assert len(completed.stderr.strip().splitlines()) == 1 and "Traceback" not in completed.stderr
    assert "bad.toml" in completed.stderr and key in completed.stderr, completed.stderr
    assert completed.stdout == ""


@pytest.mark.parametrize(("content", "fragment"), [
    ('[derivation]\ntitle = "x"\n[robot]\nkind = "acrobot"\n', "parameters"),
    ("not toml at all [", "TOML"),
    (None, "bad.toml"),
])
def test_a_file_that_is_not_a_derivation_gets_one_line_and_exit_code_2(content, fragment, tmp_path, cli_in_process):
    path = tmp_path / "bad.toml"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    completed = cli_in_process("check", str(path))
    assert completed.returncode == 2
    assert len(completed.stderr.strip().splitlines()) == 1 and "Traceback" not in completed.stderr
    assert fragment in completed.stderr, completed.stderr
    assert completed.stdout == ""


def test_the_bundled_urdfs_ship_with_the_package():
    from qtoolkit.robots.registry import URDF_DIRECTORY

    link = Path(__file__).resolve().parents[1] / "qtoolkit" / "robots" / "bundled_urdf"
    assert link.is_symlink() and link.resolve() == (Path(__file__).resolve().parents[1] / "urdf")
    assert URDF_DIRECTORY == link.resolve()
    assert '"robots/bundled_urdf/*.urdf"' in (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()


def test_a_file_that_tries_to_run_code_runs_nothing(tmp_path):
    marker = tmp_path / "ran"
    text = _edited(_text("cartpole_textbook"), '"m_p*l_p**2 + I_p"',
                   f"\"__import__('os').system('touch {marker}')\"")
    path = tmp_path / "hostile.toml"
    path.write_text(text, encoding="utf-8")
    completed = _cli(str(path))
    assert completed.returncode == 2 and "model.M[2][2]" in completed.stderr
    assert not marker.exists()


def test_template_and_file_together_are_refused():
    completed = _cli(str(BUNDLED["pendubot_textbook"]), "--template", "acrobot")
    assert completed.returncode == 2 and "not both" in completed.stderr


def test_too_many_samples_are_refused_before_any_work():
    completed = _cli(str(BUNDLED["pendubot_textbook"]), "--samples", "10000000")
    assert completed.returncode == 2 and "exceeds the limit" in completed.stderr


def test_a_urdf_file_of_ones_own_is_checked_through_its_path(tmp_path):
    """The `urdf = PATH` route (relative to the file): a copy of the bundled pendubot is not the
    bundled file, so no symbolic model or other parameter points; the engines alone judge it."""
    import shutil

    from qtoolkit.robots.registry import bundled_urdf_path

    shutil.copy(bundled_urdf_path("pendubot"), tmp_path / "my_pendubot.urdf")
    text = _edited(_text("pendubot_textbook"), 'named = "pendubot"', 'urdf = "my_pendubot.urdf"')
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    result = run_check(derivation_from_text(text, path=path), samples=SAMPLES, claims=False)
    assert result.robot["kind"] is None and result.references["symbolic"] is None
    assert result.references["parameter_points"] == ["the file's parameters"]
    assert not _disagreeing(result)


def test_a_time_budget_keeps_an_outer_alarm(monkeypatch):
    import signal

    from qtoolkit.checks.symbolic_reference import time_budget

    fired = []
    previous = signal.signal(signal.SIGALRM, lambda *_: fired.append(True))
    try:
        signal.setitimer(signal.ITIMER_REAL, 30.0)
        with time_budget(5.0):
            pass
        remaining, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 25.0 < remaining <= 30.0, "the outer alarm is back with the time it had left"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert not fired


def test_the_same_file_and_seed_give_the_same_bits():
    first = _check(_text("pendubot_textbook")).json_ready()
    second = _check(_text("pendubot_textbook")).json_ready()
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)

"""The [controller], [controller.gains] and [[claims]] of a derivation file: every validation rule,
the defaults, the bundled files, and that a ``python`` controller is never imported by reading."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import sympy as sp

from qtoolkit.core.errors import InputError
from qtoolkit.derivations.claims import (
    BUILTIN_CONTROLLERS, CLAIM_KINDS, DEFAULT_EIGENVALUE_TOLERANCE, DEFAULT_REACH_TOLERANCE, MAX_CLAIMS,
    MAX_RUN_DURATION, claim_kinds_table, claims_of, controller_of,
)
from qtoolkit.derivations.document import BUNDLED_DERIVATIONS, derivation_from_text, load_bundled_derivation

#: A small valid derivation (n = 2): the controller and claims under test are appended to it.
BASE = """{top}
[derivation]
title = "test"

[robot]
named = "{robot}"

[parameters]
m1 = 1.0
g = 9.81

[coordinates]
q = ["q1", "q2"]
v = ["dq1", "dq2"]
u = "tau"

[definitions]
w = "m1*g"
push = "2*tau"

[model]
gravity = ["w*sin(q1)", "0"]
"""

EXPRESSION_CONTROLLER = """
[controller]
u = "-(k1*q1 + k2*q2 + k3*dq1 + k4*dq2)"
[controller.gains]
k1 = 10.0
k2 = 1
k3 = -1.5
k4 = 0.0
"""


def derivation(tail: str, *, robot: str = "bundled", top: str = ""):
    """BASE with ``tail`` appended (tables) and ``top`` before its first table (top-level keys)."""
    return derivation_from_text(BASE.format(robot=robot, top=top) + textwrap.dedent(tail), path="test.toml")


def claims(tail: str, *, controller: bool = True, top: str = ""):
    return claims_of(derivation((EXPRESSION_CONTROLLER if controller else "") + textwrap.dedent(tail), top=top))


def one_claim(body: str, *, controller: bool = True):
    (claim,) = claims("[[claims]]\n" + textwrap.dedent(body), controller=controller)
    return claim


def refused(call, message: str) -> None:
    with pytest.raises(InputError) as caught:
        call()
    text = str(caught.value)
    assert "\n" not in text
    assert text.startswith("test.toml: "), text
    assert message in text, text


# -- the controller: accepted forms -------------------------------------------------------------------


def test_no_controller_is_none_and_no_claims_is_empty() -> None:
    plain = derivation("")
    assert controller_of(plain) is None
    assert claims_of(plain) == ()


def test_an_expression_controller_with_its_gains() -> None:
    spec = controller_of(derivation(EXPRESSION_CONTROLLER))
    assert spec.form == "expression"
    assert spec.builtin is None and spec.python is None and spec.options == {}
    assert spec.gains == {"k1": 10.0, "k2": 1.0, "k3": -1.5, "k4": 0.0}
    assert list(spec.gains) == ["k1", "k2", "k3", "k4"]  # file order
    assert all(type(value) is float for value in spec.gains.values())
    assert all(symbol.is_real for symbol in spec.gain_symbols.values())
    q1, q2, dq1, dq2 = sp.symbols("q1 q2 dq1 dq2", real=True)
    k = [spec.gain_symbols[f"k{i}"] for i in range(1, 5)]
    assert sp.simplify(spec.expression.expr + (k[0] * q1 + k[1] * q2 + k[2] * dq1 + k[3] * dq2)) == 0
    assert spec.expression.where == "test.toml: controller.u"
    assert spec.gain_values[k[0]] == 10.0


def test_an_expression_may_use_parameters_definitions_and_constants() -> None:
    spec = controller_of(derivation('[controller]\nu = "-w*sin(q1 - pi/2) - m1*dq1 + E"\n'))
    assert set(spec.expression.names) == {"w", "q1", "m1", "dq1"}
    assert spec.gains == {} and spec.gain_symbols == {}


def test_a_constant_input_written_as_a_number() -> None:
    spec = controller_of(derivation("[controller]\nu = 0\n"))
    assert spec.form == "expression" and spec.expression.expr == 0


def test_the_quotient_builtin_defaults_to_unwrapped_angles_and_the_papers_gains() -> None:
    spec = controller_of(derivation('[controller]\nbuiltin = "quotient"\n'))
    assert (spec.form, spec.builtin, spec.options, spec.gains) == ("builtin", "quotient", {"angles": "unwrapped"}, {})
    assert spec.expression is None and spec.python is None


def test_the_quotient_builtin_with_wrapped_angles_and_its_four_gains() -> None:
    spec = controller_of(derivation("""
        [controller]
        builtin = "quotient"
        angles = "wrapped"
        [controller.gains]
        k1 = 10.0
        k2 = 1.0
        k3 = 1.0
        k4 = 1.0
    """))
    assert spec.options == {"angles": "wrapped"}
    assert spec.gains == {"k1": 10.0, "k2": 1.0, "k3": 1.0, "k4": 1.0}


def test_the_spong_builtin_has_no_options() -> None:
    spec = controller_of(derivation('[controller]\nbuiltin = "spong"\n'))
    assert (spec.builtin, spec.options, spec.gains) == ("spong", {}, {})


@pytest.mark.parametrize("target", ["mylaws:torque", "my_pkg.laws.pendubot:torque", "pkg:Law.torque"])
def test_a_python_controller_is_kept_as_written(target: str) -> None:
    spec = controller_of(derivation(f'[controller]\npython = "{target}"\n[controller.gains]\nk1 = 2.0\n'))
    assert (spec.form, spec.python, spec.expression, spec.gains) == ("python", target, None, {"k1": 2.0})


# -- the controller: refused --------------------------------------------------------------------------


CONTROLLER_ERRORS = {
    "unknown key": ('[controller]\nu = "0"\nlimit = 2\n', ("controller.limit: unknown key (allowed in [controller]: "
                                                          "u, builtin, python, gains, angles)")),
    "no form": ("[controller]\n[controller.gains]\nk1 = 1\n", "controller: give exactly one of u, builtin, python"),
    "two forms": ('[controller]\nu = "0"\nbuiltin = "spong"\n', ("controller: give exactly one of u, builtin, python "
                                                                 "(got u, builtin)")),
    "three forms": ('[controller]\nu = "0"\nbuiltin = "spong"\npython = "a:b"\n', "(got u, builtin, python)"),
    "undeclared name": ('[controller]\nu = "-k*q1"\n', "controller.u: 'k' is not a declared name"),
    "a call outside the whitelist": ('[controller]\nu = "__import__(\'os\')"\n',
                                     "controller.u: a call of '__import__', which is not one of the functions"),
    "a method call": ('[controller]\nu = "__import__(\'os\').system(\'true\')"\n',
                      "controller.u: attribute access ('.system') is not allowed"),
    "an attribute": ('[controller]\nu = "q1.real"\n', "controller.u: attribute access"),
    "the input itself": ('[controller]\nu = "-q1 + 0*tau"\n', "controller.u: uses the input 'tau' itself"),
    "the input through a definition": ('[controller]\nu = "-q1 + push"\n',
                                       "controller.u: uses the definition 'push', which depends on the input 'tau'"),
    "u a boolean": ("[controller]\nu = true\n", "controller.u: must be an expression (a string), got a boolean"),
    "u a list": ('[controller]\nu = ["q1"]\n', "controller.u: must be an expression (a string), got a list"),
    "u not finite": ("[controller]\nu = nan\n", "controller.u: must be finite, got nan"),
    "an unused gain": ('[controller]\nu = "-k1*q1"\n[controller.gains]\nk1 = 1.0\nk9 = 2.0\n',
                       "controller.gains.k9: is not used by controller.u"),
    "gains not a table": ('[controller]\nu = "0"\ngains = [1, 2]\n', ("controller.gains: must be a table "
                                                                      "[controller.gains] of name = number, got a list")),
    "gain clashes with a parameter": ('[controller]\nu = "0"\n[controller.gains]\nm1 = 1.0\n',
                                      "controller.gains.m1: 'm1' is already declared as a parameter"),
    "gain clashes with a coordinate": ('[controller]\nu = "0"\n[controller.gains]\nq2 = 1.0\n',
                                       "controller.gains.q2: 'q2' is already declared as a coordinate"),
    "gain clashes with a rate": ('[controller]\nu = "0"\n[controller.gains]\ndq1 = 1.0\n',
                                 "controller.gains.dq1: 'dq1' is already declared as a rate"),
    "gain clashes with the input": ('[controller]\nu = "0"\n[controller.gains]\ntau = 1.0\n',
                                    "controller.gains.tau: 'tau' is already declared as the input"),
    "gain clashes with a definition": ('[controller]\nu = "0"\n[controller.gains]\nw = 1.0\n',
                                       "controller.gains.w: 'w' is already declared as a definition"),
    "gain named like a function": ('[controller]\nu = "0"\n[controller.gains]\nsin = 1.0\n',
                                   "controller.gains.sin: 'sin' is reserved"),
    "gain named like a constant": ('[controller]\nu = "0"\n[controller.gains]\npi = 1.0\n',
                                   "controller.gains.pi: 'pi' is reserved"),
    "gain not an identifier": ('[controller]\nu = "0"\n[controller.gains]\n"1k" = 1.0\n',
                               "controller.gains.1k: '1k' is not a valid name"),
    "gain a keyword": ('[controller]\nu = "0"\n[controller.gains]\nlambda = 1.0\n',
                       "controller.gains.lambda: 'lambda' is not a valid name"),
    "gain a string": ('[controller]\nu = "-k1*q1"\n[controller.gains]\nk1 = "10"\n',
                      "controller.gains.k1: must be a number, got a string"),
    "gain a boolean": ('[controller]\nu = "-k1*q1"\n[controller.gains]\nk1 = true\n',
                       "controller.gains.k1: must be a number, got a boolean"),
    "gain not a number": ('[controller]\nu = "-k1*q1"\n[controller.gains]\nk1 = nan\n',
                          "controller.gains.k1: must be finite, got nan"),
    "gain infinite": ('[controller]\nu = "-k1*q1"\n[controller.gains]\nk1 = -inf\n',
                      "controller.gains.k1: must be finite, got -inf"),
    "unknown builtin": ('[controller]\nbuiltin = "lqr"\n', ("controller.builtin: 'lqr' is not a builtin controller "
                                                            "(choose from quotient, spong)")),
    "builtin not a string": ("[controller]\nbuiltin = 1\n", "controller.builtin: an integer is not a builtin"),
    "bad angle treatment": ('[controller]\nbuiltin = "quotient"\nangles = "modulo"\n',
                            "controller.angles: must be one of 'unwrapped', 'wrapped', got 'modulo'"),
    "angles not a string": ('[controller]\nbuiltin = "quotient"\nangles = 1\n', "controller.angles: must be one of"),
    "angles for spong": ('[controller]\nbuiltin = "spong"\nangles = "wrapped"\n',
                         "controller.angles: is not an option of the spong controller (it has none)"),
    "angles for an expression": ('[controller]\nu = "0"\nangles = "wrapped"\n',
                                 "controller.angles: is an option of builtin controllers"),
    "angles for python": ('[controller]\npython = "a:b"\nangles = "wrapped"\n',
                          "controller.angles: is an option of builtin controllers"),
    "quotient gain unknown": (('[controller]\nbuiltin = "quotient"\n[controller.gains]\nk1 = 1\nk2 = 1\nk3 = 1\n'
                              'k4 = 1\nk5 = 1\n'), "controller.gains.k5: the quotient controller's gains are k1, k2, k3, k4"),
    "quotient gain not positive": (('[controller]\nbuiltin = "quotient"\n[controller.gains]\nk1 = 1\nk2 = -1\nk3 = 1\n'
                                   'k4 = 1\n'), "controller.gains.k2: must be positive for the quotient law, got -1.0"),
    "quotient gains partial": ('[controller]\nbuiltin = "quotient"\n[controller.gains]\nk1 = 5.0\n',
                               ("controller.gains: the quotient controller takes k1, k2, k3, k4: all of them, or none "
                               "for the paper's k = (10, 1, 1, 1); missing k2, k3, k4")),
    "spong with gains": ('[controller]\nbuiltin = "spong"\n[controller.gains]\nk1 = 5.0\n',
                         "controller.gains: the spong controller takes no gains (it uses Drake's)"),
    "python with a space": ('[controller]\npython = "os system"\n', "controller.python: must be 'module:function'"),
    "python without a function": ('[controller]\npython = "os:"\n', "controller.python: must be 'module:function'"),
    "python without a module": ('[controller]\npython = ":system"\n', "controller.python: must be 'module:function'"),
    "python with an empty part": ('[controller]\npython = "a..b:f"\n', "controller.python: must be 'module:function'"),
    "python with two colons": ('[controller]\npython = "a:b:c"\n', "controller.python: must be 'module:function'"),
    "python with a call": ('[controller]\npython = "os:system(1)"\n', "controller.python: must be 'module:function'"),
    "python with a keyword": ('[controller]\npython = "import:f"\n', "controller.python: must be 'module:function'"),
    "python not a string": ("[controller]\npython = 3\n", ("controller.python: must be a string 'module:function', "
                                                          "got an integer")),
}


@pytest.mark.parametrize("tail, message", CONTROLLER_ERRORS.values(), ids=CONTROLLER_ERRORS.keys())
def test_bad_controllers_are_refused_in_one_line(tail: str, message: str) -> None:
    parsed = derivation(tail)
    refused(lambda: controller_of(parsed), message)


@pytest.mark.parametrize("robot", ["pendubot", "cartpole"])
@pytest.mark.parametrize("builtin", sorted(BUILTIN_CONTROLLERS))
def test_a_builtin_acrobot_law_is_refused_for_another_robot(robot: str, builtin: str) -> None:
    parsed = derivation(f'[controller]\nbuiltin = "{builtin}"\n', robot=robot)
    refused(lambda: controller_of(parsed), f"controller.builtin: '{builtin}' is a controller for the acrobot "
                                           f"(a two-link arm actuated at the elbow); the robot is '{robot}'")


def test_a_bad_expression_names_the_file_and_the_key() -> None:
    parsed = derivation('[controller]\nu = "-k1*q1"\n[controller.gains]\nk2 = 1.0\n')
    refused(lambda: controller_of(parsed), "test.toml: controller.u: 'k1' is not a declared name")


# -- a python controller is never imported ---------------------------------------------------------------


def test_reading_a_python_controller_imports_nothing() -> None:
    # Warm up: the first read may import lazily what reading itself needs.
    controller_of(derivation('[controller]\npython = "warm.up:torque"\n'))
    before = set(sys.modules)
    for target in ("os:system", "antigravity:fly", "qtoolkit_never_a_module.sub:torque"):
        spec = controller_of(derivation(f'[controller]\npython = "{target}"\n'))
        assert spec.python == target
    assert set(sys.modules) == before
    assert "antigravity" not in sys.modules and "qtoolkit_never_a_module" not in sys.modules


def test_reading_a_python_controller_imports_nothing_in_a_fresh_interpreter() -> None:
    # In a fresh process nothing else can have imported the module already.
    script = textwrap.dedent(f"""
        import sys
        from qtoolkit.derivations.claims import claims_of, controller_of
        from qtoolkit.derivations.document import derivation_from_text
        text = {BASE.format(robot="bundled", top="") + '[controller]' + chr(10) + 'python = "antigravity:fly"' + chr(10)!r}
        spec = controller_of(derivation_from_text(text, path="test.toml"))
        claims_of(derivation_from_text(text, path="test.toml"))
        print(spec.python, "antigravity" in sys.modules, "webbrowser" in sys.modules)
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.split() == ["antigravity:fly", "False", "False"]


# -- claims: accepted, with their defaults ---------------------------------------------------------------


def test_every_kind_with_only_its_required_fields_gets_its_defaults() -> None:
    parsed = claims("""
        [[claims]]
        kind = "equilibrium"
        state = [0, 0, 0, 0]

        [[claims]]
        kind = "eigenvalues"
        at = [0, 0, 0, 0]
        values = [-1, -1, -1, -1]

        [[claims]]
        kind = "involutive"
        order = 1
        holds = true

        [[claims]]
        kind = "feedback_linearizable"
        holds = false

        [[claims]]
        kind = "reaches"
        from = [3.141592653589793, 0, 0, 0]
        to = [0, 0, 0, 0]
        within = 30
    """)
    assert [claim.id for claim in parsed] == ["claim-1", "claim-2", "claim-3", "claim-4", "claim-5"]
    assert [claim.index for claim in parsed] == [0, 1, 2, 3, 4]
    assert [claim.kind for claim in parsed] == list(CLAIM_KINDS)
    equilibrium, eigenvalues, involutive, linearizable, reaches = (claim.fields for claim in parsed)
    assert equilibrium == {"state": (0.0, 0.0, 0.0, 0.0), "u": 0.0, "stable": None}
    assert eigenvalues == {"at": (0.0,) * 4, "values": (-1 + 0j,) * 4, "tolerance": DEFAULT_EIGENVALUE_TOLERANCE}
    assert involutive == {"order": 1, "holds": True}
    assert linearizable == {"holds": False}
    assert reaches == {"from": (math.pi, 0.0, 0.0, 0.0), "to": (0.0,) * 4, "within": 30.0, "torque_limit": None,
                       "duration": 30.0, "tolerance": DEFAULT_REACH_TOLERANCE}
    assert all(type(value) is float for value in (*equilibrium["state"], reaches["within"], reaches["duration"]))
    assert type(involutive["order"]) is int


def test_every_field_given() -> None:
    parsed = claims("""
        [[claims]]
        id = "hanging"
        kind = "equilibrium"
        state = [3.141592653589793, 0, 0, 0]
        u = -0.5
        stable = true

        [[claims]]
        id = "run.1"
        kind = "reaches"
        from = [0.1, 0, 0, 0]
        to = [0, 0, 0, 0]
        within = 5
        torque_limit = 20
        duration = 8.5
        tolerance = 0.01
    """)
    assert parsed[0].fields == {"state": (math.pi, 0.0, 0.0, 0.0), "u": -0.5, "stable": True}
    assert parsed[1].fields == {"from": (0.1, 0.0, 0.0, 0.0), "to": (0.0,) * 4, "within": 5.0, "torque_limit": 20.0,
                                "duration": 8.5, "tolerance": 0.01}
    assert [claim.id for claim in parsed] == ["hanging", "run.1"]
    assert parsed[1].key() == "claims[2]" and parsed[1].key("within") == "claims[2].within"
    assert parsed[1].spec is CLAIM_KINDS["reaches"]


def test_complex_eigenvalues_are_re_im_pairs_closed_under_conjugation() -> None:
    claim = one_claim("""
        kind = "eigenvalues"
        at = [0, 0, 0, 0]
        values = [[-1, 2], -3, [-1, -2], [-4.5, 0]]
        tolerance = 1e-3
    """)
    assert claim.fields["values"] == (-1 + 2j, -3 + 0j, -1 - 2j, -4.5 + 0j)
    assert claim.fields["tolerance"] == 1e-3


def test_repeated_complex_pairs_are_counted_with_multiplicity() -> None:
    claim = one_claim("""
        kind = "eigenvalues"
        at = [0, 0, 0, 0]
        values = [[-1, 1], [-1, 1], [-1, -1], [-1, -1]]
    """)
    assert sorted(claim.fields["values"], key=lambda z: z.imag) == [-1 - 1j, -1 - 1j, -1 + 1j, -1 + 1j]


def test_claims_without_a_controller_for_the_open_loop_kinds() -> None:
    parsed = claims("""
        [[claims]]
        kind = "equilibrium"
        state = [0, 0, 0, 0]
        [[claims]]
        kind = "involutive"
        order = 0
        holds = true
        [[claims]]
        kind = "feedback_linearizable"
        holds = false
    """, controller=False)
    assert [claim.kind for claim in parsed] == ["equilibrium", "involutive", "feedback_linearizable"]


def test_an_empty_array_of_claims() -> None:
    assert claims("", top="claims = []") == ()


TOP_LEVEL_ERRORS = {
    "controller not a table": ("controller = 3", lambda parsed: controller_of(parsed),
                               "controller: must be a table [controller], got an integer"),
    "controller a list": ("controller = [1]", lambda parsed: controller_of(parsed),
                          "controller: must be a table [controller], got a list"),
    "claims not an array": ("claims = 3", lambda parsed: claims_of(parsed),
                            "claims: must be an array of tables [[claims]], got an integer"),
    "a claim not a table": ("claims = [1]", lambda parsed: claims_of(parsed),
                            "claims[1]: must be a table ([[claims]]), got an integer"),
}


@pytest.mark.parametrize("top, read, message", TOP_LEVEL_ERRORS.values(), ids=TOP_LEVEL_ERRORS.keys())
def test_top_level_keys_of_the_wrong_type(top: str, read, message: str) -> None:
    parsed = derivation("", top=top)
    refused(lambda: read(parsed), message)


def test_the_highest_order_is_2n_minus_1() -> None:
    assert one_claim('kind = "involutive"\norder = 3\nholds = false\n').fields["order"] == 3


def test_runs_up_to_the_longest_allowed() -> None:
    claim = one_claim(f'kind = "reaches"\nfrom = [0, 0, 0, 0]\nto = [0, 0, 0, 0]\nwithin = {MAX_RUN_DURATION}\n')
    assert claim.fields["duration"] == MAX_RUN_DURATION


# -- claims: refused ------------------------------------------------------------------------------------------


STATE = "[0, 0, 0, 0]"
REACHES = f'kind = "reaches"\nfrom = {STATE}\nto = {STATE}\n'
EIGENVALUES = f'kind = "eigenvalues"\nat = {STATE}\n'

CLAIM_ERRORS = {
    "claims a table": ('[claims]\nkind = "equilibrium"\n', "claims: must be an array of tables [[claims]], got a table"),
    "missing kind": ("[[claims]]\nstate = [0, 0, 0, 0]\n", ("claims[1].kind: is required (one of equilibrium, "
                                                           "eigenvalues, involutive, feedback_linearizable, reaches)")),
    "unknown kind": ('[[claims]]\nkind = "stability"\n', "claims[1].kind: 'stability' is not a claim kind (choose from"),
    "kind not a string": ("[[claims]]\nkind = 1\n", "claims[1].kind: an integer is not a claim kind"),
    "unknown field": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nvelocity = 1\n',
                      "claims[1].velocity: unknown field (an 'equilibrium' claim has kind, id, statement, state, u, stable)"),
    "field of another kind": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nwithin = 1\n',
                              "claims[1].within: unknown field"),
    "missing state": ('[[claims]]\nkind = "equilibrium"\n', ("claims[1].state: is required (an 'equilibrium' claim "
                                                            "needs state)")),
    "missing values": (f"[[claims]]\n{EIGENVALUES}", ("claims[1].values: is required (an 'eigenvalues' claim needs "
                                                      "at, values)")),
    "missing holds": ('[[claims]]\nkind = "involutive"\norder = 1\n', "claims[1].holds: is required"),
    "missing within": (f"[[claims]]\n{REACHES}", ("claims[1].within: is required (a 'reaches' claim needs from, to, "
                                                  "within)")),
    "missing from": (f'[[claims]]\nkind = "reaches"\nto = {STATE}\nwithin = 1\n', "claims[1].from: is required"),
    "state too short": ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0]\n',
                        "claims[1].state: must be a list of 4 numbers, x = (q1, q2, dq1, dq2), got a list of 3"),
    "state too long": ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0, 0, 0]\n', "got a list of 5"),
    "state not a list": ('[[claims]]\nkind = "equilibrium"\nstate = 0\n', ("claims[1].state: must be a list of 4 "
                                                                          "numbers, x = (q1, q2, dq1, dq2), got an integer")),
    "state entry a string": ('[[claims]]\nkind = "equilibrium"\nstate = [0, "pi", 0, 0]\n',
                             "claims[1].state[2]: must be a number, got a string"),
    "state entry a boolean": ('[[claims]]\nkind = "equilibrium"\nstate = [true, 0, 0, 0]\n',
                              "claims[1].state[1]: must be a number, got a boolean"),
    "state entry nan": ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0, nan]\n',
                        "claims[1].state[4]: must be finite, got nan"),
    "state entry inf": ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, inf, 0]\n',
                        "claims[1].state[3]: must be finite, got inf"),
    "state entry a list": ('[[claims]]\nkind = "equilibrium"\nstate = [[0], 0, 0, 0]\n',
                           "claims[1].state[1]: must be a number, got a list"),
    "equilibrium u a boolean": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nu = false\n',
                                "claims[1].u: must be a number, got a boolean"),
    "equilibrium u not finite": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nu = nan\n',
                                 "claims[1].u: must be finite, got nan"),
    "stable a number": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nstable = 1\n',
                        "claims[1].stable: must be true or false, got an integer"),
    "stable a string": (f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\nstable = "yes"\n',
                        "claims[1].stable: must be true or false, got a string"),
    "at too short": ('[[claims]]\nkind = "eigenvalues"\nat = [0, 0]\nvalues = [-1, -1, -1, -1]\n',
                     "claims[1].at: must be a list of 4 numbers"),
    "too few eigenvalues": (f"[[claims]]\n{EIGENVALUES}values = [-1, -1, -1]\n",
                            ("claims[1].values: must be a list of 4 eigenvalues (a number, or [re, im] for a complex "
                            "one), got a list of 3")),
    "eigenvalues not a list": (f"[[claims]]\n{EIGENVALUES}values = -1\n",
                               "claims[1].values: must be a list of 4 eigenvalues"),
    "eigenvalue a triple": (f"[[claims]]\n{EIGENVALUES}values = [[-1, 2, 0], [-1, -2], -1, -1]\n",
                            "claims[1].values[1]: a complex eigenvalue is [re, im], got a list of 3"),
    "eigenvalue a string": (f'[[claims]]\n{EIGENVALUES}values = ["-1+2j", "-1-2j", -1, -1]\n',
                            "claims[1].values[1]: must be a number, got a string"),
    "eigenvalue part a string": (f'[[claims]]\n{EIGENVALUES}values = [[-1, "2"], [-1, -2], -1, -1]\n',
                                 "claims[1].values[1][2]: must be a number, got a string"),
    "eigenvalue part nan": (f"[[claims]]\n{EIGENVALUES}values = [[nan, 2], [-1, -2], -1, -1]\n",
                            "claims[1].values[1][1]: must be finite, got nan"),
    "eigenvalue a boolean": (f"[[claims]]\n{EIGENVALUES}values = [-1, -1, -1, false]\n",
                             "claims[1].values[4]: must be a number, got a boolean"),
    "eigenvalue without its conjugate": (f"[[claims]]\n{EIGENVALUES}values = [[-1, 2], [-1, 2], -1, -1]\n",
                                         ("claims[1].values: [-1.0, 2.0] has no conjugate [-1.0, -2.0] (a real closed "
                                         "loop's complex eigenvalues come in conjugate pairs)")),
    "eigenvalue tolerance zero": (f"[[claims]]\n{EIGENVALUES}values = [-1, -1, -1, -1]\ntolerance = 0\n",
                                  "claims[1].tolerance: must be positive, got 0.0"),
    "order a float": ('[[claims]]\nkind = "involutive"\norder = 1.0\nholds = true\n',
                      "claims[1].order: must be an integer, got a number"),
    "order a boolean": ('[[claims]]\nkind = "involutive"\norder = true\nholds = true\n',
                        "claims[1].order: must be an integer, got a boolean"),
    "order negative": ('[[claims]]\nkind = "involutive"\norder = -1\nholds = true\n',
                       "claims[1].order: must be between 0 and 3 (Δ_0 … Δ_3 of a system with 4 states), got -1"),
    "order too high": ('[[claims]]\nkind = "involutive"\norder = 4\nholds = true\n',
                       "claims[1].order: must be between 0 and 3"),
    "holds a string": ('[[claims]]\nkind = "feedback_linearizable"\nholds = "no"\n',
                       "claims[1].holds: must be true or false, got a string"),
    "within zero": (f"[[claims]]\n{REACHES}within = 0\n", "claims[1].within: must be positive, got 0.0"),
    "within negative": (f"[[claims]]\n{REACHES}within = -1.5\n", "claims[1].within: must be positive, got -1.5"),
    "within a boolean": (f"[[claims]]\n{REACHES}within = true\n", "claims[1].within: must be a number, got a boolean"),
    "within infinite": (f"[[claims]]\n{REACHES}within = inf\n", "claims[1].within: must be finite, got inf"),
    "within too long": (f"[[claims]]\n{REACHES}within = 5000\n",
                        f"claims[1].within: 5000.0 s is longer than the {MAX_RUN_DURATION:g} s allowed"),
    "duration too long": (f"[[claims]]\n{REACHES}within = 5\nduration = 1e4\n",
                          f"claims[1].duration: 10000.0 s is longer than the {MAX_RUN_DURATION:g} s allowed"),
    "duration shorter than within": (f"[[claims]]\n{REACHES}within = 5\nduration = 4\n",
                                     "claims[1].duration: 4.0 s is shorter than within = 5.0 s"),
    "torque limit zero": (f"[[claims]]\n{REACHES}within = 5\ntorque_limit = 0\n",
                          "claims[1].torque_limit: must be positive, got 0.0"),
    "torque limit a string": (f'[[claims]]\n{REACHES}within = 5\ntorque_limit = "20 N m"\n',
                              "claims[1].torque_limit: must be a number, got a string"),
    "reach tolerance negative": (f"[[claims]]\n{REACHES}within = 5\ntolerance = -0.1\n",
                                 "claims[1].tolerance: must be positive, got -0.1"),
    "to with the wrong length": (f'[[claims]]\nkind = "reaches"\nfrom = {STATE}\nto = [0, 0]\nwithin = 1\n',
                                 "claims[1].to: must be a list of 4 numbers"),
    "id not a string": (f'[[claims]]\nid = 3\nkind = "equilibrium"\nstate = {STATE}\n',
                        "claims[1].id: must be a string, got an integer"),
    "id empty": (f'[[claims]]\nid = ""\nkind = "equilibrium"\nstate = {STATE}\n',
                 "claims[1].id: '' is not a valid id (1 to 64 letters, digits and _ . -, starting with a letter or digit)"),
    "id with a space": (f'[[claims]]\nid = "my claim"\nkind = "equilibrium"\nstate = {STATE}\n',
                        "claims[1].id: 'my claim' is not a valid id"),
    "id starting with a dash": (f'[[claims]]\nid = "-x"\nkind = "equilibrium"\nstate = {STATE}\n',
                                "claims[1].id: '-x' is not a valid id"),
    "id too long": (f'[[claims]]\nid = "{"a" * 65}"\nkind = "equilibrium"\nstate = {STATE}\n', "is not a valid id"),
    "id repeated": ((f'[[claims]]\nid = "up"\nkind = "equilibrium"\nstate = {STATE}\n'
                    f'[[claims]]\nid = "up"\nkind = "equilibrium"\nstate = {STATE}\n'),
                    "claims[2].id: 'up' is already the id of claims[1]"),
    "id repeating a default": ((f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\n'
                               f'[[claims]]\nid = "claim-1"\nkind = "equilibrium"\nstate = {STATE}\n'),
                               "claims[2].id: 'claim-1' is already the id of claims[1]"),
    "a default repeating an id": ((f'[[claims]]\nid = "claim-2"\nkind = "equilibrium"\nstate = {STATE}\n'
                                  f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\n'),
                                  "claims[2].id: 'claim-2' is already the id of claims[1] (its default id; give it an id)"),
    "statement not a string": (f'[[claims]]\nstatement = 1\nkind = "equilibrium"\nstate = {STATE}\n',
                               "claims[1].statement: must be a string, got an integer"),
    "statement too long": (f'[[claims]]\nstatement = "{"a" * 301}"\nkind = "equilibrium"\nstate = {STATE}\n',
                           "claims[1].statement: is 301 characters, more than the 300 allowed"),
    "statement of two lines": (f'[[claims]]\nstatement = "a\\nb"\nkind = "equilibrium"\nstate = {STATE}\n',
                               "claims[1].statement: must be one line of text (no control characters)"),
    "the error names the right claim": ((f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\n'
                                        '[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0, "x"]\n'),
                                        "claims[2].state[4]: must be a number, got a string"),
}


@pytest.mark.parametrize("tail, message", CLAIM_ERRORS.values(), ids=CLAIM_ERRORS.keys())
def test_bad_claims_are_refused_in_one_line(tail: str, message: str) -> None:
    refused(lambda: claims(tail), message)


def test_a_statement_is_kept_and_defaults_to_empty() -> None:
    first, second = claims(f'[[claims]]\nstatement = " Section II: it is one "\nkind = "equilibrium"\nstate = {STATE}\n'
                           f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\n')
    assert (first.statement, second.statement) == ("Section II: it is one", "")


@pytest.mark.parametrize("body", [f"{EIGENVALUES}values = [-1, -1, -1, -1]\n", f"{REACHES}within = 5\n"],
                         ids=["eigenvalues", "reaches"])
def test_a_closed_loop_claim_needs_a_controller(body: str) -> None:
    kind = "an 'eigenvalues'" if "eigenvalues" in body else "a 'reaches'"
    refused(lambda: claims("[[claims]]\n" + body, controller=False),
            f"test.toml: claims[1]: {kind} claim is about the closed loop: the file needs a [controller]")


def test_too_many_claims() -> None:
    entry = f'[[claims]]\nkind = "equilibrium"\nstate = {STATE}\n'
    assert len(claims(entry * MAX_CLAIMS)) == MAX_CLAIMS
    refused(lambda: claims(entry * (MAX_CLAIMS + 1)), f"claims: {MAX_CLAIMS + 1} claims, more than the {MAX_CLAIMS} allowed")


def test_the_state_length_follows_the_derivation() -> None:
    one_link = """
        [derivation]
        title = "pendulum"
        [robot]
        named = "pendulum"
        [parameters]
        m = 1.0
        [coordinates]
        q = ["th"]
        v = ["dth"]
        u = "tau"
        [model]
        gravity = ["m*sin(th)"]
        [[claims]]
        kind = "equilibrium"
        state = [0, 0, 0, 0]
    """
    parsed = derivation_from_text(textwrap.dedent(one_link), path="test.toml")
    refused(lambda: claims_of(parsed), "claims[1].state: must be a list of 2 numbers, x = (th, dth), got a list of 4")


# -- the schema and the bundled files ----------------------------------------------------------------------


def test_the_kinds_table_lists_every_kind_and_field() -> None:
    table = claim_kinds_table()
    for kind in CLAIM_KINDS.values():
        assert f"`{kind.name}`" in table
        for field in kind.fields:
            assert f"`{field.name}`" in table
            assert kind.field(field.name) is field


@pytest.mark.parametrize("name", sorted(BUNDLED_DERIVATIONS))
def test_every_bundled_file_reads_its_controller_and_claims(name: str) -> None:
    bundled = load_bundled_derivation(name)
    controller_of(bundled)
    claims_of(bundled)


BUNDLED_CLAIMS = {
    "pendubot_textbook": ["equilibrium", "eigenvalues", "involutive", "feedback_linearizable", "reaches", "reaches"],
    "cartpole_textbook": ["equilibrium", "eigenvalues", "involutive", "feedback_linearizable", "reaches", "reaches"],
}


@pytest.mark.parametrize("name", sorted(BUNDLED_CLAIMS))
def test_the_bundled_pendubot_and_cartpole_carry_a_linear_law_and_claims(name: str) -> None:
    bundled = load_bundled_derivation(name)
    spec = controller_of(bundled)
    assert spec.form == "expression" and list(spec.gains) == ["k1", "k2", "k3", "k4"]
    parsed = claims_of(bundled)
    assert [claim.kind for claim in parsed] == BUNDLED_CLAIMS[name]
    assert len({claim.id for claim in parsed}) == len(parsed)
    # The law is linear state feedback that vanishes where the claims linearise it and send the runs.
    law = spec.expression.expr.xreplace(spec.gain_values)
    state = bundled.state
    assert all(sp.diff(law, a, b) == 0 for a in state for b in state)
    upright = {claim.fields["at"] for claim in parsed if claim.kind == "eigenvalues"}
    upright |= {claim.fields["to"] for claim in parsed if claim.kind == "reaches"}
    (point,) = upright
    assert abs(float(law.xreplace(dict(zip(state, point))))) < 1e-12


def test_the_bundled_cartpole_gains_place_the_claimed_poles_on_its_own_model() -> None:
    # The one eigenvalue claim built to hold: the gains are a pole placement on the file's own
    # model, written to 17 digits, so that the placed poles are met far inside the tolerance.
    bundled = load_bundled_derivation("cartpole_textbook")
    spec = controller_of(bundled)
    (claim,) = [claim for claim in claims_of(bundled) if claim.kind == "eigenvalues"]
    values = bundled.parameter_rationals()
    entries = {group: [bundled.expanded(entry.expression.expr).xreplace(values) for entry in entries]
               for group, entries in bundled.groups.items()}
    mass = sp.Matrix(2, 2, entries["M"])
    forces = sp.Matrix(entries["bias"]) + sp.Matrix(entries["gravity"])
    law = spec.expression.expr.xreplace({symbol: sp.Rational(repr(v)) for symbol, v in spec.gain_values.items()})
    accelerations = mass.inv() * (sp.Matrix([law, 0]) - forces)
    field = sp.Matrix([*bundled.v, *accelerations])
    at = {symbol: value for symbol, value in zip(bundled.state, (0, sp.pi, 0, 0))}
    assert claim.fields["at"] == (0.0, math.pi, 0.0, 0.0)
    jacobian = field.jacobian(bundled.state).xreplace(at)
    computed = np.sort(np.linalg.eigvals(np.array(jacobian.evalf(30), dtype=float)).real)
    np.testing.assert_allclose(computed, np.sort(np.real(claim.fields["values"])), rtol=0, atol=1e-10)

"""Claims in derivation files: each kind holding and failing, the three controller forms, runs.

The expected verdicts come from cases whose answer is known independently: poles placed exactly
(the cart-pole's law was placed at −1…−4 on its own model), an undamped pendulum hanging
(stable, not asymptotically: Lagrange–Dirichlet), Δ0 = span{g} (always involutive), the paper's
k = (10, 1, 1, 1) whose exact eigenvalues the `eig` command already derives. A failing eigenvalue
claim's "gains that would make it true" are put back into the file, and the claim then holds.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from qtoolkit.checks.derivation_check import run_check
from qtoolkit.derivations.document import bundled_derivation_path, derivation_from_text

SAMPLES = 20
BUNDLED = {name: bundled_derivation_path(name) for name in ("quotient_paper_section2", "pendubot_textbook", "cartpole_textbook")}


def _text(name: str) -> str:
    return BUNDLED[name].read_text(encoding="utf-8")


def _without_claims(text: str) -> str:
    """The file up to its first [[claims]] (its equations and controller)."""
    return text.split("[[claims]]", 1)[0]


def _check(text: str, tmp_path: Path | None = None, name: str = "copy.toml", **options):
    path = (tmp_path or BUNDLED["pendubot_textbook"].parent) / name
    return run_check(derivation_from_text(text, path=path), samples=SAMPLES, **options)


def _claims(result) -> dict[str, object]:
    return {claim.id: claim for claim in result.claims}


@pytest.fixture(scope="module")
def pendubot():
    return _check(_text("pendubot_textbook"))


@pytest.fixture(scope="module")
def cartpole():
    return _check(_text("cartpole_textbook"))


@pytest.mark.slow
def test_the_bundled_pendubot_claims(pendubot):
    claims = _claims(pendubot)
    assert claims["upright_equilibrium"].verdict == "holds"
    assert claims["delta1_not_involutive"].verdict == "holds"
    assert claims["not_feedback_linearizable"].verdict == "holds"
    assert claims["catch_from_0.1_rad"].verdict == "holds"
    # Designed with link 1's inertia neglected: the true closed loop's poles are elsewhere.
    assert claims["design_poles"].verdict == "fails"
    assert claims["catch_from_0.2_rad"].verdict == "fails"
    assert pendubot.exit_code == 0


def test_the_bundled_cartpole_claims(cartpole):
    claims = _claims(cartpole)
    assert claims["placed_poles"].verdict == "holds"
    # The gains are 17-digit decimals of the placed ones, so the exact eigenvalues are within
    # rounding of −1 … −4 (the exact characteristic polynomial is then irreducible).
    exact = sorted(value[0] for value in claims["placed_poles"].evidence["computed"]["exact"])
    assert exact == pytest.approx([-4.0, -3.0, -2.0, -1.0], abs=1e-12)
    assert claims["feedback_linearizable"].verdict == "fails"
    assert claims["catch_under_5_N"].verdict == "holds"
    assert claims["catch_under_2_N"].verdict == "fails"


def test_eigenvalues_three_ways_agree(cartpole):
    evidence = _claims(cartpole)["placed_poles"].evidence
    assert set(evidence["computed"]) == {"exact", "central_differences", "drake_linearize"}
    assert all(excess <= 1.0 for excess in evidence["match_excess"].values())


@pytest.mark.slow
def test_a_failing_eigenvalue_claim_gives_gains_that_make_it_hold(pendubot, tmp_path):
    gains = _claims(pendubot)["design_poles"].evidence["gains_that_would_hold"]
    text = _text("pendubot_textbook")
    for name, value in gains.items():
        text = "\n".join(f"{name} = {value!r}" if line.split("=")[0].strip() == name and "[" not in line else line
                         for line in text.splitlines())
    claims = _claims(_check(text, tmp_path))
    assert claims["design_poles"].verdict == "holds"


def test_an_undamped_hanging_pendulum_is_stable_but_not_asymptotically(tmp_path):
    text = _without_claims(_text("pendubot_textbook")) + (
        '[[claims]]\nid = "hanging"\nkind = "equilibrium"\nstate = [-1.5707963267948966, 0, 0, 0]\nstable = true\n\n'
        '[[claims]]\nid = "tilted"\nkind = "equilibrium"\nstate = [0.3, 0, 0, 0]\n\n'
        '[[claims]]\nid = "delta0"\nkind = "involutive"\norder = 0\nholds = true\n\n'
        '[[claims]]\nid = "delta1"\nkind = "involutive"\norder = 1\nholds = true\n'
    )
    claims = _claims(_check(text, tmp_path))
    assert claims["hanging"].verdict == "holds"
    assert claims["hanging"].evidence["stability"] == "stable (not asymptotically)"
    assert claims["tilted"].verdict == "fails" and "not an equilibrium" in claims["tilted"].reason
    assert claims["delta0"].verdict == "holds"
    assert claims["delta1"].verdict == "fails"


def test_reaches_is_cross_validated_by_scipy(cartpole):
    evidence = _claims(cartpole)["catch_under_5_N"].evidence
    assert evidence["drake_and_scipy_agree"] is True
    drake, scipy_run = evidence["drake"], evidence["scipy"]
    assert drake["peak_abs_u"] == pytest.approx(5.0, rel=1e-12), "saturated at the claimed limit"
    assert max(abs(a - b) for a, b in zip(drake["final_state"], scipy_run["final_state"])) < 1e-6


def test_the_paper_claims_keep_todays_verdicts(tmp_path):
    """The builtin quotient law with k = (10, 1, 1, 1): eigenvalues −10/9 and −1 (×3), not four at
    −1, which k1 = 9 gives (as `qtoolkit eig --place` finds); from hanging it swings up."""
    text = _text("quotient_paper_section2")
    head, *claims = text.split("[[claims]]")
    keep = [claim for claim in claims if 'id = "eigenvalues_at_minus_one"' in claim or 'id = "swing_up_from_hanging"' in claim]
    result = _check(head + "".join("[[claims]]" + claim for claim in keep), tmp_path)
    found = _claims(result)
    eigen = found["eigenvalues_at_minus_one"]
    assert eigen.verdict == "fails"
    assert eigen.evidence["gains_that_would_hold"] == pytest.approx({"k1": 9.0, "k2": 1.0, "k3": 1.0, "k4": 1.0})
    assert found["swing_up_from_hanging"].verdict == "holds"
    # A smooth closed loop (the builtin law, no torque limit) runs on the fifth-order integrator.
    assert found["swing_up_from_hanging"].evidence["drake"]["integrator"].startswith("runge_kutta5 ")


def test_a_law_with_kinks_runs_on_the_third_order_integrator(pendubot):
    """A torque limit, or a law with Abs, Min, Max, Piecewise, floor…, or a python law: the
    fifth-order method's error estimate does not hold across a kink, so such runs take runge_kutta3."""
    from types import SimpleNamespace

    import sympy as sp

    from qtoolkit.checks.claims_check import reaches_integrator

    q, v = sp.symbols("q v")
    smooth = -3 * sp.sin(q) - v
    assert reaches_integrator(SimpleNamespace(control=smooth, torque_limit=None)) == "runge_kutta5"
    assert reaches_integrator(SimpleNamespace(control=smooth, torque_limit=20.0)) == "runge_kutta3"
    for kinked in (sp.Abs(q) - v, sp.Min(q, 1) - v, sp.Piecewise((q, q > 0), (0, True)), sp.floor(q) - v):
        assert reaches_integrator(SimpleNamespace(control=kinked, torque_limit=None)) == "runge_kutta3", kinked
    assert reaches_integrator(SimpleNamespace(control=None, torque_limit=None)) == "runge_kutta3"  # python law
    # The pendubot's catches run under a 20 N·m limit.
    assert _claims(pendubot)["catch_from_0.2_rad"].evidence["drake"]["integrator"].startswith("runge_kutta3 ")


# -- the python controller form and failures ---------------------------------------------------------


def _cli(*arguments, env_path: Path | None = None):
    import os

    env = dict(os.environ)
    if env_path is not None:
        env["PYTHONPATH"] = str(env_path) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "qtoolkit", "check", *arguments], capture_output=True, text=True,
                          timeout=600, env=env)


def _python_cartpole(tmp_path: Path, body: str) -> Path:
    (tmp_path / "mylaw.py").write_text(body, encoding="utf-8")
    text = _text("cartpole_textbook")
    start = text.index("[controller]")
    controller = '[controller]\npython = "mylaw:torque"\n\n'
    claims = ('[[claims]]\nid = "catch"\nkind = "reaches"\nfrom = [0, 2.84, 0, 0]\nto = [0, 3.141592653589793, 0, 0]\n'
              'within = 10.0\nduration = 15.0\ntorque_limit = 5.0\n')
    path = tmp_path / "python_cartpole.toml"
    path.write_text(text[:start] + controller + claims, encoding="utf-8")
    return path


def test_a_python_controller_runs_as_a_leaf_system_and_agrees_with_the_expression(cartpole, tmp_path):
    import re

    law = next(found for found in re.findall(r'^u = "(.*)"', _text("cartpole_textbook"), flags=re.M) if "k1" in found)
    gains = dict(re.findall(r"^(k\d) = ([-0-9.e]+)", _text("cartpole_textbook"), flags=re.M))
    body = ("import math\n" + "".join(f"{name} = {value}\n" for name, value in gains.items())
            + "def torque(q, v, params):\n    x, theta = q\n    xdot, thetadot = v\n    pi = math.pi\n"
            f"    return {law}\n")
    path = _python_cartpole(tmp_path, body)
    completed = _cli(str(path), "--samples", str(SAMPLES), "--json", env_path=tmp_path)
    assert completed.returncode == 0, completed.stderr
    import json

    claim = json.loads(completed.stdout)["claims"][0]
    assert claim["verdict"] == "holds"
    expression = _claims(cartpole)["catch_under_5_N"].evidence["drake"]["time_to_reach_s"]
    assert claim["evidence"]["drake"]["time_to_reach_s"] == pytest.approx(expression, abs=0.05)


@pytest.mark.parametrize(("body", "fragment"), [
    ("def torque(q, v, params):\n    raise RuntimeError('boom')\n", "raised RuntimeError: boom"),
    ("def torque(q, v, params):\n    return float('nan')\n", "returned nan"),
])
def test_a_python_controller_that_fails_gets_one_line_and_exit_code_2(body, fragment, tmp_path):
    completed = _cli(str(_python_cartpole(tmp_path, body)), "--samples", str(SAMPLES), env_path=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert len(completed.stderr.strip().splitlines()) == 1 and fragment in completed.stderr


@pytest.mark.slow
def test_a_diverging_run_exits_1_with_its_partial_figures(tmp_path):
    # Positive feedback of the cart's velocity: ẍ grows like e^(50 t / (m_c + m_p)).
    text = _without_claims(_text("cartpole_textbook"))
    text = text.replace('u = "-(k1*x + k2*(theta - pi) + k3*xdot + k4*thetadot)"', 'u = "50*xdot + 0*(k1 + k2 + k3 + k4)"', 1)
    text += ('[[claims]]\nid = "runaway"\nkind = "reaches"\nfrom = [0, 3.0, 0, 0]\nto = [0, 3.141592653589793, 0, 0]\n'
             'within = 50.0\n')
    path = tmp_path / "runaway.toml"
    path.write_text(text, encoding="utf-8")
    completed = _cli(str(path), "--samples", str(SAMPLES), "--json")
    import json

    document = json.loads(completed.stdout)
    claim = document["claims"][0]
    assert claim["verdict"] == "fails" and claim["diverged"] is True
    assert completed.returncode == 1
    assert claim["evidence"]["drake"]["final_state"] is not None


@pytest.mark.parametrize(("claim", "fragment"), [
    ('[[claims]]\nkind = "resonates"\n', "claims[1].kind"),
    ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0]\n', "claims[1].state"),
    ('[[claims]]\nkind = "equilibrium"\nstate = [0, 0, 0, nan]\n', "claims[1].state"),
])
def test_a_bad_claim_gets_one_line_and_exit_code_2(claim, fragment, tmp_path, cli_in_process):
    path = tmp_path / "bad.toml"
    path.write_text(_without_claims(_text("cartpole_textbook")) + claim, encoding="utf-8")
    completed = cli_in_process("check", str(path), "--samples", str(SAMPLES))
    assert completed.returncode == 2
    assert len(completed.stderr.strip().splitlines()) == 1 and fragment in completed.stderr, completed.stderr


@pytest.mark.slow
def test_the_validation_report_of_a_derivation_is_a_pdf_with_findings_first(tmp_path):
    from pypdf import PdfReader

    out = tmp_path / "pendubot.pdf"
    completed = _cli(str(BUNDLED["pendubot_textbook"]), "--samples", str(SAMPLES), "--report", str(out))
    assert completed.returncode == 0, completed.stderr
    reader = PdfReader(str(out))
    text = "\n".join(page.extract_text() for page in reader.pages)
    assert len(reader.pages) >= 4
    findings = text.index("Findings")
    assert findings < text.index("Equations of motion", findings) < text.index("Claims", findings)
    for claim in ("design_poles", "catch_from_0.2_rad"):
        assert claim in text
    assert "Figure 1." in text and "**" not in text, "figures numbered; no code-style powers in the typeset report"


def test_a_report_path_that_cannot_be_written_is_refused_before_any_work(tmp_path, cli_in_process):
    completed = _cli(str(BUNDLED["pendubot_textbook"]), "--report", str(tmp_path / "missing" / "r.pdf"))
    assert completed.returncode == 2 and "does not exist" in completed.stderr
    completed = cli_in_process("check", str(BUNDLED["pendubot_textbook"]), "--report", str(tmp_path / "r.txt"))
    assert completed.returncode == 2 and ".pdf" in completed.stderr


def test_the_builtin_spong_law_balances_with_the_lqr_poles(tmp_path):
    """Near the upright the Spong controller is its LQR balancer, u = −K(θ − θ_up): the closed
    loop's eigenvalues are those of A − BK, computed here from Drake's AcrobotPlant (an
    independent plant) and claimed in a file whose robot is the URDF."""
    import numpy as np

    from qtoolkit.control.spong import SpongControllerParameters, balancing_lqr
    from qtoolkit.core.params import AcrobotParams

    lqr = balancing_lqr(AcrobotParams.table1(), SpongControllerParameters.drake_default())
    poles = np.linalg.eigvals(lqr.A - lqr.B @ lqr.K)
    values = ", ".join(f"[{float(value.real)!r}, {float(value.imag)!r}]" if value.imag else repr(float(value.real))
                       for value in poles)
    head = _text("quotient_paper_section2").split("[controller]", 1)[0]
    text = head + f"""
[controller]
builtin = "spong"

[[claims]]
id = "lqr_poles"
kind = "eigenvalues"
at = [0, 0, 0, 0]
values = [{values}]

[[claims]]
id = "balances"
kind = "reaches"
from = [0.05, -0.05, 0, 0]
to = [0, 0, 0, 0]
within = 5.0
"""
    found = _claims(_check(text, tmp_path))
    assert found["lqr_poles"].verdict == "holds", found["lqr_poles"].reason
    assert set(found["lqr_poles"].evidence["computed"]) == {"central_differences"}
    assert found["balances"].verdict == "holds", found["balances"].reason

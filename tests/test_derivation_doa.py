"""``qtoolkit check FILE --doa``: a ``reaches`` claim's domain of attraction through the batch code generator.

Known answers: a damped harmonic oscillator generated as an expression family has a closed-form
solution; a state that does not move is at the target modulo 2π only along an angle; the bundled
pendubot's claims say that its law catches the arm from 0.1 rad and not from 0.2 rad, and the
map's cells at exactly those starts must say the same; the paper's builtin law maps through the
toolkit's own quotient kernel.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from qtoolkit.checks.derivation_check import run_check
from qtoolkit.core import notation
from qtoolkit.derivations.document import bundled_derivation_path, load_derivation
from qtoolkit.studies.batch.codegen import ExpressionKernel, kernel_module, register_expression_kernel
from qtoolkit.studies.batch.derivation_doa import (
    MAX_DOA_GRID, RATE_AGREEMENT, derivation_doa, doa_request,
)
from qtoolkit.studies.batch.simulator import STATUS_CONVERGED, STATUS_NOT_CONVERGED, IntegrationSettings, make_problem, simulate

SAMPLES = 20
#: RK4 at h = 1e-3 s over 5 s on an oscillator of ω = 2 rad/s: global error ~ (ωh)⁴ ωT ≈ 2e-10.
OSCILLATOR_AGREEMENT = 1e-8
PENDUBOT = bundled_derivation_path("pendubot_textbook")
PAPER = bundled_derivation_path("quotient_paper_section2")


def _toy_family() -> str:
    """x1'' = −t0·x1 + u with u = −q0·x3, x2 static; x1 a length, x2 an angle. The parameter names
    are those the code generator uses for its own temporaries (t0, q0): they must not clash."""
    x1, x2, x3, x4 = notation.STATE
    stiffness, damping = sp.Symbol("t0"), sp.Symbol("q0")
    kernel = ExpressionKernel(controller=-damping * x3, plant=(-stiffness * x1, sp.Integer(0), sp.Integer(1), sp.Integer(0)),
                              controller_parameters=("q0",), plant_parameters=("t0",), angles=(False, True),
                              label="a damped oscillator")
    return register_expression_kernel(kernel)


def test_an_expression_family_integrates_a_damped_oscillator_to_its_closed_form():
    family = _toy_family()
    omega, damping = 2.0, 0.4
    settings = IntegrationSettings(step=1e-3, duration=5.0, ball=1e-3, hold=0.0, settle_ball=0.0)
    result = simulate(make_problem(family=family, initial_states=[1.0, 0.0, 0.0, 0.0], plant_parameters=[omega**2],
                                   controller_parameters=[damping], settings=settings))
    decay, damped = damping / 2, math.sqrt(omega**2 - damping**2 / 4)
    t = settings.duration
    position = math.exp(-decay * t) * (math.cos(damped * t) + decay / damped * math.sin(damped * t))
    velocity = -math.exp(-decay * t) * (omega**2 / damped) * math.sin(damped * t)
    assert result.final_states[0, 0] == pytest.approx(position, abs=OSCILLATOR_AGREEMENT)
    assert result.final_states[0, 2] == pytest.approx(velocity, abs=OSCILLATOR_AGREEMENT)


def test_only_an_angle_is_taken_modulo_two_pi():
    family = _toy_family()
    assert kernel_module(family).WRAP_X1 is False and kernel_module(family).WRAP_X2 is True
    settings = IntegrationSettings(step=1e-2, duration=1.0, ball=1e-3, hold=1.0, settle_ball=0.0)
    # Nothing moves (no stiffness, no damping): each run stays where it starts.
    result = simulate(make_problem(family=family, initial_states=[[2 * math.pi, 0, 0, 0], [0, 2 * math.pi, 0, 0]],
                                   plant_parameters=[0.0], controller_parameters=[0.0], settings=settings))
    assert result.status.tolist() == [STATUS_NOT_CONVERGED, STATUS_CONVERGED]


def test_a_malformed_expression_family_is_refused():
    x1 = notation.STATE[0]
    with pytest.raises(ValueError, match="neither x1…x4 nor its parameters"):
        ExpressionKernel(controller=sp.Symbol("k") * x1, plant=(x1, 0, 1, 0), controller_parameters=(),
                         plant_parameters=(), angles=(True, True))


@pytest.fixture(scope="module")
def pendubot_map():
    """The map of `catch_from_0.1_rad` over ±0.45 rad on a 9 × 9 grid: cell centres every 0.1 rad,
    so (q1, q2) = (π/2 + 0.1, 0) and (π/2 + 0.2, 0) — the two claims' starts — are cells."""
    derivation = load_derivation(PENDUBOT)
    request = doa_request(derivation, grid=9, span=0.45)
    maps = []
    run_check(derivation, samples=SAMPLES, claims=False,
              then=lambda _result, context: maps.append(derivation_doa(request, context, seed=1)))
    return maps[0]


def _cell(item, q1: float, q2: float) -> tuple[int, int]:
    first, second = item.axis_values
    i, j = int(np.argmin(np.abs(first - q1))), int(np.argmin(np.abs(second - q2)))
    assert abs(first[i] - q1) < 1e-12 and abs(second[j] - q2) < 1e-12, "the starts must be cell centres"
    return i, j


@pytest.mark.slow
def test_the_pendubot_map_agrees_with_its_claims_and_with_drake(pendubot_map):
    item = pendubot_map
    assert item.kernel_rate_difference <= RATE_AGREEMENT
    assert item.status[_cell(item, math.pi / 2 + 0.1, 0.0)] == STATUS_CONVERGED, "catch_from_0.1_rad holds"
    assert item.status[_cell(item, math.pi / 2 + 0.2, 0.0)] != STATUS_CONVERGED, "catch_from_0.2_rad fails"
    assert 0.0 < item.fraction < 1.0
    agree, samples = item.drake_agreement
    assert samples == 6 and agree == samples, item.drake_samples
    assert {sample["drake"] for sample in item.drake_samples} >= {"holds", "does not reach"}, "both verdicts sampled"
    assert item.changed_at_half_step == 0 and not item.chaotic


@pytest.fixture(scope="module")
def paper_map():
    """The paper file's first `reaches` claim (swing_up_from_hanging) on a 4 × 4 grid over the
    default box (±π about the upright in each angle), one cell run again in Drake."""
    derivation = load_derivation(PAPER)
    request = doa_request(derivation, grid=4)
    maps = []
    run_check(derivation, samples=SAMPLES, claims=False,
              then=lambda _result, context: maps.append(derivation_doa(request, context, drake_samples=1)))
    return maps[0]


#: Each map fixture's (grid, claim, first coordinate's centre and half-width as requested). The
#: paper's map, through the quotient kernel that `make test` compiles anyway, is in `make test`; the
#: pendubot's compiles a kernel of its own (about 25 s on empty caches) and is in the slow suite.
MAPS = {"paper_map": (4, "swing_up_from_hanging", 0.0, math.pi),
        "pendubot_map": (9, "catch_from_0.1_rad", math.pi / 2, 0.45)}


@pytest.mark.parametrize("fixture", ["paper_map", pytest.param("pendubot_map", marks=pytest.mark.slow)])
def test_the_map_as_json_and_as_a_figure(request, fixture):
    import json

    item = request.getfixturevalue(fixture)
    grid, claim, centre, half_width = MAPS[fixture]
    data = json.loads(json.dumps(item.as_dict(), allow_nan=False))
    assert data["grid"] == [grid, grid] and data["claim"] == claim
    assert data["counts"]["converged"] == round(data["fraction"] * grid**2)
    assert data["ranges"][0] == pytest.approx([centre - half_width, centre + half_width])
    from qtoolkit.studies.batch.figures import derivation_doa_figure

    figure = derivation_doa_figure(item)
    assert len(figure.axes) == 1 and f"claim {claim}" in figure.axes[0].get_title()


def test_the_paper_builtin_law_maps_through_the_quotient_kernel(paper_map):
    item = paper_map
    assert item.family == "quotient_unwrapped"
    assert item.kernel_rate_difference <= RATE_AGREEMENT, "the kernel in joint angles is the file's closed loop"
    assert item.drake_agreement == (1, 1)


def _cli(*arguments):
    return subprocess.run([sys.executable, "-m", "qtoolkit", "check", *arguments], capture_output=True, text=True,
                          timeout=600)


DOA_REFUSALS = [
    (("--doa", "--grid", str(MAX_DOA_GRID + 1)), "--grid must be an integer from 2 to"),
    (("--doa", "--claim", "nope"), "no `reaches` claim with id 'nope' (the file's: catch_from_0.1_rad, catch_from_0.2_rad)"),
    (("--span", "0.3"), "--span belongs to --doa; add --doa"),
    (("--doa", "--grid", "400", "--step", "1e-5"), "state-steps, above the limit of"),
    (("--doa", "--step", "0.003"), "is not a whole number of steps"),
]


@pytest.mark.parametrize("arguments, fragment", DOA_REFUSALS)
def test_a_bad_doa_request_is_refused_before_any_work(arguments, fragment, cli_in_process):
    # The first case through a real process, the others in this one (the refusal is the same code).
    if (arguments, fragment) == DOA_REFUSALS[0]:
        completed = _cli(str(PENDUBOT), *arguments)
    else:
        completed = cli_in_process("check", str(PENDUBOT), *arguments)
    assert completed.returncode == 2, completed.stderr
    assert fragment in completed.stderr
    assert completed.stderr.count("\n") == 1 and "Traceback" not in completed.stderr
    assert completed.stdout == "", "refused before the model check printed anything"

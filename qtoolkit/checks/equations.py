r"""Section III of the paper checked equation by equation against the dynamics and the recomputed sweep.

Every printed equation (transcribed, untouched, in :mod:`qtoolkit.paper.section3a` and
:mod:`qtoolkit.paper.section3b`) is compared numerically with the rate the chain rule gives along
the toolkit's *physical* dynamics at seeded samples (:class:`qtoolkit.checks.context.CheckContext`),
which alone decides the verdict, and symbolically with the toolkit's derivation
(:mod:`qtoolkit.method.sweep`, :mod:`qtoolkit.method.backward`) where sympy can decide
(:mod:`qtoolkit.checks.comparison`). Nothing about which equation is wrong is written here: the
transcriptions come in, verdicts come out.

The printed equations are not mutually consistent, so each check names the premise of its main
verdict and evaluates the other readings (:mod:`qtoolkit.checks.context`); ``relative`` re-derives
an equation from the *preceding printed* ones, which shows where an error is inherited. Where a
check fails, ``corrected`` is the form the toolkit derived, with its own residual.

The checks are the table :data:`CHECKS` of :class:`~qtoolkit.checks.equation_spec.EquationSpec`,
in the order of the paper. Each entry lives with its concept: the first reduction
(:mod:`~qtoolkit.checks.first_reduction_checks`), the second subsidiary system, Φ_z and ζ
(:mod:`~qtoolkit.checks.second_diffeomorphism_checks`), the reduced system and y1, y2
(:mod:`~qtoolkit.checks.second_reduction_checks`), the backward sweep
(:mod:`~qtoolkit.checks.backward_sweep_checks`), and, as one more entry against the derived
model, Section II's open-loop equilibria (:mod:`~qtoolkit.checks.equilibria`). A self-consistency
suite (:mod:`qtoolkit.checks.self_consistency`) verifies the recomputed sweep itself;
``qtoolkit equations`` exits 1 when it fails.
"""

from __future__ import annotations

import textwrap

import numpy as np

from qtoolkit.checks import (
    backward_sweep_checks,
    equilibria,
    first_reduction_checks,
    second_diffeomorphism_checks,
    second_reduction_checks,
)
from qtoolkit.checks.comparison import ATOL, RTOL
from qtoolkit.checks.context import CheckContext, check_context_inputs
from qtoolkit.checks.display import display_string
from qtoolkit.checks.equation_results import EquationCheck, EquationReport
from qtoolkit.checks.equation_spec import EquationSpec, evaluate_spec
from qtoolkit.checks.self_consistency import self_consistency
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model.cache import persistent, variant_of

__all__ = ["CHECKS", "CHECK_IDS", "evaluate_check", "format_table", "run_equation_checks"]

#: The checks in the order of the paper.
CHECKS: tuple[EquationSpec, ...] = (
    first_reduction_checks.EQ4,
    first_reduction_checks.EQ6,
    first_reduction_checks.EQ6_AFFINE_IN_Z4,
    first_reduction_checks.EQ7,
    first_reduction_checks.EQ8,
    second_diffeomorphism_checks.SUBSIDIARY_SECOND,
    second_diffeomorphism_checks.PHI_Z,
    second_diffeomorphism_checks.ZETA,
    second_diffeomorphism_checks.ZETA_SINGULARITY,
    second_reduction_checks.EQ9,
    second_reduction_checks.EQ10,
    second_reduction_checks.EQ9_10_NOT_AFFINE_IN_Y3,
    second_reduction_checks.EQ11,
    second_reduction_checks.Y1,
    second_reduction_checks.Y2,
    equilibria.EQUILIBRIA,
    backward_sweep_checks.E1_RATE,
    backward_sweep_checks.Y3D,
)
CHECK_IDS = tuple(spec.id for spec in CHECKS)
_BY_ID = {spec.id: spec for spec in CHECKS}


def evaluate_check(identifier: str, context: CheckContext, **transcriptions: object) -> EquationCheck:
    """The check ``identifier`` of :data:`CHECK_IDS`, optionally with some transcriptions replaced.

    ``transcriptions`` replace the printed forms the check reads (keywords of its
    :attr:`~qtoolkit.checks.equation_spec.EquationSpec.transcriptions`), for example the toolkit's
    own derived form in place of the printed one.
    """
    return evaluate_spec(_BY_ID[identifier], context, **transcriptions)


def run_equation_checks(
    *, samples: int = 200, seed: int = 0, params: AcrobotParams | None = None
) -> EquationReport:
    """Check every printed equation of Section III and the toolkit's own sweep.

    Parameters
    ----------
    samples : int
        Random states per numeric comparison (≥ 1).
    seed : int
        Seed of the random states (≥ 0).
    params : AcrobotParams, optional
        Undamped parameters; default the paper's Table I (:meth:`AcrobotParams.table1`).

    Returns
    -------
    EquationReport
        ``.checks`` (one :class:`EquationCheck` per id of :data:`CHECK_IDS`),
        ``.self_consistency`` and ``.to_json()``.

    Raises
    ------
    InputError
        for ``samples < 1``, a negative seed, or damped parameters.
    """
    params = AcrobotParams.table1() if params is None else params
    check_context_inputs(params, samples, seed)
    # Cached on disk like the derivations (seconds of sympy and code generation that depend on the
    # code, the inputs and the numerical libraries alone; measured 3.5 s for 200 samples).
    variant = variant_of(samples, seed, sorted(params.as_dict().items()), np.__version__)

    def report() -> EquationReport:
        context = CheckContext(params, samples=samples, seed=seed)
        checks = tuple(evaluate_spec(spec, context) for spec in CHECKS)
        return EquationReport(checks, self_consistency(context, checks), params=params, samples=samples, seed=seed)

    return persistent("equation_checks", variant=variant)(report)()


def format_table(report: EquationReport, *, width: int = 110) -> str:
    """A readable plain-text table of the report: one block per check, then the self-consistency."""

    def wrapped(label: str, text: str) -> list[str]:
        return textwrap.wrap(text, width=width, initial_indent=f"    {label}", subsequent_indent=" " * 6)

    constants = report.params.lumped_constants()
    lines = [
        "Section III of \"Quotient method for controlling the acrobot\", checked equation by equation",
        f"{report.samples} seeded random states (seed {report.seed}); parameters: "
        + ", ".join(f"{name}={value:g}" for name, value in report.params.as_dict().items())
        + "; c1..c5 = " + ", ".join(f"{value:.6g}" for value in constants),
        f"verdict: holds iff |printed − truth| ≤ {ATOL:g} + {RTOL:g}·|truth| at every sample "
        "(truth: the physical model)",
        "the verdict column is the claim's, one per check as in the report and the JSON (claim_verdict): 'holds "
        "with qualification' where the main premise holds and another reading fails",
        "",
        f"{'id':<24} {'verdict':<24} {'max residual':>12}  {'symbolic':<14} title",
        "-" * min(width, 100),
    ]
    for check in report.checks:
        lines.append(
            f"{check.id:<24} {check.claim_verdict:<24} {check.max_residual:>12.3e}  "
            f"{check.symbolic:<14} {check.title}"
        )
        lines += wrapped("premise: ", check.premise)
        lines += wrapped("note: ", check.note)
        for reading in check.readings:
            shown = reading.note and not reading.note.startswith("agrees")
            text = reading.premise + (f" — {reading.note}" if shown else "")
            lines += wrapped(f"reading: {reading.verdict} ({reading.max_residual:.3e}) ", text)
        if check.corrected is not None:
            residual = (
                "" if check.corrected_residual is None else f" [residual {check.corrected_residual:.3e}]"
            )
            lines += wrapped("corrected: ", display_string(check.corrected) + residual)
    passed = sum(check.passed for check in report.self_consistency)
    lines += ["", f"self-consistency of the recomputed sweep: {passed}/{len(report.self_consistency)} passed"]
    for check in report.self_consistency:
        if not check.passed:
            lines.append(f"    FAILED {check.name}: {check.description} (residual {check.max_residual:.3e})")
    counts = {verdict: sum(check.claim_verdict == verdict for check in report.checks)
              for verdict in ("holds", "holds with qualification", "fails")}
    lines.append(f"printed equations and claims: {counts['holds']} hold, {counts['holds with qualification']} hold "
                 f"with qualification, {counts['fails']} fail")
    return "\n".join(lines)

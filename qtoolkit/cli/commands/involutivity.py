"""``qtoolkit involutivity``: Δ0 … Δ3 of a system by the exact symbolic and the numeric Lie engines."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from qtoolkit.cli.commands._arguments import non_negative_int, positive_int

if TYPE_CHECKING:
    from qtoolkit.lie.involutivity import InvolutivityStudy

__all__ = ["HELP", "MAX_SAMPLES", "NAME", "ORDER", "SECONDS_PER_SAMPLE", "SYSTEM_CHOICES", "add_arguments",
           "render_text", "run"]

NAME = "involutivity"
HELP = (
    "Lie-bracket distributions span{g, [f, g], ...}: rank, involutivity and feedback "
    "linearizability of the acrobot, pendubot, cart-pole or a URDF"
)
ORDER = 40

SYSTEM_CHOICES = ("acrobot", "pendubot", "cartpole")
#: Largest ``--samples`` [states]: the symbolic engine evaluates every bracket at each state (13 ms
#: a state), the numeric one keeps Taylor jets of each (0.65 ms and 55 kB a state), so 2 000 states
#: take about 30 s with both engines on this project's 2-core machine (20 000 ran past 200 s and
#: needed 1.2 GB); the rank decisions have long settled (the default is 20).
MAX_SAMPLES = 2_000
#: Wall time per state [s] of both engines together, to say in the refusal what a count would cost.
SECONDS_PER_SAMPLE = 1.4e-2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--system", choices=SYSTEM_CHOICES,
                        help="a named system: its symbolic model and its bundled URDF (default: acrobot)")
    source.add_argument("--urdf", metavar="PATH",
                        help="a two-DOF serial-chain URDF with one <transmission> (numeric method only)")
    parser.add_argument("--method", choices=("symbolic", "numeric", "both"),
                        help="engine(s) to run (default: both for --system, numeric for --urdf)")
    parser.add_argument("--samples", type=positive_int, default=20,
                        help=f"seeded sample states (default 20, at most {MAX_SAMPLES})")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="random seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")


def run(args: argparse.Namespace) -> int:
    import json

    from qtoolkit.core.sampling import check_sample_request

    check_sample_request(args.samples, args.seed, limit=MAX_SAMPLES, seconds_per_sample=SECONDS_PER_SAMPLE)
    from qtoolkit.lie.involutivity import run_study

    methods = None
    if args.method == "both":
        methods = ("symbolic", "numeric")
    elif args.method is not None:
        methods = (args.method,)
    system = args.system if args.system is not None or args.urdf is not None else "acrobot"
    from qtoolkit.cli.commands._progress import stage_printer

    study = run_study(system, urdf=args.urdf, methods=methods, samples=args.samples, seed=args.seed,
                      progress=stage_printer(args.samples * SECONDS_PER_SAMPLE))
    if args.json:
        print(json.dumps(study.to_json_dict(), indent=2, allow_nan=False))
    else:
        print(render_text(study))
    return 0 if study.self_consistent else 1


def _format(value: float | None) -> str:
    return "—" if value is None else f"{value:.2e}"


def _yes_no(value: bool | None) -> str:
    return "—" if value is None else ("yes" if value else "no")


def render_text(study: InvolutivityStudy) -> str:
    """The readable report of ``qtoolkit involutivity``: the table of Δ0 … Δ3 by method, the
    brackets' membership, the verdicts and the paper's claims."""
    from qtoolkit.lie.involutivity import DISTRIBUTION_DEPTH

    lines = [f"System: {study.system} — {study.title}"]
    if study.urdf:
        lines.append(f"URDF: {study.urdf}")
    if study.numeric_model:
        model = study.numeric_model
        lines.append(
            f"Numeric model: Pinocchio, joints {', '.join(model['joints'])} "
            f"({', '.join(model['joint_kinds'])}), actuated {model['actuated_joint']}, damping "
            f"{model['damping']}; interpolant residual {model['interpolation_residual']:.1e}, "
            f"first-order consistency {model['first_order_consistency']:.1e}"
        )
    lines.append(
        f"{study.samples} seeded states (seed {study.seed}; angles uniform in [−π, π], positions in "
        f"[−1, 1] m, rates normal σ = 1). Rank: σ ≤ {study.rank_tolerance:.0e} σ₁ counts as zero."
    )
    header = (
        f"{'':7} {'method':9} {'rank':>4} {'invol.':>6} {'exact':>5}  {'σ_min':>9}  "
        f"{'generators: kept / dropped':>27}  {'with brackets: kept / dropped':>30}"
    )
    lines += [
        "Relative singular values (σ/σ₁): smallest retained / largest discarded, minimum / maximum over the samples.",
        "", header, "-" * len(header),
    ]
    for result in study.distributions:
        retained, discarded = result.assessment.generator_gap
        augmented_retained, augmented_discarded = result.assessment.augmented_gap
        lines.append(
            f"{result.name:7} {result.method:9} {result.rank:>4} {_yes_no(result.involutive):>6} "
            f"{_yes_no(result.exact):>5}  {result.assessment.min_singular_value:9.2e}  "
            f"{_format(retained):>13} / {_format(discarded):<11}  "
            f"{_format(augmented_retained):>14} / {_format(augmented_discarded):<13}"
        )
    lines.append("")
    names = {result.name: result for result in study.distributions}
    for name, result in names.items():
        brackets = ""
        if result.bracket_in_span:
            brackets = "; " + ", ".join(
                f"{label} {'∈' if inside else '∉'} {name}" for label, inside in result.bracket_in_span.items()
            )
        lines.append(f"{name} = span{{{', '.join(result.generators)}}}{brackets}")
    lines.append(
        f"(Delta{DISTRIBUTION_DEPTH}: rank only; 'involutive' is yes when the rank is 4, the whole tangent space.)"
    )
    lines.append("")
    for method, verdict in study.feedback_linearizable_by_method.items():
        lines.append(f"Feedback linearizable ({method}; rank Δ3 = 4 and Δ2 involutive): {_yes_no(verdict)}")
    if study.agreement is not None:
        agreement = study.agreement
        lines.append(
            f"Engines agree: {_yes_no(agreement.agree)} (largest relative difference "
            f"{agreement.max_relative_difference:.1e}, tolerance {agreement.tolerance:.0e})"
        )
    if study.general_parameters:
        lines += ["", "Exact, with the parameters as symbols (involutive: an identity, so for every "
                  "parameter value; not involutive: for generic values):"]
        for result in study.general_parameters:
            lines.append(
                f"  {result.name}: rank {result.rank}, involutive {_yes_no(result.involutive)} "
                f"(parameters {', '.join(result.parameters)})"
            )
            lines.extend(f"    {span}" for span in result.span)
    if study.claims:
        lines += ["", "The paper's claims:"]
        for verdict in study.claims:
            claim = verdict.claim
            found = ", ".join(f"{method}: {_yes_no(value)}" for method, value in verdict.found.items())
            subject = "feedback linearizable"
            if claim.property == "involutive":
                subject = f"Δ{claim.distribution} involutive"
            expected = _yes_no(claim.expected)
            lines.append(f"  [{verdict.verdict}] {claim.where}: {subject} = {expected} (found {found})")
            lines.append(f"      “{claim.quote}”")
            if claim.premise:
                lines.append(f"      premise: {claim.premise}")
    if study.problems:
        lines += ["", "SELF-CONSISTENCY PROBLEMS:"]
        lines.extend(f"  {problem}" for problem in study.problems)
    return "\n".join(lines)

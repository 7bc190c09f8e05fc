"""Closed-loop eigenvalues at the upright for the paper's gains, three ways, and the paper's claim.

    python analysis/eigenvalues.py                       # Table I, k = (10, 1, 1, 1)
    python analysis/eigenvalues.py --params drake --json
    python analysis/eigenvalues.py --gains 9,1,1,1

Prints the characteristic polynomial (symbolic in k and c), each method's eigenvalues with their
error and sensitivity, the gains that place all four at −1, and the verdict on Section IV's
claim "k = (10, 1, 1, 1) puts all four eigenvalues at −1".
"""

from __future__ import annotations

import argparse
import json

from qtoolkit.checks.eigenvalues import compare_eigenvalues, paper_eigenvalue_claim
from qtoolkit.checks.linearization import place_gains, symbolic_linearization
from qtoolkit.paper.section4 import CLAIMED_EIGENVALUES, GAINS_AS_PRINTED
from qtoolkit.robots.registry import named_plant


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", choices=("table1", "drake", "drake_undamped"), default="table1")
    parser.add_argument("--gains", type=lambda text: [float(v) for v in text.split(",")], default=list(GAINS_AS_PRINTED))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()

    params = named_plant(args.params).params
    comparison = compare_eigenvalues(params, args.gains)
    placed = place_gains(CLAIMED_EIGENVALUES, params)
    verdict = paper_eigenvalue_claim(params)
    if args.json:
        print(json.dumps({
            "params": args.params,
            "gains": list(comparison.gains),
            "eigenvalues": {name: method.pairs() for name, method in comparison.methods.items()},
            "exact": [{"exact": e.exact, "multiplicity": e.algebraic_multiplicity, "geometric": e.geometric_multiplicity}
                      for e in comparison.exact],
            "methods_agree": comparison.agree,
            "closed_form": comparison.closed_form,
            "gains_all_at_minus_one": list(placed),
            "claim_holds": verdict.holds,
            "claim_explanation": verdict.explanation,
            "hypotheses": verdict.hypotheses,
        }, indent=2))
        return 0
    print(f"characteristic polynomial (undamped): {symbolic_linearization().characteristic_polynomial}")
    print("\n".join(comparison.summary_lines()))
    print(f"gains for all four eigenvalues at -1: k = ({', '.join(f'{k:.12g}' for k in placed)})")
    print(f"paper's claim holds: {'yes' if verdict.holds else 'no'} — {verdict.explanation}")
    for text in verdict.hypotheses.values():
        print(f"  {text}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

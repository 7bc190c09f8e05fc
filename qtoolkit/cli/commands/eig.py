"""``qtoolkit eig``: closed-loop eigenvalues at the upright by three methods, and gain placement.

The methods are those of :mod:`qtoolkit.checks.eigenvalues`; each eigenvalue is printed with its
error against the exact one and the sensitivity that its multiplicity implies.
"""

from __future__ import annotations

import argparse

from qtoolkit.cli.commands._arguments import float_list

NAME = "eig"
HELP = "closed-loop eigenvalues at the upright (exact, Drake Linearize, finite differences); --place designs gains"
ORDER = 51

__all__ = ["HELP", "NAME", "ORDER", "PARAMS", "add_arguments", "run"]

PARAMS = ("table1", "drake", "drake_undamped")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``qtoolkit eig``."""
    choice = parser.add_mutually_exclusive_group()
    from qtoolkit.control.registry import MAX_GAIN

    choice.add_argument("--gains", type=float_list(4, name="--gains"), default=None, metavar="K1,K2,K3,K4",
                        help=f"gains to analyse, each positive and at most {MAX_GAIN:g} (default the paper's 10,1,1,1)")
    choice.add_argument("--place", type=float_list(4, name="--place"), default=None, metavar="E1,E2,E3,E4",
                        help="design gains for these closed-loop eigenvalues (E_i is set by k_i), then analyse them; "
                        f"the gains must come out at most {MAX_GAIN:g}")
    parser.add_argument("--params", choices=PARAMS, default="table1",
                        help="plant and design parameters: Table I (default), Drake's defaults (damping 0.1), "
                        "or Drake's without damping")
    parser.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    """Print the three methods' eigenvalues (and the placed gains)."""
    import json

    from qtoolkit.checks.eigenvalues import compare_eigenvalues
    from qtoolkit.checks.linearization import place_gains, symbolic_linearization
    from qtoolkit.control.registry import check_gain_limit
    from qtoolkit.core.errors import InputError
    from qtoolkit.paper.section4 import GAINS_AS_PRINTED
    from qtoolkit.robots.registry import named_plant

    params = named_plant(args.params).params
    placed = None if args.place is None else place_gains(args.place, params)
    if placed is not None:
        try:
            check_gain_limit(placed)
        except InputError as error:
            raise InputError(f"--place {','.join(f'{value:g}' for value in args.place)}: {error}") from None
    gains = placed or check_gain_limit(GAINS_AS_PRINTED if args.gains is None else args.gains)
    comparison = compare_eigenvalues(params, gains)
    linearization = symbolic_linearization()
    result = {
        "params": args.params,
        "gains_analysed": list(comparison.gains),
        "eigenvalues": {name: method.pairs() for name, method in comparison.methods.items()},
        "exact": [
            {"value": [item.value.real, item.value.imag], "exact": item.exact,
             "algebraic_multiplicity": item.algebraic_multiplicity,
             "geometric_multiplicity": item.geometric_multiplicity}
            for item in comparison.exact
        ],
        "accuracy": {
            name: {"jacobian_error": method.jacobian_error, "error": method.error.tolist(),
                   "sensitivity": method.uncertainty.tolist(), "note": method.note}
            for name, method in comparison.methods.items()
        },
        "cluster_means": comparison.cluster_means,
        "methods_agree": comparison.agree,
        "closed_form": comparison.closed_form,
        "characteristic_polynomial": str(linearization.characteristic_polynomial),
        "closed_form_premise": "undamped plant (b1 = b2 = 0), the paper's; the law ignores damping",
    }
    if placed is not None:
        result["gains"] = list(placed)
        result["requested"] = list(args.place)
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
        return 0
    if placed is not None:
        print(f"placed: eigenvalues {tuple(args.place)} → gains k = ({', '.join(f'{k:.12g}' for k in placed)})")
    print(f"parameters: {args.params}")
    print(f"characteristic polynomial (undamped): {linearization.characteristic_polynomial}")
    print("\n".join(comparison.summary_lines()))
    return 0

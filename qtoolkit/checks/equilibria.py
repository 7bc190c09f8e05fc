r"""Section II's open-loop equilibria found, classified, and checked against the four printed ones.

:func:`find_equilibria` solves φ(q) = 0 symbolically, cross-checks completeness numerically on the
torus, and classifies each point with :func:`qtoolkit.model.stability.classify_stability`;
:data:`EQUILIBRIA` is the check of the printed list (one entry of the table of
:mod:`qtoolkit.checks.equations`).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import sympy as sp
from scipy.optimize import root

from qtoolkit.checks.comparison import ATOL, SymbolicStatus
from qtoolkit.checks.context import X, CheckContext
from qtoolkit.checks.equation_spec import Corrected, EquationSpec, Outcome
from qtoolkit.core import notation
from qtoolkit.core.conventions import wrap_angle
from qtoolkit.core.notation import x1, x2
from qtoolkit.core.params import AcrobotParams
from qtoolkit.model import derivation
from qtoolkit.model.codegen import compile_matrix
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.model.stability import EXACT_JACOBIAN_TOLERANCE, STABLE_CLASSES, classify_stability
from qtoolkit.paper import section2

__all__ = [
    "EQUILIBRIA", "PRINTED_MATCH_TOLERANCE", "ROOT_GRID_SIZE", "ROOT_MATCH_TOLERANCE",
    "ROOT_RESIDUAL_TOLERANCE", "ROOT_TOLERANCE", "find_equilibria"
]

#: Starts of the numerical root search: an n × n grid on the torus, offset from the equilibria.
ROOT_GRID_SIZE = 8
#: ``scipy.optimize.root`` tolerance on q [rad]: near machine precision, so that one equilibrium
#: found from two starts gives the same point.
ROOT_TOLERANCE = 1e-14
#: A numerical root is accepted when |φ(q)| is below this [N·m]; far above the rounding of φ
#: (~1e-15 · m g l) and far below the size of φ away from a root.
ROOT_RESIDUAL_TOLERANCE = 1e-9
#: Two numerical roots (or a numerical and a symbolic one) are the same point of the torus when
#: their angles agree to this modulo 2π [rad]: well above the solver's scatter, far below the
#: distance π between equilibria.
ROOT_MATCH_TOLERANCE = 1e-6
#: A printed equilibrium is a found one when its state agrees to this (angles modulo 2π) [rad,
#: rad/s]: the printed points are multiples of π, the found ones exact up to rounding.
PRINTED_MATCH_TOLERANCE = 1e-9


@lru_cache(maxsize=None)
def _equilibrium_functions():
    physical = derivation.derive_physical()
    jacobian = physical.f.jacobian(sp.Matrix(X))
    hessian = sp.hessian(physical.potential_energy, (x1, x2))
    arguments = (*X, *derivation.PHYSICAL_PARAMETERS)
    return compile_matrix(jacobian, arguments), compile_matrix(hessian, arguments)


def _wrap(angle: float) -> float:
    return float(wrap_angle(angle))


def _same_point(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return all(abs(_wrap(first - second)) < ROOT_MATCH_TOLERANCE for first, second in zip(a, b))


def _numerical_roots(model: AcrobotModel) -> list[tuple[float, float]]:
    """The distinct roots of φ(q) found from a grid of starts on the torus."""
    points: list[tuple[float, float]] = []
    grid = np.linspace(-np.pi, np.pi, ROOT_GRID_SIZE, endpoint=False) + np.pi / ROOT_GRID_SIZE
    for start1 in grid:
        for start2 in grid:
            result = root(lambda q: model.gravity(q), x0=[start1, start2], tol=ROOT_TOLERANCE)
            point = (_wrap(result.x[0]), _wrap(result.x[1]))
            if result.success and np.max(np.abs(model.gravity(result.x))) < ROOT_RESIDUAL_TOLERANCE:
                if not any(_same_point(point, known) for known in points):
                    points.append(point)
    return points


@lru_cache(maxsize=8)
def find_equilibria(params: AcrobotParams) -> tuple[dict, ...]:
    """The open-loop equilibria (u = 0) on the torus, from the derived model, classified.

    Symbolic: sympy solves φ(q) = 0 for the lumped model (c4, c5, g > 0); the solutions are
    wrapped to (−π, π]. Completeness is cross-checked numerically: ``scipy.optimize.root`` on the
    physical φ from a :data:`ROOT_GRID_SIZE` × :data:`ROOT_GRID_SIZE` grid of starts finds no other
    root on the torus. Each equilibrium is classified by
    :func:`~qtoolkit.model.stability.classify_stability` from the eigenvalues of the exact Jacobian
    ∂f/∂x and, when they are marginal, the Hessian of V (Lagrange–Dirichlet).
    """
    lumped = derivation.derive_lumped()
    solutions = sp.solve(list(lumped.gravity), [x1, x2], dict=True)
    symbolic_points = sorted({(_wrap(float(s[x1])), _wrap(float(s[x2]))) for s in solutions})
    model = AcrobotModel(params)
    numeric_points = _numerical_roots(model)
    jacobian_function, hessian_function = _equilibrium_functions()
    values = tuple(getattr(params, str(symbol)) for symbol in derivation.PHYSICAL_PARAMETERS)
    equilibria = []
    for angle1, angle2 in symbolic_points:
        state = (angle1, angle2, 0.0, 0.0)
        eigenvalues = np.linalg.eigvals(jacobian_function(*state, *values))
        hessian_eigenvalues = np.linalg.eigvalsh(hessian_function(*state, *values))
        classification = classify_stability(
            eigenvalues, tolerance=EXACT_JACOBIAN_TOLERANCE, potential_hessian_eigenvalues=hessian_eigenvalues
        )
        equilibria.append({
            "state": state, "classification": classification,
            "eigenvalues": [complex(value) for value in eigenvalues],
            "potential_hessian_eigenvalues": hessian_eigenvalues.tolist(),
            "residual": float(np.max(np.abs(model.xdot(np.array(state), 0.0)))),
            "found_numerically": any(_same_point((angle1, angle2), point) for point in numeric_points),
        })
    missed = [point for point in numeric_points if not any(_same_point(point, known) for known in symbolic_points)]
    for angle1, angle2 in missed:
        state = (angle1, angle2, 0.0, 0.0)
        equilibria.append({
            "state": state, "classification": "undetermined",
            "eigenvalues": [], "potential_hessian_eigenvalues": [],
            "residual": float(np.max(np.abs(model.xdot(np.array(state), 0.0)))),
            "found_numerically": True, "missed_by_sympy": True,
        })
    return tuple(equilibria)


def _matching(state, candidates):
    """The first candidate at the same point of the torus (angles modulo 2π)."""
    for candidate in candidates:
        if all(abs(_wrap(a - b)) < PRINTED_MATCH_TOLERANCE for a, b in zip(state[:2], candidate[:2])) and all(
            abs(a - b) < PRINTED_MATCH_TOLERANCE for a, b in zip(state[2:], candidate[2:])
        ):
            return candidate
    return None


def equilibria_truth(context: CheckContext, *, printed: dict) -> Outcome:
    """The four open-loop equilibria and their stability, against the derived model."""
    found = find_equilibria(context.params)
    residual = max(
        float(np.max(np.abs(context.model.xdot(np.array(state, dtype=float), 0.0)))) for state in printed
    )
    found_states = [entry["state"] for entry in found]
    mismatches = []
    for state, label in printed.items():
        match = _matching(state, found_states)
        if match is None:
            mismatches.append(f"{state} is not an equilibrium")
            continue
        entry = found[found_states.index(match)]
        stable = entry["classification"] in STABLE_CLASSES
        if (label == "stable") != stable or entry["classification"] == "undetermined":
            mismatches.append(f"{state}: printed {label}, computed {entry['classification']}")
    for entry in found:
        if _matching(entry["state"], list(printed)) is None:
            mismatches.append(f"{entry['state']} is an equilibrium the paper does not list")
    holds = not mismatches and residual <= ATOL
    # Exactly: the lumped f at the printed states (angles as multiples of π) with u = 0.
    lumped_f = derivation.derive_lumped().f.subs({notation.b1: 0, notation.b2: 0})
    exact = [
        lumped_f.subs(dict(zip(X, (sp.nsimplify(value, [sp.pi]) for value in state))), simultaneous=True)
        for state in printed
    ]
    symbolic: SymbolicStatus = "zero" if all(entry == 0 for point in exact for entry in point) else "nonzero"
    table = [
        {
            "state": list(entry["state"]),
            "computed": entry["classification"],
            "printed": printed.get(_matching(entry["state"], list(printed)), "not listed"),
            "eigenvalues": [[value.real, value.imag] for value in entry["eigenvalues"]],
            "potential_hessian_eigenvalues": entry["potential_hessian_eigenvalues"],
            "found_numerically": entry["found_numerically"],
        }
        for entry in found
    ]
    corrected = None
    if not holds:
        found_list = sp.Tuple(*(
            sp.Tuple(*entry["state"], sp.Symbol(entry["classification"].replace(" ", "_"))) for entry in found
        ))
        corrected = Corrected(found_list, max((entry["residual"] for entry in found), default=None))
    summary = "; ".join(
        f"{tuple(round(value, 6) for value in entry['state'])}: {entry['classification']}" for entry in found
    )
    return Outcome(
        holds=holds, max_residual=residual, symbolic=symbolic, corrected=corrected,
        note=summary if holds else "; ".join(mismatches),
        details={"equilibria": table, "mismatches": mismatches},
    )


def _printed_equilibria(*, printed: dict) -> sp.Tuple:
    return sp.Tuple(*(sp.Tuple(*state, sp.Symbol(label)) for state, label in printed.items()))


def _printed_equilibria_latex(*, printed: dict) -> str:
    return r",\ ".join(
        rf"({', '.join(sp.latex(sp.nsimplify(v, [sp.pi])) for v in state)})\ \text{{{label}}}"
        for state, label in printed.items()
    )


EQUILIBRIA = EquationSpec(
    id="equilibria", title="the four open-loop equilibria and their stability",
    source="Section II, after the constants c1–c5",
    transcriptions={"printed": section2.EQUILIBRIA_AS_PRINTED}, truth=equilibria_truth,
    shown=_printed_equilibria, latex=_printed_equilibria_latex,
    measure=(
        "max |ẋ| (u = 0) at the printed equilibria; holds when ≈ 0 and the set and the classification "
        "agree"
    ),
    premise=(
        "undamped physical model; stability by the exact linearisation, marginal cases by the "
        "potential's Hessian"
    ),
    corrected_premise="the derived model (residual: max |ẋ| at the found equilibria)",
)

"""The backward sweep (Section III-B), derived from the recomputed feedback form, and the law u(x).

The feedback form is the toolkit's (:func:`qtoolkit.method.sweep.forward_sweep`), in
w = (y1, y2, y3, z4)::

    ẏ1 = F1(y2, y3)          ẏ3 = A3(y2, y3) + B3(y3) z4
    ẏ2 = F2(y1, y3)          ż4 = f_z4(w) + g_z4(w) u

and the design follows the paper's steps, each computed here:

1. y2d = −k1 y1, e1 = y2 − y2d;
2. y3d(y1, y2): the equation ė1 = −k2 e1 with y3 = y3d, *linearised at the origin* and solved
   for y3d (the paper's step; it is not exact away from the origin);
3. e2 = y3 − y3d and z4d from Corollary 1, eq. (15), so that ė2 = −k3 e2 when e3 = 0;
4. e3 = z4 − z4d and u from eq. (15), so that ė3 = −k4 e3 exactly.

Every time derivative is symbolic (chain rule on the feedback form, ζ' = its integrand); the
result is compiled once. Gains k1…k4 and the design constants c1…c5, g are arguments of the
compiled law, not baked in.

Angle treatments (explicit, never inferred): ``unwrapped`` evaluates the law on the real line
with the continuous branch of ζ; ``wrapped`` wraps x1, x2 to (−π, π] first and uses the
principal-branch closed form of ζ, as an implementation from the paper's formulas would.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.conventions import wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.notation import (
    GAINS, STATE, Zeta, c1, c2, c3, c4, c5, g, k1, k2, k3, k4, y1, y2, y3, z1, z2, z3, z4,
)
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.sweep import forward_sweep
from qtoolkit.method.zeta import zeta_expression
from qtoolkit.model.cache import persistent
from qtoolkit.model.codegen import compile_expressions, compile_plain

__all__ = [
    "ANGLE_TREATMENTS", "LAW_PARAMETERS", "W", "ZETA_BRANCH", "AngleTreatment", "BackwardSweep",
    "QuotientLaw", "backward_sweep", "check_gains", "law_expression", "law_singularities", "raw_law"
]

AngleTreatment = Literal["unwrapped", "wrapped"]
ANGLE_TREATMENTS: tuple[AngleTreatment, ...] = ("unwrapped", "wrapped")
#: ζ branch used by each angle treatment.
ZETA_BRANCH = {"unwrapped": "continuous", "wrapped": "principal"}

#: The feedback-form coordinates w = (y1, y2, y3, z4).
W = (y1, y2, y3, z4)
#: The arguments of the compiled law after the state: the gains, then the design constants.
LAW_PARAMETERS = (*GAINS, c1, c2, c3, c4, c5, g)


@dataclass(frozen=True)
class BackwardSweep:
    """The symbolic design, in w = (y1, y2, y3, z4) unless noted.

    ``feedback_form`` is ẇ as (drift, input) column matrices; ``y2d``, ``y3d``, ``z4d`` are the
    desired representatives, ``errors`` (e1, e2, e3); ``law`` is u(w); ``law_in_x`` is u(x)
    with ζ left as the function :class:`qtoolkit.core.notation.Zeta`; ``singular_factors`` the
    expressions whose zeros make the law undefined (its denominators).
    """

    feedback_drift: sp.Matrix
    feedback_input: sp.Matrix
    y2d: sp.Expr
    y3d: sp.Expr
    z4d: sp.Expr
    errors: tuple[sp.Expr, sp.Expr, sp.Expr]
    e1_rate_equation: sp.Expr
    law: sp.Expr
    law_in_x: sp.Expr
    w_in_x: sp.Matrix
    singular_factors: tuple[sp.Expr, ...]


def _corollary1(
    xi_desired: sp.Expr, xi: sp.Symbol, upper_states: tuple[sp.Symbol, ...], upper_rates: tuple[sp.Expr, ...],
    xi_drift: sp.Expr, xi_input: sp.Expr, gain: sp.Symbol,
) -> sp.Expr:
    """Eq. (15): u = (∂ξd/∂x · f_x − f_ξ + k (ξd − ξ)) / g."""
    directional = sum(sp.diff(xi_desired, state) * rate for state, rate in zip(upper_states, upper_rates))
    return (directional - xi_drift + gain * (xi_desired - xi)) / xi_input


@lru_cache(maxsize=None)
@persistent("backward_sweep")
def backward_sweep() -> BackwardSweep:
    """Derive y3d, z4d and u from the toolkit's feedback form (cached on disk)."""
    sweep = forward_sweep()
    first, second = sweep.first, sweep.second
    rate_y1, rate_y2 = second.reduced
    rate_y3_drift, rate_y3_input = second.y3_drift, second.y3_input
    z_of_w = {z1: second.inverse[z1], z2: second.inverse[z2], z3: second.inverse[z3]}
    rate_z4_drift = first.z4_drift.subs(z_of_w, simultaneous=True)
    rate_z4_input = first.z4_input.subs(z_of_w, simultaneous=True)

    # Step 1 and 2: y2d = −k1 y1; solve the linearisation of ė1 + k2 e1 = 0 for y3.
    y2d = -k1 * y1
    e1 = y2 - y2d
    e1_rate = rate_y2 + k1 * rate_y1  # ė1 = ẏ2 + k1 ẏ1
    residual = e1_rate + k2 * e1
    origin = {y1: 0, y2: 0, y3: 0}
    linear = sum(sp.diff(residual, state).subs(origin) * state for state in (y1, y2, y3))
    linear = sp.simplify(linear)
    (y3d,) = sp.solve(sp.Eq(linear, 0), y3)
    y3d = sp.simplify(y3d)

    # Step 3: e2 = y3 − y3d, z4d by (15) with x = (y1, y2), ξ = y3.
    z4d = _corollary1(y3d, y3, (y1, y2), (rate_y1, rate_y2), rate_y3_drift, rate_y3_input, k3)
    e2 = y3 - y3d

    # Step 4: e3 = z4 − z4d, u by (15) with x = (y1, y2, y3), ξ = z4.
    rate_y3 = rate_y3_drift + rate_y3_input * z4
    law = _corollary1(z4d, z4, (y1, y2, y3), (rate_y1, rate_y2, rate_y3), rate_z4_drift, rate_z4_input, k4)
    e3 = z4 - z4d

    w_in_x = sweep.w_in_x
    law_in_x = law.subs(dict(zip(W, w_in_x)), simultaneous=True)
    singular = (sp.factor(rate_y3_input), sp.factor(rate_z4_input), sp.factor(sp.denom(sp.together(y3d))))
    return BackwardSweep(
        feedback_drift=sp.Matrix([rate_y1, rate_y2, rate_y3_drift, rate_z4_drift]),
        feedback_input=sp.Matrix([0, 0, rate_y3_input, rate_z4_input]),
        y2d=y2d, y3d=y3d, z4d=z4d, errors=(e1, e2, e3), e1_rate_equation=e1_rate,
        law=law, law_in_x=law_in_x, w_in_x=w_in_x, singular_factors=singular,
    )


def _with_zeta_branch(expression: sp.Expr, branch: str) -> sp.Expr:
    """Replace every ζ(·) by its elementary closed form on the named branch."""
    return expression.replace(
        lambda node: isinstance(node, Zeta), lambda node: zeta_expression(*node.args, branch=branch)
    )


@lru_cache(maxsize=None)
def law_expression(angles: AngleTreatment) -> sp.Expr:
    """u(x; k, c, g) with ζ in closed form on the treatment's branch (before any wrapping)."""
    _check_treatment(angles)
    return _with_zeta_branch(backward_sweep().law_in_x, ZETA_BRANCH[angles])


@lru_cache(maxsize=None)
def _compiled_law(angles: AngleTreatment):
    return compile_expressions([law_expression(angles)], (*STATE, *LAW_PARAMETERS))


@lru_cache(maxsize=None)
def raw_law(angles: AngleTreatment):
    """The law as a plain lambdified function ``u(x1, x2, x3, x4, k1..k4, c1..c5, g)``.

    It works on floats, numpy arrays and Drake's ``AutoDiffXd`` (whose math functions numpy
    dispatches to). No wrapping is applied: callers of the ``wrapped`` treatment wrap first.
    """
    return compile_plain((*STATE, *LAW_PARAMETERS), law_expression(angles), backend="numpy", cse=True)


@lru_cache(maxsize=None)
def _compiled_errors(angles: AngleTreatment):
    sweep = backward_sweep()
    w_of_x = dict(zip(W, sweep.w_in_x))
    expressions = [
        _with_zeta_branch(error.subs(w_of_x, simultaneous=True), ZETA_BRANCH[angles]) for error in sweep.errors
    ]
    return compile_expressions(expressions, (*STATE, *LAW_PARAMETERS))


def _check_treatment(angles: str) -> None:
    if angles not in ANGLE_TREATMENTS:
        raise InputError(f"unknown angle treatment {angles!r}; expected one of {', '.join(ANGLE_TREATMENTS)}")


def check_gains(gains: ArrayLike) -> tuple[float, float, float, float]:
    """Validate k1…k4: four finite positive numbers."""
    values = np.asarray(gains, dtype=float)
    if values.shape != (4,):
        raise InputError(f"gains must be four numbers k1,k2,k3,k4, got {values.tolist()}")
    if not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise InputError(f"gains must be positive and finite, got {values.tolist()}")
    return tuple(float(value) for value in values)


def law_singularities(params: AcrobotParams) -> list[str]:
    """Where the law is undefined for the design parameters, as sentences (empty: nowhere).

    The law divides by B3 = −M11/M12 (step 3) and g_z4 = −M12/γ (step 4, the g(x, ξ) of
    eq. (15)), so it is undefined where M12 = c2 + c3 cos x2 = 0, which happens for some x2
    iff c3 ≥ c2; and by the coefficient of y3 in the linearised ė1 equation, a constant.
    """
    constants = params.lumped_constants()
    values = dict(zip((c1, c2, c3, c4, c5, g), (*constants, params.g)))
    problems = []
    if constants.c3 >= constants.c2:
        angle = float(np.arccos(-constants.c2 / constants.c3))
        problems.append(
            f"g(x, ξ) of eq. (15) vanishes where c2 + c3 cos x2 = 0, i.e. at x2 = ±{angle:.6f} rad "
            f"(c2 = {constants.c2:.6g} ≤ c3 = {constants.c3:.6g})"
        )
    denominator = backward_sweep().singular_factors[2].subs(values)
    if sp.simplify(denominator) == 0:
        problems.append("the linearised ė1 equation does not involve y3, so y3d is undefined")
    return problems


class QuotientLaw:
    """The quotient-method control law u(x) for given design parameters, gains and angle treatment.

    Parameters
    ----------
    params : AcrobotParams
        The *design* model (its c1…c5 and g enter the law; damping is not modelled).
    gains : sequence of 4 floats
        k1…k4, positive.
    angles : {"unwrapped", "wrapped"}
        The angle treatment (see the module docstring).

    Raises
    ------
    InputError
        for bad gains, an unknown treatment, or design parameters for which the law is
        undefined somewhere (:func:`law_singularities`).
    """

    def __init__(self, params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment) -> None:
        _check_treatment(angles)
        self.params = params
        self.gains = check_gains(gains)
        self.angles = angles
        problems = law_singularities(params)
        if problems:
            raise InputError("the quotient law is undefined for these parameters: " + "; ".join(problems))
        self.parameter_values = (*self.gains, *params.lumped_constants(), params.g)
        self._law = _compiled_law(angles)
        self._errors = _compiled_errors(angles)

    def __repr__(self) -> str:
        return f"QuotientLaw(gains={self.gains}, angles={self.angles!r})"

    def _prepare(self, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (4,):
            raise ValueError(f"paper states of shape (..., 4) expected, got {x.shape}")
        return wrap_paper_angles(x) if self.angles == "wrapped" else x

    def torque(self, x: ArrayLike) -> NDArray[np.float64]:
        """u(x) [N·m] at paper states x of shape (..., 4); shape (...)."""
        state = self._prepare(x)
        return self._law(*np.moveaxis(state, -1, 0), *self.parameter_values)[..., 0]

    def errors(self, x: ArrayLike) -> NDArray[np.float64]:
        """(e1, e2, e3) at paper states, shape (..., 3) (after wrapping, if wrapped)."""
        state = self._prepare(x)
        return self._errors(*np.moveaxis(state, -1, 0), *self.parameter_values)

"""The quotient-method law as a Drake system that Drake evaluates in C++, and its :class:`ControllerSpec`.

:func:`quotient_law_in_paper_x` is the law u(x) [N·m] of :func:`qtoolkit.method.backward.law_expression`
with the gains and design constants as numbers and, for the ``wrapped`` treatment, x1 and x2
wrapped to (−π, π] by a floor (:func:`wrapped_angle_expression`). :meth:`QuotientControllerSpec.make_system`
converts it to ``pydrake.symbolic`` with x = (θ1 − π, θ2, θ̇1, θ̇2)
(:func:`qtoolkit.core.conventions.drake_theta_to_paper`, written as a Drake expression) and wraps it in
a ``SymbolicVectorSystem`` (:func:`qtoolkit.model.drake_expressions.symbolic_function_system`): no
Python runs per evaluation, and the system converts to ``AutoDiffXd``, so ``Linearize`` of a
closed-loop diagram differentiates straight through the symbolic law (no finite differences; the
wrap's floor has slope 0, so the wrapped angle has slope 1 wherever it is continuous).

Ports: input 0 Drake's θ (4), output 0 the elbow torque u (1) [N·m], direct feedthrough (Drake
names them ``u0`` and ``y0``).
The system also has one constant continuous state (a Drake workaround, see
:func:`~qtoolkit.model.drake_expressions.symbolic_function_system`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core import notation
from qtoolkit.core.conventions import wrap_angle_any_scalar
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import LAW_PARAMETERS, AngleTreatment, QuotientLaw, law_expression
from qtoolkit.model.codegen import compile_plain

__all__ = ["QuotientControllerSpec", "quotient_law_in_paper_x", "wrapped_angle_expression"]


def wrapped_angle_expression(angle: sp.Expr) -> sp.Expr:
    """The angle wrapped to (−π, π] as a sympy expression: angle + 2π ⌊(π − angle) / 2π⌋.

    :func:`qtoolkit.core.conventions.wrap_angle` (π − mod(π − angle, 2π)) with the remainder
    written by a floor, which Drake's symbolic expressions and every code generator have; the two
    round differently by at most a few ulps of 2π.
    """
    return angle + 2 * sp.pi * sp.floor((sp.pi - angle) / (2 * sp.pi))


@lru_cache(maxsize=64)
def quotient_law_in_paper_x(params: AcrobotParams, gains: tuple[float, float, float, float],
                            angles: AngleTreatment) -> sp.Expr:
    """u(x1, x2, x3, x4) [N·m] of the treatment, the gains and Table-I-style design constants
    substituted as floats (:attr:`QuotientLaw.parameter_values`); ``wrapped`` wraps x1, x2 first."""
    law = QuotientLaw(params, gains, angles=angles)
    numbers = {symbol: sp.Float(value, precision=53) for symbol, value in zip(LAW_PARAMETERS, law.parameter_values)}
    expression = law_expression(angles).xreplace(numbers)
    if angles == "wrapped":
        x1, x2 = notation.STATE[:2]
        expression = expression.xreplace({x1: wrapped_angle_expression(x1), x2: wrapped_angle_expression(x2)})
    return expression


@lru_cache(maxsize=64)
def _drake_law(params: AcrobotParams, gains: tuple[float, float, float, float], angles: AngleTreatment):
    """(θ variables, u as a ``pydrake.symbolic.Expression`` of them), converted once per design."""
    from pydrake import symbolic

    from qtoolkit.model.drake_expressions import sympy_to_drake

    theta = [symbolic.Variable(f"theta{index + 1}") for index in range(4)]
    # x = θ − (π, 0, 0, 0): drake_theta_to_paper, as Drake expressions.
    paper_x = [theta[0] - math.pi, *(symbolic.Expression(variable) for variable in theta[1:])]
    torque = sympy_to_drake(quotient_law_in_paper_x(params, gains, angles), dict(zip(notation.STATE, paper_x)))
    return theta, torque


class QuotientControllerSpec:
    """The quotient controller as a :class:`qtoolkit.sim.diagram.ControllerSpec`.

    Parameters
    ----------
    params : AcrobotParams
        The design model (c1…c5, g); the simulated plant may differ (damping, other parameters).
    gains : sequence of 4 floats
        k1…k4, positive.
    angles : {"unwrapped", "wrapped"}
        The angle treatment (see :mod:`qtoolkit.method.backward`).
    """

    name = "quotient"

    def __init__(self, params: AcrobotParams, gains: ArrayLike, *, angles: AngleTreatment) -> None:
        self.law = QuotientLaw(params, gains, angles=angles)
        self.params = params
        self.gains = self.law.gains
        self.angles = angles

    def __repr__(self) -> str:
        return f"QuotientControllerSpec(gains={self.gains}, angles={self.angles!r})"

    @property
    def extras(self) -> dict[str, Any]:
        """What a run records about this controller."""
        return {"angles": self.angles, "gains": list(self.gains)}

    def law_in_paper_x(self) -> sp.Expr:
        """u(x) as a sympy expression with numbers (:func:`quotient_law_in_paper_x`)."""
        return quotient_law_in_paper_x(self.params, tuple(self.gains), self.angles)

    def make_system(self):
        """A new ``SymbolicVectorSystem``: input 0 θ (4), output 0 the elbow torque u (1) [N·m]."""
        from qtoolkit.model.drake_expressions import symbolic_function_system

        theta, torque = _drake_law(self.params, tuple(self.gains), self.angles)
        return symbolic_function_system(theta, [torque])

    def torque_paper(self, x: ArrayLike) -> NDArray[np.float64]:
        """The same law in numpy: u [N·m] at paper states x of shape (..., 4)."""
        return self.law.torque(x)

    def scalar_torque_paper(self, x1: float, x2: float, x3: float, x4: float) -> float:
        """The same law at one paper state, for integrators that call it a million times.

        The expression of :func:`qtoolkit.method.backward.law_expression` compiled for the ``math``
        module: on one state it avoids the broadcasting overhead of :meth:`torque_paper`, which
        makes the independent ``solve_ivp`` integration affordable.
        """
        if self.angles == "wrapped":
            x1, x2 = wrap_angle_any_scalar(x1), wrap_angle_any_scalar(x2)
        return _scalar_law(self.angles)(x1, x2, x3, x4, *self.law.parameter_values)


@lru_cache(maxsize=None)
def _scalar_law(angles: AngleTreatment):
    return compile_plain((*notation.STATE, *LAW_PARAMETERS), law_expression(angles), backend="math", cse=True)

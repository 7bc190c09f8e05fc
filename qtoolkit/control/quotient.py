"""The quotient-method law as a Drake ``LeafSystem``, and its :class:`ControllerSpec`.

:class:`QuotientController` (``QuotientController_[T]`` for T in float, ``AutoDiffXd``) reads
Drake's θ, converts it to the paper's x (:func:`qtoolkit.core.conventions.drake_theta_to_paper_any_scalar`),
wraps the angles if the ``wrapped`` treatment is chosen, and outputs the elbow torque u [N·m] of
:func:`qtoolkit.method.backward.raw_law`. It is scalar-type convertible, so ``Linearize`` of a
closed-loop diagram differentiates straight through the symbolic law (no finite differences).

Ports: input 0 ``drake_state`` (4), output 0 ``elbow_torque`` (1), direct feedthrough.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from qtoolkit.core import notation
from qtoolkit.core.conventions import drake_theta_to_paper_any_scalar, wrap_angle_any_scalar, wrap_paper_angles_any_scalar
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import LAW_PARAMETERS, AngleTreatment, QuotientLaw, law_expression, raw_law
from qtoolkit.model.codegen import compile_plain

__all__ = ["QuotientController", "QuotientController_", "QuotientControllerSpec"]


@TemplateSystem.define("QuotientController_", T_list=(float, AutoDiffXd))
def QuotientController_(T):  # noqa: N802 - Drake's template naming
    """The quotient controller for scalar type T (use :data:`QuotientController` for floats)."""

    class Impl(LeafSystem_[T]):
        """u = quotient law(x(θ)); constructed as ``QuotientController(params, gains, angles)``."""

        def _construct(self, params: AcrobotParams, gains, angles: AngleTreatment, converter=None):
            LeafSystem_[T].__init__(self, converter)
            # QuotientLaw validates the gains, the treatment and the law's singularities.
            law = QuotientLaw(params, gains, angles=angles)
            self.params = params
            self.gains = law.gains
            self.angles = angles
            self._parameter_values = law.parameter_values
            # Floats take the math-module law (no numpy dispatch on every scalar call);
            # AutoDiffXd needs numpy's, whose functions dispatch to the scalar's own methods.
            self._law = _scalar_law(angles) if T is float else raw_law(angles)
            self.DeclareVectorInputPort("drake_state", 4)
            self.DeclareVectorOutputPort(
                "elbow_torque", 1, self._calc_torque, prerequisites_of_calc={self.all_input_ports_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other.params, other.gains, other.angles, converter=converter)

        def _calc_torque(self, context, output) -> None:
            theta = self.get_input_port(0).Eval(context)
            x = drake_theta_to_paper_any_scalar(theta)
            if self.angles == "wrapped":
                x = wrap_paper_angles_any_scalar(x)
            output.SetAtIndex(0, self._law(*x, *self._parameter_values))

    return Impl


#: The float instantiation: ``QuotientController(params, gains, angles)``.
QuotientController = QuotientController_[None]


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

    def make_system(self):
        """A new :data:`QuotientController` LeafSystem (input Drake θ, output elbow torque)."""
        return QuotientController(self.params, self.gains, self.angles)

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

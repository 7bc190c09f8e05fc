r"""What every check of Section III evaluates against: seeded samples, the true dynamics, the readings of y.

The samples are x (:func:`qtoolkit.core.sampling.sample_paper_states`: x1, x2 uniform in (−π, π),
x3, x4 uniform in (−2, 2) rad/s), then from the same generator u uniform in (−5, 5) N·m and the
gains k uniform in (0.5, 10). The truth is the toolkit's *physical* dynamics
(:class:`qtoolkit.model.dynamics.AcrobotModel`, derived from the Lagrangian in m, l, I, g): the
rate of a function h(x) is (∂h/∂x) ẋ by the chain rule.

The printed equations are not mutually consistent, so the coordinates y = (y1, y2, y3) and z4
have several readings (:func:`coordinate_readings`):

``printed_phi_z``  y = Φ_z(ẑ) with Φ_z and Φ *as printed* (y1 = z1 − ζ(z2) = x1 − ζ(x2));
``printed_q``      y1 = q1 − ζ(q2) and y2 as printed "in the original variables", q1 = x1 + π/2;
``toolkit``        the toolkit's derived coordinates (:attr:`qtoolkit.method.sweep.SecondReduction.y_in_x`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp
from numpy.typing import NDArray

from qtoolkit.checks.comparison import evaluate_rows
from qtoolkit.checks.display import display_string
from qtoolkit.core import notation
from qtoolkit.core.errors import InputError
from qtoolkit.core.notation import GAINS, Z, c1, c2, c3, c4, c5, g, u, z1, z2, z3
from qtoolkit.core.params import AcrobotParams
from qtoolkit.core.sampling import check_sample_request, sample_paper_states
from qtoolkit.method.sweep import forward_sweep
from qtoolkit.model.dynamics import AcrobotModel
from qtoolkit.paper import section3a

__all__ = [
    "CONSTANTS", "GAIN_RANGE", "INPUT_RANGE", "RATE_HALF_WIDTH", "X", "Z_HAT", "CheckContext", "Coordinates",
    "check_context_inputs", "coordinate_readings", "printed_phi_inverse", "toolkit_w_inverse"
]

X = notation.STATE
#: ẑ = (z1, z2, z3), the coordinates of the quotient after the first reduction.
Z_HAT = (z1, z2, z3)
CONSTANTS = (c1, c2, c3, c4, c5, g)
#: Half-width of the uniform sampled rates x3, x4 [rad/s]: swing-up rates of the paper's runs.
RATE_HALF_WIDTH = 2.0
#: Range of the sampled inputs u [N·m].
INPUT_RANGE = (-5.0, 5.0)
#: Range of the sampled gains k1…k4 (positive, as the design requires).
GAIN_RANGE = (0.5, 10.0)


@dataclass(frozen=True)
class Coordinates:
    """A reading of the coordinates y = (y1, y2, y3) and z4 in the paper's x."""

    key: str
    premise: str
    y_in_x: tuple[sp.Expr, sp.Expr, sp.Expr]
    z4_in_x: sp.Expr


@lru_cache(maxsize=None)
def printed_phi_inverse() -> dict[sp.Symbol, sp.Expr]:
    """x = Φ⁻¹(z) for the *printed* Φ of eq. (4), solved by sympy."""
    solutions = sp.solve(list(sp.Matrix(Z) - section3a.EQ4_PHI_AS_PRINTED), list(X), dict=True)
    if len(solutions) != 1:
        raise ArithmeticError(f"the printed Φ is not uniquely invertible: {solutions}")
    return {symbol: sp.cancel(expression) for symbol, expression in solutions[0].items()}


@lru_cache(maxsize=None)
def toolkit_w_inverse() -> dict[sp.Symbol, sp.Expr]:
    """x in terms of w = (y1, y2, y3, z4) for the toolkit's coordinates."""
    sweep = forward_sweep()
    return {
        symbol: expression.subs(sweep.second.inverse, simultaneous=True)
        for symbol, expression in sweep.first.inverse.items()
    }


def coordinate_readings() -> dict[str, Coordinates]:
    """The readings of y and z4 used by the checks of (9)–(11) and the backward sweep."""
    printed_phi = section3a.EQ4_PHI_AS_PRINTED
    z_hat_of_x = dict(zip(Z_HAT, printed_phi[:3]))
    printed_y = tuple(section3a.PHI_Z_AS_PRINTED.subs(z_hat_of_x, simultaneous=True))
    toolkit = forward_sweep()
    return {
        "printed_phi_z": Coordinates(
            key="printed_phi_z",
            premise="y = Φ_z(ẑ) and ẑ = Φ(x) as printed: y1 = z1 − ζ(z2) = x1 − ζ(x2), y2 = z3, y3 = z2, "
                "z4 = x3",
            y_in_x=printed_y, z4_in_x=printed_phi[3],
        ),
        "printed_q": Coordinates(
            key="printed_q",
            premise="y1 = q1 − ζ(q2), y2 as printed in the original variables, q1 = x1 + π/2; y3 = x2, "
                "z4 = x3",
            y_in_x=(section3a.Y1_AS_PRINTED, section3a.Y2_AS_PRINTED, notation.x2), z4_in_x=printed_phi[3],
        ),
        "toolkit": Coordinates(
            key="toolkit",
            premise="the toolkit's derived coordinates: " + ", ".join(
                f"{name} = {display_string(expression)}"
                for name, expression in zip(("y1", "y2", "y3", "z4"), toolkit.w_in_x)
            ),
            y_in_x=tuple(toolkit.second.y_in_x), z4_in_x=toolkit.first.phi[3],
        ),
    }


def check_context_inputs(params: AcrobotParams, samples: int, seed: int) -> None:
    if not isinstance(params, AcrobotParams):
        raise InputError(f"params must be AcrobotParams, got {type(params).__name__}")
    if params.b1 != 0.0 or params.b2 != 0.0:
        raise InputError(
            f"Section III assumes no damping, got b1 = {params.b1}, b2 = {params.b2}; "
            "pass params.replace(b1=0, b2=0)"
        )
    check_sample_request(samples, seed)


class CheckContext:
    """Seeded samples, the compiled true dynamics and the recomputed sweeps, shared by all checks.

    Parameters
    ----------
    params : AcrobotParams
        Physical parameters; must be undamped (the paper's premise).
    samples : int
        Number of random states.
    seed : int
        Seed of the states, inputs and gains (see the module docstring).
    """

    def __init__(self, params: AcrobotParams, *, samples: int, seed: int) -> None:
        check_context_inputs(params, samples, seed)
        self.params = params
        self.samples = samples
        self.seed = seed
        self.constants = params.lumped_constants()
        self.constant_values: dict[sp.Symbol, float] = dict(zip(CONSTANTS, (*self.constants, params.g)))
        self.states, rng = sample_paper_states(samples, seed=seed, rate_scale=RATE_HALF_WIDTH, rates="uniform")
        self.inputs = rng.uniform(*INPUT_RANGE, size=samples)
        self.gains = rng.uniform(*GAIN_RANGE, size=(samples, 4))
        self.model = AcrobotModel(params)
        self.coordinates = coordinate_readings()
        self._quotient_split: tuple | None = None

    # values for evaluation --------------------------------------------------------------------

    def x_values(
        self, states: NDArray[np.float64] | None = None, inputs: NDArray[np.float64] | None = None
    ) -> dict:
        """Symbol → values for expressions in x (and u, the gains and the constants)."""
        states = self.states if states is None else states
        inputs = self.inputs if inputs is None else inputs
        return {**self.constant_values, **dict(zip(X, states.T)), u: inputs, **dict(zip(GAINS, self.gains.T))}

    def with_values(self, symbols: Sequence[sp.Symbol], columns: NDArray[np.float64]) -> dict:
        """Constants and gains plus the given symbols bound to the columns of ``columns``."""
        gains, columns = dict(zip(GAINS, self.gains.T)), dict(zip(symbols, np.asarray(columns).T))
        return {**self.constant_values, **gains, **columns, u: self.inputs}

    def evaluate_in_x(self, expressions: Sequence[sp.Expr], states=None, inputs=None) -> NDArray[np.float64]:
        """Expressions in x at the samples (or at ``states``): shape (samples, len(expressions))."""
        return evaluate_rows(expressions, self.x_values(states, inputs), self.samples)

    def evaluate_with(
        self, expressions: Sequence[sp.Expr], symbols: Sequence[sp.Symbol], columns
    ) -> NDArray[np.float64]:
        """Expressions in ``symbols`` at the rows of ``columns``: shape (samples, len(expressions))."""
        return evaluate_rows(expressions, self.with_values(symbols, columns), self.samples)

    # the truth -----------------------------------------------------------------------------------

    def true_xdot(self, states=None, inputs=None) -> NDArray[np.float64]:
        """ẋ = f(x) + g(x) u of the toolkit's physical model."""
        states = self.states if states is None else states
        inputs = self.inputs if inputs is None else inputs
        return self.model.xdot(states, inputs)

    def rates_along_dynamics(
        self, expressions: Sequence[sp.Expr], states=None, inputs=None
    ) -> NDArray[np.float64]:
        """d/dt of functions of x along the physical dynamics, by the chain rule: (∂h/∂x) ẋ."""
        return self.directional_along(expressions, self.true_xdot(states, inputs), states, inputs)

    def directional_along(
        self, expressions: Sequence[sp.Expr], field: NDArray[np.float64], states=None, inputs=None
    ) -> NDArray[np.float64]:
        """(∂h/∂x) v for functions h of x and a numeric vector field v (samples × 4)."""
        values = self.x_values(states, inputs)
        columns = []
        for expression in expressions:
            gradient = evaluate_rows([sp.diff(expression, state) for state in X], values, self.samples)
            columns.append(np.sum(gradient * field, axis=-1))
        return np.stack(columns, axis=-1)

    # the printed first reduction, numerically ---------------------------------------------------------

    @property
    def printed_z(self) -> NDArray[np.float64]:
        """z = Φ(x) of the printed eq. (4) at the samples."""
        return self.evaluate_in_x(list(section3a.EQ4_PHI_AS_PRINTED))

    def states_from_printed_z(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """x = Φ⁻¹(z) for the printed Φ."""
        inverse = printed_phi_inverse()
        return self.evaluate_with([inverse[state] for state in X], Z, z)

    @property
    def true_quotient_split(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(ẑ, f̂_true(ẑ), ĝ_true(ẑ)) at ẑ = Φ(x)[:3] of the printed Φ.

        The true projected rate R(ẑ, z4) = (∂Φ_{1..3}/∂x) f(x) at x = Φ⁻¹(ẑ, z4) is evaluated at
        z4 = 0 and z4 = 1: f̂ = R(ẑ, 0) and ĝ = R(ẑ, 1) − R(ẑ, 0), exact when R is affine in z4
        (which the check ``eq6_affine_in_z4`` verifies).
        """
        if self._quotient_split is not None:
            return self._quotient_split
        z = self.printed_z
        zeros = np.zeros(self.samples)
        rates = []
        for representative in (0.0, 1.0):
            shifted = z.copy()
            shifted[:, 3] = representative
            states = self.states_from_printed_z(shifted)
            rates.append(self.rates_along_dynamics(list(section3a.EQ4_PHI_AS_PRINTED[:3]), states, zeros))
        self._quotient_split = (z[:, :3], rates[0], rates[1] - rates[0])
        return self._quotient_split

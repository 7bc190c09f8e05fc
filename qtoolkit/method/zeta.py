r"""ζ(z2) = ∫ (c2 + c3 cos z2)/(c1 + c2 + 2 c3 cos z2) dz2, the antiderivative of the second reduction.

With A = c1 + c2 > B = 2 c3 > 0 (true for every positive-definite inertia matrix, since
c1 + c2 ≥ 2√(c1 c2) > 2 c3), the integrand is ½ + ((c2 − c1)/2)/(A + B cos z), hence

.. math::

    \zeta(z) = \frac{z}{2} + \frac{c_2 - c_1}{2\sqrt{A^2 - B^2}}\, w(z), \qquad
    \tan\frac{w}{2} = r \tan\frac{z}{2}, \quad r = \sqrt{\frac{A - B}{A + B}}.

Two branches of w, both with ζ(0) = 0:

``principal``
    w = 2 arctan(r tan(z/2)), the closed form "with tan(z2/2)" that a reader of the paper would
    implement. It is only piecewise continuous: it jumps at z = (2n + 1)π, where tan(z/2) is
    infinite.
``continuous``
    w = z + 2 arctan((r − 1) sin z / ((1 + r) + (1 − r) cos z)), the same function on (−π, π)
    continued analytically to the whole real line; the denominator is ≥ 2r > 0, so this form is
    smooth everywhere. ζ(z + 2π) − ζ(z) = π + π (c2 − c1)/√(A² − B²) for every z.

The formulas are the toolkit's; :mod:`tests.test_zeta` and the ``zeta`` check of
``qtoolkit equations`` verify them against the integrand and against quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from types import SimpleNamespace
from typing import Literal

import numpy as np
import sympy as sp
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.numerics import exact_rational
from qtoolkit.model.codegen import compile_plain

__all__ = [
    "BRANCHES", "CONTINUITY_OFFSET", "DERIVATIVE_GRID_MARGIN", "FINDINGS_TOLERANCE", "JUMP_LIMIT_OFFSET",
    "JUMP_SEARCH_GRID_POINTS", "JUMP_SEARCH_HALVINGS", "JUMP_SEARCH_QUADRATURE_TOLERANCE",
    "PERIOD_GRID_POINTS", "QUADRATURE_SUBINTERVALS", "QUADRATURE_TOLERANCE", "SYMBOLIC_DIGITS", "Branch",
    "ZetaFindings", "ZetaJump", "find_principal_jumps", "principal_jump_size", "principal_jump_size_symbolic",
    "zeta", "zeta_by_quadrature", "zeta_derivative", "zeta_expression", "zeta_findings",
    "zeta_period_increment"
]

Branch = Literal["continuous", "principal"]
BRANCHES: tuple[Branch, ...] = ("continuous", "principal")

#: Absolute and relative tolerances of scipy ``quad`` on ζ's integrand [rad, –]: near double
#: precision, which the smooth, bounded integrand allows.
QUADRATURE_TOLERANCE = 1e-13
#: Subintervals ``quad`` may use on one segment (its default, 50, is short for several periods).
QUADRATURE_SUBINTERVALS = 200
#: Absolute tolerance of the quadrature in the jump search [rad]: the searched intervals are
#: short, and the quadrature must stay far below :data:`FINDINGS_TOLERANCE`.
JUMP_SEARCH_QUADRATURE_TOLERANCE = 1e-14
#: Threshold of the findings' conclusions [rad]: quadrature reaches ~1e-13, so this leaves a wide
#: margin, while any jump, of size |π (c2 − c1)/√(A² − B²)|, is far above it unless c1 = c2
#: (where the principal form does not jump at all). Also the largest distance [rad] of a jump
#: found by bisection from its odd multiple of π.
FINDINGS_TOLERANCE = 1e-9
#: Points of the jump search's uniform grid: 2000 intervals over the scanned range, each far
#: shorter than a period.
JUMP_SEARCH_GRID_POINTS = 2001
#: Bisection steps of the jump search: 60 halvings reach the spacing of doubles from any grid step.
JUMP_SEARCH_HALVINGS = 60
#: Offset [rad] of the one-sided values around a jump, extrapolated to first order (error ~ ε² |ζ''|).
JUMP_LIMIT_OFFSET = 1e-7
#: Offset ε [rad] of ζ(π ± ε) in the continuity test of the continuous branch at π (error O(ε³)).
CONTINUITY_OFFSET = 1e-6
#: The closed forms' derivatives are compared with the integrand where |cos(z/2)| exceeds this:
#: the principal form is not differentiable at (2n+1)π.
DERIVATIVE_GRID_MARGIN = 1e-3
#: Points of the one-period grid of the integrand's bounds (odd, so that it holds 0 and ±π,
#: where the extremes are).
PERIOD_GRID_POINTS = 4097
#: Significant digits of sympy's numerical value of the exact jump.
SYMBOLIC_DIGITS = 30

#: The elementary functions of the closed form, for sympy expressions and for numpy arrays. The
#: square is ``a**2`` for sympy (its canonical power) and ``a * a`` for numpy (one correctly
#: rounded product).
_SYMPY = SimpleNamespace(sqrt=sp.sqrt, atan=sp.atan, tan=sp.tan, sin=sp.sin, cos=sp.cos, square=lambda a: a**2)
_NUMPY = SimpleNamespace(
    sqrt=np.sqrt, atan=np.arctan, tan=np.tan, sin=np.sin, cos=np.cos, square=lambda a: a * a
)


def _closed_form(z, c1, c2, c3, *, branch: Branch, functions: SimpleNamespace):
    """ζ(z) on the named branch (see the module docstring), in the given elementary functions."""
    a = c1 + c2
    b = 2 * c3
    root = functions.sqrt(functions.square(a) - functions.square(b))
    ratio = functions.sqrt((a - b) / (a + b))
    if branch == "principal":
        w = 2 * functions.atan(ratio * functions.tan(z / 2))
    elif branch == "continuous":
        w = z + 2 * functions.atan((ratio - 1) * functions.sin(z) / ((1 + ratio) + (1 - ratio) * functions.cos(z)))
    else:
        raise ValueError(f"unknown ζ branch {branch!r}; expected one of {BRANCHES}")
    return z / 2 + (c2 - c1) / (2 * root) * w


def zeta_expression(z: sp.Expr, c1: sp.Expr, c2: sp.Expr, c3: sp.Expr, *, branch: Branch) -> sp.Expr:
    """ζ(z) as a sympy expression in elementary functions, on the named branch."""
    return _closed_form(z, c1, c2, c3, branch=branch, functions=_SYMPY)


def zeta_period_increment(c1: float, c2: float, c3: float) -> float:
    """ζ(z + 2π) − ζ(z) = π + π (c2 − c1)/√((c1 + c2)² − 4 c3²) for the continuous branch."""
    _check_constants(c1, c2, c3)
    return float(np.pi + np.pi * (c2 - c1) / np.sqrt((c1 + c2) ** 2 - 4 * c3**2))


def _check_constants(c1: float, c2: float, c3: float) -> None:
    if not (c1 > 0 and c2 > 0 and c1 + c2 > 2 * abs(c3)):
        raise ValueError(f"ζ needs c1, c2 > 0 and c1 + c2 > 2|c3| (M11 > 0), got c1={c1}, c2={c2}, c3={c3}")


def zeta(z: ArrayLike, c1: float, c2: float, c3: float, *, branch: Branch) -> NDArray[np.float64]:
    """ζ(z) evaluated numerically on the named branch (vectorised over z)."""
    _check_constants(c1, c2, c3)
    return _closed_form(np.asarray(z, dtype=float), c1, c2, c3, branch=branch, functions=_NUMPY)


def zeta_derivative(z: ArrayLike, c1: float, c2: float, c3: float) -> NDArray[np.float64]:
    """dζ/dz, the integrand (the same on both branches wherever the principal one is smooth)."""
    z = np.asarray(z, dtype=float)
    return (c2 + c3 * np.cos(z)) / (c1 + c2 + 2.0 * c3 * np.cos(z))


def _quad(*arguments, **options):
    # scipy.integrate takes 0.4 s to import, and every command that imports the quotient law
    # (the CLI's parser among them) would pay it; only the quadratures need it.
    from scipy.integrate import quad

    return quad(*arguments, **options)


def _scalar_integrand(c1: float, c2: float, c3: float):
    """s ↦ ζ'(s) as a Python float, for scipy's ``quad``."""
    return lambda s: float(zeta_derivative(s, c1, c2, c3))


# -- verification and findings ------------------------------------------------------------------
#
# Everything below is computed, not asserted: the closed forms above are compared with scipy's
# adaptive quadrature of the integrand, the principal branch's jumps are *searched for* on a
# grid and located by bisection, and the one-sided limits are taken numerically and, with the
# constants as exact rationals, by sympy.


def zeta_by_quadrature(
    z: ArrayLike, c1: float, c2: float, c3: float, *, epsabs: float = QUADRATURE_TOLERANCE,
    epsrel: float = QUADRATURE_TOLERANCE,
) -> NDArray[np.float64]:
    """∫_0^z (c2 + c3 cos s)/(c1 + c2 + 2 c3 cos s) ds by adaptive quadrature (scipy ``quad``).

    The points are sorted and integrated segment by segment from 0 outwards (cumulative sums),
    so that a dense grid costs one short integral per point.

    Parameters
    ----------
    z : array_like
        Upper limits [rad], any shape.
    c1, c2, c3 : float
        The lumped constants [kg·m²].
    epsabs, epsrel : float
        Tolerances passed to ``scipy.integrate.quad`` for each segment.
    """
    _check_constants(c1, c2, c3)
    points = np.asarray(z, dtype=float)
    flat = points.ravel()
    result = np.empty_like(flat)
    integrand = _scalar_integrand(c1, c2, c3)
    for side in (1.0, -1.0):
        indices = np.flatnonzero(flat * side > 0)
        order = indices[np.argsort(np.abs(flat[indices]))]
        previous, total = 0.0, 0.0
        for index in order:
            value, _ = _quad(
                integrand, previous, flat[index], epsabs=epsabs, epsrel=epsrel, limit=QUADRATURE_SUBINTERVALS
            )
            total += value
            previous = flat[index]
            result[index] = total
    result[flat == 0] = 0.0
    return result.reshape(points.shape)


def principal_jump_size(c1: float, c2: float, c3: float) -> float:
    """ζ_principal(π⁺) − ζ_principal(π⁻) from the closed form: w jumps from π to −π, so
    the jump is −π (c2 − c1)/√((c1 + c2)² − 4 c3²) (the same at every odd multiple of π)."""
    _check_constants(c1, c2, c3)
    return float(-np.pi * (c2 - c1) / np.sqrt((c1 + c2) ** 2 - 4 * c3**2))


@dataclass(frozen=True)
class ZetaJump:
    """A discontinuity of the principal-branch closed form, found numerically.

    ``location`` [rad] is where bisection converged; ``odd_multiple`` the integer 2n + 1 of the
    nearest (2n + 1)π and ``location_error`` the distance to it; ``left_limit`` and
    ``right_limit`` the one-sided limits (first-order extrapolation from ± ``epsilon``), and
    ``size`` = right − left.
    """

    location: float
    odd_multiple: int
    location_error: float
    left_limit: float
    right_limit: float
    size: float


def principal_jump_size_symbolic(c1: float, c2: float, c3: float, *, at: int = 1) -> float:
    """The jump of the principal closed form at z = ``at``·π by sympy's one-sided limits.

    The constants are converted to the exact rationals the floats store, so the limits are exact
    for those values; ``at`` must be odd.
    """
    if at % 2 == 0:
        raise ValueError(f"the principal branch can only jump at odd multiples of π, got {at}π")
    z = sp.Symbol("z", real=True)
    expression = zeta_expression(z, exact_rational(c1), exact_rational(c2), exact_rational(c3), branch="principal")
    left = sp.limit(expression, z, at * sp.pi, "-")
    right = sp.limit(expression, z, at * sp.pi, "+")
    return float(sp.N(right - left, SYMBOLIC_DIGITS))


def find_principal_jumps(
    c1: float, c2: float, c3: float, *, lower: float, upper: float,
    grid_points: int = JUMP_SEARCH_GRID_POINTS, threshold: float = FINDINGS_TOLERANCE,
    epsilon: float = JUMP_LIMIT_OFFSET,
) -> tuple[ZetaJump, ...]:
    """Search [lower, upper] for discontinuities of the principal closed form.

    A closed form that is an antiderivative of ζ' on an interval increases over it by exactly
    ∫ ζ'. On a uniform grid, every interval where the increment of the principal form differs
    from the quadrature of ζ' by more than ``threshold`` [rad] must contain a discontinuity; it is
    bisected (up to :data:`JUMP_SEARCH_HALVINGS` halvings), keeping the half that still disagrees.
    One-sided limits are extrapolated to first order from ±``epsilon`` [rad] (error ~ ε² |ζ''|).
    """
    _check_constants(c1, c2, c3)
    integrand = _scalar_integrand(c1, c2, c3)

    def disagreement(a: float, b: float) -> float:
        increment = zeta(b, c1, c2, c3, branch="principal") - zeta(a, c1, c2, c3, branch="principal")
        integral, _ = _quad(
            integrand, a, b, epsabs=JUMP_SEARCH_QUADRATURE_TOLERANCE, epsrel=QUADRATURE_TOLERANCE
        )
        return float(abs(increment - integral))

    grid = np.linspace(lower, upper, grid_points)
    jumps = []
    for a, b in zip(grid[:-1], grid[1:]):
        if disagreement(a, b) <= threshold:
            continue
        a, b = float(a), float(b)
        for _ in range(JUMP_SEARCH_HALVINGS):
            middle = 0.5 * (a + b)
            if middle in (a, b):
                break
            a, b = (a, middle) if disagreement(a, middle) > threshold else (middle, b)
        location = 0.5 * (a + b)
        derivative = float(zeta_derivative(location, c1, c2, c3))
        left = float(zeta(location - epsilon, c1, c2, c3, branch="principal")) + epsilon * derivative
        right = float(zeta(location + epsilon, c1, c2, c3, branch="principal")) - epsilon * derivative
        odd = int(2 * np.round((location / np.pi - 1.0) / 2.0) + 1)
        jumps.append(ZetaJump(
            location=location, odd_multiple=odd, location_error=abs(location - odd * np.pi), left_limit=left,
            right_limit=right, size=right - left,
        ))
    return tuple(jumps)


@dataclass(frozen=True)
class ZetaFindings:
    """What the toolkit computes about ζ for one set of constants.

    Attributes
    ----------
    c1, c2, c3 : float
        The constants [kg·m²].
    periods : int
        The continuous branch was compared with quadrature on [−(2·periods+1)π, (2·periods+1)π].
    continuous_vs_quadrature : float
        max |ζ_continuous − quadrature| on that interval [rad].
    principal_vs_quadrature_in_principal_interval : float
        max |ζ_principal − quadrature| on (−π, π).
    principal_vs_quadrature_whole_interval : float
        the same on the whole interval (large: the jumps accumulate).
    principal_offsets : tuple of (n, offset, spread)
        On ((2n − 1)π, (2n + 1)π), quadrature − ζ_principal is the constant ``offset`` (up to
        ``spread`` = its max − min there).
    principal_offset_error : float
        max_n |offset_n − n (Δ − π)| with Δ the period increment (the offsets are whole
        multiples of the missing increment per period).
    period_increment : float
        Δ = ζ(z + 2π) − ζ(z) from :func:`zeta_period_increment`.
    period_increment_quadrature : float
        ∫_0^{2π} of the integrand by quadrature.
    period_increment_closed_form_error : float
        max over a grid of z of |ζ_continuous(z + 2π) − ζ_continuous(z) − Δ|.
    jumps : tuple of ZetaJump
        The principal branch's discontinuities found on the interval.
    jump_size_formula, jump_size_symbolic : float
        The jump from :func:`principal_jump_size` and from sympy's one-sided limits at π.
    integrand_min, integrand_max : float
        Bounds of ζ' over one period (dense grid, endpoints 0 and π included).
    denominator_min : float
        min of c1 + c2 + 2 c3 cos z over a period (grid), to compare with c1 + c2 − 2|c3|.
    integrand_at_pi : float
        ζ'(π) = (c2 − c3)/(c1 + c2 − 2 c3): finite.
    continuous_mismatch_at_pi : float
        |ζ_c(π + ε) − ζ_c(π − ε) − 2ε ζ'(π)| for ε = :data:`CONTINUITY_OFFSET`: zero up to
        rounding and O(ε³).
    derivative_error : float
        max |d/dz closed form − integrand| over a grid, both branches (sympy derivative).
    tolerance : float
        Threshold used for the boolean conclusions.
    """

    c1: float
    c2: float
    c3: float
    periods: int
    continuous_vs_quadrature: float
    principal_vs_quadrature_in_principal_interval: float
    principal_vs_quadrature_whole_interval: float
    principal_offsets: tuple[tuple[int, float, float], ...]
    principal_offset_error: float
    period_increment: float
    period_increment_quadrature: float
    period_increment_closed_form_error: float
    jumps: tuple[ZetaJump, ...]
    jump_size_formula: float
    jump_size_symbolic: float
    integrand_min: float
    integrand_max: float
    denominator_min: float
    integrand_at_pi: float
    continuous_mismatch_at_pi: float
    derivative_error: float
    tolerance: float

    @property
    def jumps_only_at_odd_multiples_of_pi(self) -> bool:
        """The jumps found are exactly at the odd multiples of π inside the scanned interval
        (none at all when the closed form's jump vanishes, c1 = c2)."""
        inside = set(range(-(2 * self.periods + 1) + 2, 2 * self.periods + 1, 2))
        expected = inside if abs(self.jump_size_formula) > self.tolerance else set()
        found = [jump.odd_multiple for jump in self.jumps]
        return bool(
            sorted(found) == sorted(expected)
            and all(jump.location_error < FINDINGS_TOLERANCE for jump in self.jumps)
        )

    @property
    def singularity_is_artefact(self) -> bool:
        """ζ is defined and smooth at z = π: bounded integrand, continuous branch continuous there
        and equal to the quadrature, while only the tan(z/2) formula jumps."""
        return bool(
            self.denominator_min > 0
            and np.isfinite(self.integrand_at_pi)
            and self.continuous_mismatch_at_pi <= self.tolerance
            and self.continuous_vs_quadrature <= self.tolerance
        )

    def statement(self) -> str:
        """One paragraph stating the findings, every number computed above."""
        jump_text = (
            f"the principal closed form 2 arctan(r tan(z/2)) jumps by {self.jump_size_formula:+.6f} rad at "
            f"z = (2n+1)π (found numerically at {len(self.jumps)} points, max distance to (2n+1)π "
            f"{max((j.location_error for j in self.jumps), default=float('nan')):.1e} rad, sizes "
            f"{min((j.size for j in self.jumps), default=float('nan')):+.9f}…"
            f"{max((j.size for j in self.jumps), default=float('nan')):+.9f}; sympy's one-sided limits at π "
            f"give {self.jump_size_symbolic:+.12f})"
        )
        verdict = (
            "The singularity at x2 = π is an artefact of the tan(z/2) formula, not of ζ"
            if self.singularity_is_artefact
            else "A genuine singularity of ζ at x2 = π could not be excluded"
        )
        return (
            f"{verdict}: the integrand stays in [{self.integrand_min:.6f}, {self.integrand_max:.6f}] "
            f"(denominator ≥ {self.denominator_min:.6f} > 0; ζ'(π) = {self.integrand_at_pi:.6f}); the "
            f"continuous branch matches quadrature to {self.continuous_vs_quadrature:.1e} on "
            f"[−{2 * self.periods + 1}π, {2 * self.periods + 1}π] and is continuous at π "
            f"(mismatch {self.continuous_mismatch_at_pi:.1e}); {jump_text}. "
            f"ζ(z + 2π) − ζ(z) = {self.period_increment:.12f} (quadrature over one period: "
            f"{self.period_increment_quadrature:.12f}); the principal form only adds π per period."
        )

    def as_dict(self) -> dict:
        """JSON-ready figures."""
        return {
            "c1": self.c1,
            "c2": self.c2,
            "c3": self.c3,
            "interval": [-(2 * self.periods + 1) * np.pi, (2 * self.periods + 1) * np.pi],
            "continuous_vs_quadrature": self.continuous_vs_quadrature,
            "principal_vs_quadrature_in_principal_interval": (
                self.principal_vs_quadrature_in_principal_interval
            ),
            "principal_vs_quadrature_whole_interval": self.principal_vs_quadrature_whole_interval,
            "principal_offsets": [
                {"n": n, "offset": offset, "spread": spread} for n, offset, spread in self.principal_offsets
            ],
            "principal_offset_error": self.principal_offset_error,
            "period_increment": self.period_increment,
            "period_increment_quadrature": self.period_increment_quadrature,
            "period_increment_closed_form_error": self.period_increment_closed_form_error,
            "jumps": [
                {"location": jump.location, "odd_multiple_of_pi": jump.odd_multiple,
                 "location_error": jump.location_error, "left_limit": jump.left_limit,
                 "right_limit": jump.right_limit, "size": jump.size}
                for jump in self.jumps
            ],
            "jump_size_formula": self.jump_size_formula,
            "jump_size_symbolic": self.jump_size_symbolic,
            "integrand_min": self.integrand_min,
            "integrand_max": self.integrand_max,
            "denominator_min": self.denominator_min,
            "integrand_at_pi": self.integrand_at_pi,
            "continuous_mismatch_at_pi": self.continuous_mismatch_at_pi,
            "derivative_error": self.derivative_error,
            "jumps_only_at_odd_multiples_of_pi": self.jumps_only_at_odd_multiples_of_pi,
            "singularity_is_artefact": self.singularity_is_artefact,
            "statement": self.statement(),
        }


def _closed_form_derivative_error(c1: float, c2: float, c3: float, grid: NDArray[np.float64]) -> float:
    """max |d/dz closed form − integrand| on the grid for both branches (sympy's derivative)."""
    z = sp.Symbol("z", real=True)
    worst = 0.0
    for branch in BRANCHES:
        closed_form = zeta_expression(z, c1, c2, c3, branch=branch)
        derivative = compile_plain([z], sp.diff(closed_form, z), backend="numpy", cse=False)
        worst = max(worst, float(np.max(np.abs(derivative(grid) - zeta_derivative(grid, c1, c2, c3)))))
    return worst


@lru_cache(maxsize=16)
def zeta_findings(
    c1: float, c2: float, c3: float, *, periods: int = 3, points_per_period: int = 200,
    tolerance: float = FINDINGS_TOLERANCE,
) -> ZetaFindings:
    """Verify both branches of ζ against quadrature and locate the principal branch's jumps.

    Parameters
    ----------
    c1, c2, c3 : float
        The lumped constants [kg·m²] (c1, c2 > 0, c1 + c2 > 2|c3|).
    periods : int
        Check on [−(2·periods + 1)π, (2·periods + 1)π], i.e. 2·periods + 1 whole periods.
    points_per_period : int
        Grid density (grid points sit at half-steps, never exactly on an odd multiple of π).
    tolerance : float
        Threshold for the boolean conclusions [rad] (see :data:`FINDINGS_TOLERANCE`).
    """
    _check_constants(c1, c2, c3)
    if periods < 1 or points_per_period < 10:
        raise ValueError("zeta_findings needs periods ≥ 1 and points_per_period ≥ 10")
    half_width = (2 * periods + 1) * np.pi
    count = (2 * periods + 1) * points_per_period
    step = 2 * half_width / count
    grid = -half_width + (np.arange(count) + 0.5) * step
    reference = zeta_by_quadrature(grid, c1, c2, c3)
    continuous = zeta(grid, c1, c2, c3, branch="continuous")
    principal = zeta(grid, c1, c2, c3, branch="principal")
    inside = np.abs(grid) < np.pi
    increment = zeta_period_increment(c1, c2, c3)

    offsets = []
    offset_error = 0.0
    for n in range(-periods, periods + 1):
        mask = (grid > (2 * n - 1) * np.pi) & (grid < (2 * n + 1) * np.pi)
        difference = reference[mask] - principal[mask]
        offset = float(np.mean(difference))
        offsets.append((n, offset, float(np.ptp(difference))))
        offset_error = max(offset_error, abs(offset - n * (increment - np.pi)), float(np.ptp(difference)))

    period_quadrature, _ = _quad(
        _scalar_integrand(c1, c2, c3), 0.0, 2 * np.pi, epsabs=QUADRATURE_TOLERANCE, epsrel=QUADRATURE_TOLERANCE,
        limit=QUADRATURE_SUBINTERVALS,
    )
    shifted = zeta(grid + 2 * np.pi, c1, c2, c3, branch="continuous") - continuous

    period_grid = np.linspace(-np.pi, np.pi, PERIOD_GRID_POINTS)
    integrand = zeta_derivative(period_grid, c1, c2, c3)
    denominator = c1 + c2 + 2 * c3 * np.cos(period_grid)
    epsilon = CONTINUITY_OFFSET
    mismatch = abs(
        float(zeta(np.pi + epsilon, c1, c2, c3, branch="continuous"))
        - float(zeta(np.pi - epsilon, c1, c2, c3, branch="continuous"))
        - 2 * epsilon * float(zeta_derivative(np.pi, c1, c2, c3))
    )
    derivative_grid = grid[np.abs(np.cos(grid / 2)) > DERIVATIVE_GRID_MARGIN]
    return ZetaFindings(
        c1=float(c1), c2=float(c2), c3=float(c3), periods=periods,
        continuous_vs_quadrature=float(np.max(np.abs(continuous - reference))),
        principal_vs_quadrature_in_principal_interval=float(
            np.max(np.abs(principal[inside] - reference[inside]))
        ),
        principal_vs_quadrature_whole_interval=float(np.max(np.abs(principal - reference))),
        principal_offsets=tuple(offsets),
        principal_offset_error=offset_error,
        period_increment=increment,
        period_increment_quadrature=float(period_quadrature),
        period_increment_closed_form_error=float(np.max(np.abs(shifted - increment))),
        jumps=find_principal_jumps(
            c1, c2, c3, lower=-half_width + step / 2, upper=half_width - step / 2, threshold=tolerance
        ),
        jump_size_formula=principal_jump_size(c1, c2, c3),
        jump_size_symbolic=principal_jump_size_symbolic(c1, c2, c3),
        integrand_min=float(np.min(integrand)),
        integrand_max=float(np.max(integrand)),
        denominator_min=float(np.min(denominator)),
        integrand_at_pi=float(zeta_derivative(np.pi, c1, c2, c3)),
        continuous_mismatch_at_pi=mismatch,
        derivative_error=_closed_form_derivative_error(c1, c2, c3, derivative_grid),
        tolerance=tolerance,
    )

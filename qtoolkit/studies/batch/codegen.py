r"""numba source generated from the toolkit's sympy expressions, compiled once and cached.

Three *controller families* share one hand-written kernel (:mod:`qtoolkit.studies.batch.kernel_template`):

``quotient_unwrapped``, ``quotient_wrapped``
    u(x; k1…k4, c1…c5, g) of :func:`qtoolkit.method.backward.law_expression` on the treatment's ζ branch;
    the wrapped family first wraps x1, x2 to (−π, π] with exactly
    :func:`qtoolkit.core.conventions.wrap_angle`'s formula π − mod(π − x, 2π).
``spong``
    the energy swing-up with LQR balancing of :mod:`qtoolkit.control.spong` (Drake's algorithm),
    expressed here with the toolkit's symbolic M, bias, gravity, damping and energy of the
    *design* model, so every design constant is a run parameter.

Every family also carries the plant: f3, f4, g3, g4 of :func:`qtoolkit.model.derivation.derive_physical`
with its ten physical parameters (m1, m2, l1, lc1, lc2, I1, I2, g, b1, b2) as run parameters, so
each run may simulate a different (perturbed, damped) plant. Three lane functions are generated
per family: ``controller_torque_lane`` (zero-order hold), ``plant_terms_lane`` (zero-order hold)
and ``closed_loop_lane`` (law and plant together, continuous control).

Why generated source and hand-written sin, cos and atan: a per-state loop calling libm cannot
be vectorised (numba without SVML has no vector libm); evaluating :data:`LANES` runs in lock-step
with branch-free polynomial sin/cos/atan lets LLVM vectorise the whole law. Hoisting the
parameter-only subexpressions out of the stages (:func:`split_parameter_subexpressions`), fused
multiply-adds and evaluating law and plant in one function that shares their trigonometry and
inertia terms (``closed_loop_lane``) remove most of the remaining work; ``analysis/bench_batch.py``
measures the result. The polynomials are Taylor series whose coefficients are computed exactly
here (mpmath) and whose degree is chosen so that the truncation error is below 2⁻⁵⁶
(:data:`SERIES_TRUNCATION_BITS`) on the reduced interval; their accuracy against numpy is tested
(``tests/test_batch_law.py``).

Besides the named families, an *expression family* (:class:`ExpressionKernel`, registered with
:func:`register_expression_kernel`) takes its law and plant as given sympy expressions in
x1…x4 — a derivation file's controller and its robot's exact dynamics, for
``qtoolkit check FILE --doa`` — with the same lane functions, kernel and cache; its name and cache
key are hashed from the expressions, and it says which of x1, x2 are angles (wrapped in the
ball test) and which are lengths.

The generated module is written to :func:`cache_directory` (the virtual environment's, or the
user's cache) under a name hashed from every source it depends on, and imported from there, so
numba's ``cache=True`` keeps the compiled machine code next to it — never in the repository.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import ModuleType

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from qtoolkit.control.registry import KERNEL_FAMILIES
from qtoolkit.core import notation
from qtoolkit.core.cache_integrity import installation_key, safe_directory, sign, verify, warn_once
from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.core.files import exclusive_lock

__all__ = [
    "CODY_WAITE_PART_BITS", "EXPRESSION_FAMILY_PREFIX", "KEPT_EXPRESSION_FAMILIES", "KERNEL_FAMILIES", "KERNEL_FASTMATH", "LANES",
    "LANE_CHOICES", "AVX512_LANES", "PLANT_PARAMETER_NAMES",
    "QUOTIENT_PARAMETER_NAMES", "SERIES_TRUNCATION_BITS", "SPONG_PARAMETER_NAMES", "ExpressionKernel", "cache_directory",
    "cache_key", "check_family", "controller_parameter_names", "expression_kernel", "function_source",
    "generate_module_source", "host_lanes", "host_vector_features", "kernel_module", "lane_function_sources", "load_module_file", "plant_parameter_names", "plant_terms",
    "quotient_law", "register_expression_kernel", "split_parameter_subexpressions", "spong_law"
]

#: Runs evaluated in lock-step by one vectorised loop, by default (:func:`host_lanes`): 4 doubles
#: fill one AVX2 register; with more lanes the law's temporaries no longer fit in AVX2's 16 registers.
LANES = 4
#: Lanes on a CPU with AVX-512 (32 registers of 8 doubles).
AVX512_LANES = 8
#: The lane widths a kernel may be built for (results are bit-identical whichever is used:
#: every lane runs the same instructions, ``tests/test_batch_repeatability.py``).
LANE_CHOICES = (4, 8)
#: numba's fastmath flags of every kernel function. ``contract``: fused multiply-adds. ``arcp``:
#: x/y may become x·(1/y) (one division for several quotients by the same y). ``afn``:
#: approximate forms of the intrinsics. ``nsz``: the sign of a zero is not significant. Not
#: ``nnan``/``ninf``, which would let LLVM assume no NaN or infinity and delete the very checks
#: that detect them; not ``reassoc``, which would regroup the Cody–Waite reduction
#: ((x − qH) − qM) − qL of the polynomial sin and cos into x − q(H + M + L) and destroy it.
KERNEL_FASTMATH: tuple[str, ...] = ("afn", "arcp", "contract", "nsz")
#: The Taylor series of sin, cos and atan are truncated where the first omitted term is below
#: 2^-56 on the reduced interval: an eighth of the half-ulp of 1 (2^-53), so that truncation adds
#: nothing visible to the rounding of the Horner evaluation.
SERIES_TRUNCATION_BITS = 56
#: Cody–Waite reduction by π/2 splits π/2 into parts of this many bits, so that k·part is exact
#: for |k| < 2²³, i.e. |x| < 1.3e7 rad.
CODY_WAITE_PART_BITS = 30
#: Plant parameters of every run, in this order (those of :data:`qtoolkit.model.derivation.PHYSICAL_PARAMETERS`).
PLANT_PARAMETER_NAMES: tuple[str, ...] = ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "g", "b1", "b2")
#: Quotient-law parameters: the gains, then the design constants (see :data:`qtoolkit.method.backward.LAW_PARAMETERS`).
QUOTIENT_PARAMETER_NAMES: tuple[str, ...] = ("k1", "k2", "k3", "k4", "c1", "c2", "c3", "c4", "c5", "g_design")
#: Spong-law parameters: gains, switch, bound, the LQR K (1×4) and S (4×4, row-major) in Drake's
#: θ, and the design model's physical parameters.
SPONG_PARAMETER_NAMES: tuple[str, ...] = (
    "k_e", "k_p", "k_d", "balancing_threshold", "torque_bound",
    *(f"K{i}" for i in range(1, 5)),
    *(f"S{i}{j}" for i in range(1, 5) for j in range(1, 5)),
    *(f"{name}_design" for name in PLANT_PARAMETER_NAMES),
)

_STATE_NAMES = tuple(symbol.name for symbol in notation.STATE)
_THIS_DIRECTORY = Path(__file__).resolve().parent
_PACKAGE_DIRECTORY = _THIS_DIRECTORY.parents[1]
#: The files whose content determines the generated module (its cache key).
_SOURCES = (
    _PACKAGE_DIRECTORY / "model" / "derivation.py",
    _PACKAGE_DIRECTORY / "method" / "sweep.py",
    _PACKAGE_DIRECTORY / "method" / "backward.py",
    _PACKAGE_DIRECTORY / "method" / "zeta.py",
    _PACKAGE_DIRECTORY / "paper" / "section3b.py",
    _THIS_DIRECTORY / "codegen.py",
    _THIS_DIRECTORY / "kernel_template.py",
    _THIS_DIRECTORY / "inlining.py",  # how the child compiles it (the same machine code, but it is an input)
)


#: Names of expression families start with this, then a hash of their expressions.
EXPRESSION_FAMILY_PREFIX = "expression_"


@dataclass(frozen=True)
class ExpressionKernel:
    """A kernel family given by expressions in x1…x4 rather than by name.

    Attributes
    ----------
    controller : sympy expression
        u(x1…x4; controller parameters).
    plant : 4 sympy expressions
        f3, f4, g3, g4 of ẋ = (x3, x4, f3 + g3 u, f4 + g4 u), in x1…x4 and the plant parameters.
    controller_parameters, plant_parameters : tuple of str
        The run parameters, in kernel order (names of the expressions' free symbols).
    angles : (bool, bool)
        Whether x1 and x2 are angles, taken modulo 2π in the ball test (a length is not).
    label : str
        What the family is, for messages and the generated module's docstring.
    """

    controller: sp.Expr
    plant: tuple[sp.Expr, sp.Expr, sp.Expr, sp.Expr]
    controller_parameters: tuple[str, ...]
    plant_parameters: tuple[str, ...]
    angles: tuple[bool, bool]
    label: str = "an expression family"

    def __post_init__(self) -> None:
        if len(self.plant) != 4 or len(self.angles) != 2:
            raise ValueError("an expression kernel needs f3, f4, g3, g4 and two angle flags")
        for role, expressions, parameters in (("controller", (self.controller,), self.controller_parameters),
                                              ("plant", self.plant, self.plant_parameters)):
            known = {*parameters, *_STATE_NAMES}
            stray = sorted({symbol.name for expression in expressions for symbol in sp.sympify(expression).free_symbols
                            if symbol.name not in known})
            if stray:
                raise ValueError(f"the {role}'s symbols {stray} are neither x1…x4 nor its parameters")

    def internal_expressions(self) -> tuple[sp.Expr, list[sp.Expr]]:
        """The controller and plant with x1…x4 as :data:`qtoolkit.core.notation.STATE` and the
        parameters renamed ``controller_parameter_<i>`` / ``plant_parameter_<i>`` (names the
        generated code cannot clash with, whatever a user called them)."""
        state = {symbol.name: symbol for symbol in notation.STATE}

        def renamed(expression, parameters: tuple[str, ...], role: str) -> sp.Expr:
            expression = sp.sympify(expression)
            mapping = {}
            for symbol in expression.free_symbols:
                if symbol.name in state:
                    mapping[symbol] = state[symbol.name]
                else:
                    mapping[symbol] = sp.Symbol(f"{role}_parameter_{parameters.index(symbol.name)}", real=True)
            return expression.xreplace(mapping)

        controller = renamed(self.controller, self.controller_parameters, "controller")
        return controller, [renamed(term, self.plant_parameters, "plant") for term in self.plant]

    @property
    def digest(self) -> str:
        """Hash of the expressions, the parameter names and the angle flags."""
        digest = hashlib.sha256()
        for text in (sp.srepr(self.controller), *(sp.srepr(term) for term in self.plant),
                     repr(self.controller_parameters), repr(self.plant_parameters), repr(tuple(self.angles))):
            digest.update(text.encode())
            digest.update(b"\0")
        return digest.hexdigest()[:16]

    @property
    def family(self) -> str:
        return f"{EXPRESSION_FAMILY_PREFIX}{self.digest}"


_EXPRESSION_KERNELS: dict[str, ExpressionKernel] = {}


def register_expression_kernel(kernel: ExpressionKernel) -> str:
    """Make ``kernel`` a family (idempotent) and return its name."""
    if not isinstance(kernel, ExpressionKernel):
        raise TypeError(f"expected an ExpressionKernel, got {type(kernel).__name__}")
    _EXPRESSION_KERNELS.setdefault(kernel.family, kernel)
    return kernel.family


def expression_kernel(family: str) -> ExpressionKernel | None:
    """The registered expression family of that name, or None for a named family."""
    return _EXPRESSION_KERNELS.get(family)


def controller_parameter_names(family: str) -> tuple[str, ...]:
    """The run parameters of a controller family, in kernel order."""
    check_family(family)
    if family in _EXPRESSION_KERNELS:
        return _EXPRESSION_KERNELS[family].controller_parameters
    return SPONG_PARAMETER_NAMES if family == "spong" else QUOTIENT_PARAMETER_NAMES


def plant_parameter_names(family: str) -> tuple[str, ...]:
    """The plant parameters of a family's runs, in kernel order."""
    check_family(family)
    if family in _EXPRESSION_KERNELS:
        return _EXPRESSION_KERNELS[family].plant_parameters
    return PLANT_PARAMETER_NAMES


def check_family(family: str) -> None:
    """InputError unless ``family`` is one of :data:`KERNEL_FAMILIES` or a registered expression family."""
    if family not in KERNEL_FAMILIES and family not in _EXPRESSION_KERNELS:
        raise InputError(f"unknown controller family {family!r}; expected one of {', '.join(KERNEL_FAMILIES)}")


# -- printing sympy as vectorisable numba source ---------------------------------------------------


class _LanePrinter(PythonCodePrinter):
    """Python source that numba compiles to branch-free, vectorisable code.

    Integer powers become products (numba's ``**`` loops), square roots ``math.sqrt`` (an LLVM
    intrinsic), atan the polynomial ``_atan``; sin, cos and tan must have been replaced by
    precomputed names (:func:`_replace_trigonometry`) and are refused here.
    """

    def __init__(self) -> None:
        super().__init__({"fully_qualified_modules": True, "standard": "python3"})

    def _print_Pow(self, expr: sp.Pow) -> str:  # noqa: N802 - sympy hook
        base, exponent = expr.args
        if exponent.is_Integer and 1 <= abs(int(exponent)) <= 8:
            factor = self.parenthesize(base, 1000)
            product = "*".join([factor] * abs(int(exponent)))
            return f"({product})" if exponent > 0 else f"(1.0/({product}))"
        if exponent == sp.Rational(1, 2):
            return f"math.sqrt({self._print(base)})"
        if exponent == -sp.Rational(1, 2):
            return f"(1.0/math.sqrt({self._print(base)}))"
        raise NotImplementedError(f"no vectorisable form for the power {expr}")

    def _print_atan(self, expr: sp.atan) -> str:  # noqa: N802 - sympy hook
        return f"_atan({self._print(expr.args[0])})"

    def _print_Rational(self, expr: sp.Rational) -> str:  # noqa: N802 - sympy hook
        return f"({float(expr)!r})"

    def _print_trigonometric(self, expr: sp.Expr) -> str:
        raise NotImplementedError(f"{expr} should have been replaced by a precomputed sin/cos pair")

    _print_sin = _print_cos = _print_tan = _print_trigonometric


def _replace_trigonometry(expressions: list[sp.Expr]) -> tuple[list[sp.Expr], list[tuple[str, str, sp.Expr]]]:
    """Replace sin(a), cos(a), tan(a) by names of one ``_sincos(a)`` per distinct argument a."""
    atoms = set()
    for expression in expressions:
        atoms |= expression.atoms(sp.sin, sp.cos, sp.tan)
    arguments = sorted({atom.args[0] for atom in atoms}, key=sp.default_sort_key)
    replacements: dict[sp.Expr, sp.Expr] = {}
    pairs = []
    for index, argument in enumerate(arguments):
        sine, cosine = sp.Symbol(f"sin_{index}", real=True), sp.Symbol(f"cos_{index}", real=True)
        replacements[sp.sin(argument)] = sine
        replacements[sp.cos(argument)] = cosine
        replacements[sp.tan(argument)] = sine / cosine
        pairs.append((sine.name, cosine.name, argument))
    replaced = [expression.xreplace(replacements) for expression in expressions]
    for expression in replaced:
        if expression.atoms(sp.sin, sp.cos, sp.tan):
            raise NotImplementedError("nested trigonometric functions are not supported by the batch codegen")
    return replaced, pairs


def function_source(name: str, arguments: tuple[str, ...], outputs: list[sp.Expr], *,
                    prologue: tuple[str, ...] = ()) -> str:
    """Source of ``@njit(inline="always") def name(*arguments): return outputs`` (CSE applied).

    ``prologue`` lines run first (e.g. angle wrapping that rebinds an argument).
    """
    printer = _LanePrinter()
    replaced, pairs = _replace_trigonometry([sp.sympify(output) for output in outputs])
    assignments, reduced = sp.cse(replaced, symbols=sp.numbered_symbols("t"))
    lines = [
        '@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)',
        f"def {name}({', '.join(arguments)}):",
        *(f"    {line}" for line in prologue),
    ]
    lines += [f"    {sine}, {cosine} = _sincos({printer.doprint(argument)})" for sine, cosine, argument in pairs]
    lines += [f"    {symbol} = {printer.doprint(value)}" for symbol, value in assignments]
    lines.append(f"    return {', '.join(printer.doprint(value) for value in reduced)}")
    return "\n".join(lines) + "\n"


def split_parameter_subexpressions(
    expressions: list[sp.Expr], state: tuple[sp.Symbol, ...]
) -> tuple[list[sp.Expr], list[tuple[sp.Symbol, sp.Expr]]]:
    """Replace every maximal subexpression free of the state by a symbol ``q<i>``.

    For a sum or product with some state-free terms, those terms are grouped into one. The
    state-free part depends only on a run's parameters, so the kernel evaluates it once per run
    instead of at every RK4 stage (LLVM cannot hoist it: the parameters are loads from a buffer the
    loop writes to). For the quotient law that is about a third of its operations and most of its
    divisions and square roots.
    """
    state_set = set(state)
    found: dict[sp.Expr, sp.Symbol] = {}

    def name(expression: sp.Expr) -> sp.Expr:
        if expression.is_Atom:
            return expression
        if expression not in found:
            found[expression] = sp.Symbol(f"q{len(found)}", real=True)
        return found[expression]

    def visit(expression):
        if expression.is_Atom or not isinstance(expression, sp.Basic):
            return expression
        if not (expression.free_symbols & state_set):
            return name(expression) if isinstance(expression, sp.Expr) else expression
        arguments = expression.args
        if isinstance(expression, sp.Add):
            # Group the terms by their state-dependent factor: Σ c_i·s → (Σ c_i)·s, one invariant.
            groups: dict[sp.Expr, list[sp.Expr]] = {}
            constants = []
            for term in arguments:
                if not (term.free_symbols & state_set):
                    constants.append(term)
                    continue
                factors = term.args if isinstance(term, sp.Mul) else (term,)
                coefficient = sp.Mul(*(f for f in factors if not (f.free_symbols & state_set)))
                varying = sp.Mul(*(f for f in factors if f.free_symbols & state_set))
                groups.setdefault(varying, []).append(coefficient)
            terms = []
            for varying, coefficients in groups.items():
                coefficient = name(sp.Add(*coefficients))
                visited = visit(varying)
                terms.append(visited if coefficient == 1 else sp.Mul(coefficient, visited, evaluate=False))
            if constants:
                terms.append(name(sp.Add(*constants)))
            return sp.Add(*terms, evaluate=False) if len(terms) > 1 else terms[0]
        if isinstance(expression, sp.Mul):
            fixed = [argument for argument in arguments if not (argument.free_symbols & state_set)]
            varying = [visit(argument) for argument in arguments if argument.free_symbols & state_set]
            if fixed:
                varying.append(name(sp.Mul(*fixed)))
            return sp.Mul(*varying, evaluate=False) if len(varying) > 1 else varying[0]
        return expression.func(*(visit(argument) for argument in arguments))

    reduced = [visit(expression) for expression in expressions]
    return reduced, [(symbol, expression) for expression, symbol in found.items()]


def lane_function_sources(name: str, groups: tuple[tuple[str, tuple[str, ...]], ...], outputs: list[sp.Expr], *,
                          prologue: tuple[str, ...] = ()) -> tuple[str, int]:
    """``name(B, <bases>, derived_base, j, x1, x2, x3, x4)`` and ``<name>_precompute(B, <bases>, derived_base, j)``.

    ``groups`` pairs a base name with its parameter names: parameter i of a group, lane j, is
    ``B[base + i * LANES + j]``. The precompute function writes the state-free subexpressions
    (:func:`split_parameter_subexpressions`) to ``B[derived_base + i * LANES + j]`` once per run,
    and the lane function reads them back. Reading the parameters inside the functions keeps every
    call short: CPython 3.11 compiles calls with more than 30 arguments to ``f(*args)``, which numba
    cannot inline. Returns the sources and the number of derived rows.
    """
    reduced, derived = split_parameter_subexpressions([sp.sympify(output) for output in outputs], notation.STATE)
    bases = tuple(base for base, _ in groups)
    reads = tuple(f"{parameter} = B[{base} + {index} * LANES + j]"
                  for base, parameters in groups for index, parameter in enumerate(parameters))
    derived_reads = tuple(f"{symbol} = B[derived_base + {index} * LANES + j]" for index, (symbol, _) in enumerate(derived))
    lane = function_source(name, ("B", *bases, "derived_base", "j", *_STATE_NAMES), reduced,
                           prologue=(*reads, *derived_reads, *prologue))
    printer = _LanePrinter()
    assignments, values = sp.cse([expression for _, expression in derived], symbols=sp.numbered_symbols("p"))
    lines = [
        '@njit(error_model="numpy", fastmath=_FASTMATH)',
        f"def {name}_precompute(B, {', '.join(bases)}, derived_base, j):",
        *(f"    {line}" for line in reads),
        *(f"    {symbol} = {printer.doprint(value)}" for symbol, value in assignments),
        *(f"    B[derived_base + {index} * LANES + j] = {printer.doprint(value)}" for index, value in enumerate(values)),
        "    return",
    ]
    return lane + "\n\n" + "\n".join(lines) + "\n", len(derived)


# -- the expressions --------------------------------------------------------------------------------


def plant_terms() -> list[sp.Expr]:
    """[f3, f4, g3, g4] of the derived plant (damping included), in x1…x4 and the physical parameters."""
    from qtoolkit.model import derivation

    symbolic = derivation.derive_physical()
    return [symbolic.f[2], symbolic.f[3], symbolic.g[2], symbolic.g[3]]


def quotient_law(angles: str) -> sp.Expr:
    """u(x; k, c, g_design) on the treatment's ζ branch, the design g renamed ``g_design``."""
    from qtoolkit.method.backward import law_expression

    return law_expression(angles).xreplace({notation.g: sp.Symbol("g_design", positive=True)})


def spong_law() -> sp.Expr:
    r"""The Spong law of :mod:`qtoolkit.control.spong` as one expression in paper x and :data:`SPONG_PARAMETER_NAMES`.

    Drake's θ = (x1 + π, x2, x3, x4); θ̄ wraps θ1 to [0, 2π) and θ2 to [−π, π) by Drake's
    floor formula; d = θ̄ − θ°; the LQR branch −K d where dᵀ S d < threshold, else
    (a2 b1 + y)/a3 + b2 − k_e (E − E_up) θ̇2 with y = −k_p θ2 − k_d θ̇2 (raw θ2),
    [a1 a2; a2 a3] = M⁻¹ and b = h + φ + B q̇ of the design model; saturated to ±torque_bound.
    """
    from qtoolkit.model import derivation

    names = {name: sp.Symbol(name, real=True) for name in SPONG_PARAMETER_NAMES}
    design = {symbol: sp.Symbol(f"{symbol.name}_design", positive=True) for symbol in derivation.PHYSICAL_PARAMETERS}
    model = derivation.derive_physical()
    x1, x2, x3, x4 = notation.STATE
    two_pi = 2 * sp.pi
    theta1 = x1 + sp.pi
    wrapped_theta1 = theta1 - two_pi * sp.floor(theta1 / two_pi)
    wrapped_theta2 = x2 - two_pi * sp.floor((x2 + sp.pi) / two_pi)
    deviation = [wrapped_theta1 - sp.pi, wrapped_theta2, x3, x4]
    cost = sum(deviation[i] * names[f"S{i + 1}{j + 1}"] * deviation[j] for i in range(4) for j in range(4))
    lqr = -sum(names[f"K{i + 1}"] * deviation[i] for i in range(4))

    mass = model.mass_matrix.xreplace(design)
    determinant = mass[0, 0] * mass[1, 1] - mass[0, 1] * mass[1, 0]
    a2 = -mass[0, 1] / determinant
    a3 = mass[0, 0] / determinant
    bias = (model.bias + model.gravity + model.damping).xreplace(design)
    elbow_acceleration = -names["k_p"] * x2 - names["k_d"] * x4
    feedback_linearisation = (a2 * bias[0] + elbow_acceleration) / a3 + bias[1]
    energy = (model.kinetic_energy + model.potential_energy).xreplace(design)
    upright_energy = energy.subs({x1: 0, x2: 0, x3: 0, x4: 0})
    pumping = -names["k_e"] * (energy - upright_energy) * x4
    unsaturated = sp.Piecewise((lqr, cost < names["balancing_threshold"]), (feedback_linearisation + pumping, True))
    bound = names["torque_bound"]
    return sp.Piecewise((bound, unsaturated > bound), (-bound, unsaturated < -bound), (unsaturated, True))


# -- the module -------------------------------------------------------------------------------------


def _exact_constants_source() -> str:
    """π/2 in three parts (Cody–Waite) and the Taylor polynomials, from exact arithmetic."""
    import mpmath

    with mpmath.workdps(60):
        half_pi = mpmath.pi / 2

        def head(value, bits: int) -> float:
            mantissa, exponent = mpmath.frexp(value)
            return float(mpmath.ldexp(mpmath.floor(mpmath.ldexp(mantissa, bits)), exponent - bits))

        high = head(half_pi, CODY_WAITE_PART_BITS)
        middle = head(half_pi - high, CODY_WAITE_PART_BITS)
        low = float(half_pi - high - middle)
        limit = mpmath.mpf(2) ** -SERIES_TRUNCATION_BITS
        quarter_pi = mpmath.pi / 4
        sixteenth_tan = mpmath.tan(mpmath.pi / 16)

        def count(error) -> int:
            terms = 1
            while error(terms) > limit:
                terms += 1
            return terms

        sine_terms = count(lambda n: quarter_pi ** (2 * n) / mpmath.factorial(2 * n + 1))
        cosine_terms = count(lambda n: quarter_pi ** (2 * n) / mpmath.factorial(2 * n))
        atan_terms = count(lambda n: sixteenth_tan ** (2 * n) / (2 * n + 1))
        sine = [float(mpmath.mpf(-1) ** n / mpmath.factorial(2 * n + 1)) for n in range(sine_terms)]
        cosine = [float(mpmath.mpf(-1) ** n / mpmath.factorial(2 * n)) for n in range(cosine_terms)]
        arctangent = [float(mpmath.mpf(-1) ** n / (2 * n + 1)) for n in range(atan_terms)]
        two_over_pi = float(2 / mpmath.pi)
        pi_over_2 = float(half_pi)
        # The atan's octants: |t| > tan((2k − 1)π/16) selects k (1…4), whose reduction uses kπ/8.
        octants = [f"_ATAN_BOUND_{k} = {float(mpmath.tan((2 * k - 1) * mpmath.pi / 16))!r}" for k in range(1, 5)]
        octants += [f"_ATAN_OFFSET_{k} = {float(k * mpmath.pi / 8)!r}" for k in range(1, 5)]
        octants += [f"_ATAN_SIN_{k} = {float(mpmath.sin(k * mpmath.pi / 8))!r}" for k in range(1, 4)]
        octants += [f"_ATAN_COS_{k} = {float(mpmath.cos(k * mpmath.pi / 8))!r}" for k in range(1, 4)]

    def horner(variable: str, coefficients: list[float]) -> str:
        text = repr(coefficients[-1])
        for coefficient in reversed(coefficients[:-1]):
            text = f"({coefficient!r} + {variable}*{text})"
        return text

    lines = [f"_HALF_PI_HIGH = {high!r}", f"_HALF_PI_MIDDLE = {middle!r}", f"_HALF_PI_LOW = {low!r}",
             f"_TWO_OVER_PI = {two_over_pi!r}", f"_HALF_PI = {pi_over_2!r}", *octants, ""]
    for signature, comment, body in (
        ("_sine_series(r, r2)", f"Σ (−1)ⁿ r²ⁿ⁺¹/(2n+1)!, {sine_terms} terms", f"r*{horner('r2', sine)}"),
        ("_cosine_series(r2)", f"Σ (−1)ⁿ r²ⁿ/(2n)!, {cosine_terms} terms", horner("r2", cosine)),
        ("_arctangent_series(a, a2)", f"Σ (−1)ⁿ a²ⁿ⁺¹/(2n+1), {atan_terms} terms (|a| ≤ tan(π/16))",
         f"a*{horner('a2', arctangent)}"),
    ):
        lines += ['@njit(inline="always", error_model="numpy", fastmath=_FASTMATH)', f"def {signature}:",
                  f"    # {comment}", f"    return {body}", ""]
    return "\n".join(lines)


def generate_module_source(family: str, *, lanes: int = LANES) -> str:
    """The complete source of a family's module for ``lanes`` lanes: constants, generated functions, the kernel."""
    check_family(family)
    _check_lanes(lanes)
    controller_names, plant_names = controller_parameter_names(family), plant_parameter_names(family)
    custom = _EXPRESSION_KERNELS.get(family)
    if custom is not None:
        controller, plant = custom.internal_expressions()
        controller_reads = tuple(f"controller_parameter_{index}" for index in range(len(controller_names)))
        plant_reads = tuple(f"plant_parameter_{index}" for index in range(len(plant_names)))
        wrap, description = tuple(custom.angles), custom.label
    else:
        controller = spong_law() if family == "spong" else quotient_law(family.removeprefix("quotient_"))
        plant = plant_terms()
        controller_reads, plant_reads = controller_names, plant_names
        wrap, description = (True, True), f"the {family!r} family"
    prologue = ("x1 = _wrap_angle(x1)", "x2 = _wrap_angle(x2)") if family == "quotient_wrapped" else ()
    controller_group, plant_group = (("controller_base", controller_reads),), (("plant_base", plant_reads),)
    controller_source, controller_derived = lane_function_sources(
        "controller_torque_lane", controller_group, [controller], prologue=prologue)
    plant_source, plant_derived = lane_function_sources("plant_terms_lane", plant_group, plant)
    # Continuous control evaluates law and plant at the same stage state: one function shares their
    # sines, cosines and inertia terms (for the wrapped family the plant, 2π-periodic in x1 and x2,
    # then sees the wrapped angles too).
    fused_source, fused_derived = lane_function_sources(
        "closed_loop_lane", controller_group + plant_group, [controller, *plant], prologue=prologue)
    header = [
        f'"""Generated by qtoolkit.studies.batch.codegen for {description}; do not edit (regenerated',
        'when any source it depends on changes)."""',
        "import math",
        "",
        "import numpy as np",
        "from numba import njit, types",
        "from numba.extending import intrinsic",
        "",
        f"FAMILY = {family!r}",
        f"LANES = {lanes}",
        # Sorted, so that the generated text is the same in every process (a set's order is not).
        "FASTMATH = {" + ", ".join(repr(flag) for flag in sorted(KERNEL_FASTMATH)) + "}",
        "_FASTMATH = FASTMATH",
        f"CONTROLLER_PARAMETER_COUNT = {len(controller_names)}",
        f"PLANT_PARAMETER_COUNT = {len(plant_names)}",
        f"CONTROLLER_DERIVED_COUNT = {max(controller_derived, 1)}",
        f"PLANT_DERIVED_COUNT = {max(plant_derived, 1)}",
        f"FUSED_DERIVED_COUNT = {max(fused_derived, 1)}",
        f"CONTROLLER_PARAMETER_NAMES = {controller_names!r}",
        f"PLANT_PARAMETER_NAMES = {plant_names!r}",
        "# Whether x1, x2 are angles (taken modulo 2π in the ball test).",
        f"WRAP_X1 = {bool(wrap[0])!r}",
        f"WRAP_X2 = {bool(wrap[1])!r}",
        "",
    ]
    return "\n\n".join(["\n".join(header), _exact_constants_source(), _read_template_part("helpers"), controller_source,
                        plant_source, fused_source, _read_template_part("kernel")])


def _read_template_part(part: str) -> str:
    """The template's section between ``# <part> begins`` and ``# <part> ends`` markers."""
    text = (_THIS_DIRECTORY / "kernel_template.py").read_text(encoding="utf-8")
    begin, end = f"# ---- {part} begins ----", f"# ---- {part} ends ----"
    start = text.index(begin) + len(begin)
    return text[start : text.index(end)].strip("\n") + "\n"


def cache_directory() -> Path:
    """Where generated modules and numba's machine code live (created on demand).

    ``$QTOOLKIT_CACHE_DIR/batch`` when that is set (the variable that moves the derivation cache,
    :func:`qtoolkit.model.cache.cache_directory`, moves this one too); else inside the active
    virtual environment (``<venv>/var/cache/qtoolkit-batch``) when Python runs in one, else
    ``$XDG_CACHE_HOME/qtoolkit/batch`` (default ``~/.cache``); never the repository.
    """
    configured = os.environ.get("QTOOLKIT_CACHE_DIR")
    if configured:
        return Path(configured) / "batch"
    if sys.prefix != sys.base_prefix:
        return Path(sys.prefix) / "var" / "cache" / "qtoolkit-batch"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "qtoolkit" / "batch"


@lru_cache(maxsize=1)
def host_lanes() -> int:
    """The lane count for the CPU running this process: :data:`AVX512_LANES` when LLVM reports
    ``avx512f`` among the host's features (what numba compiles for), else :data:`LANES`."""
    import llvmlite.binding

    features = llvmlite.binding.get_host_cpu_features()
    return AVX512_LANES if features.get("avx512f", False) else LANES


def host_vector_features() -> tuple[str, ...]:
    """The host's vector instruction sets numba compiles for (LLVM's host features that are set)."""
    import llvmlite.binding

    features = llvmlite.binding.get_host_cpu_features()
    wanted = ("sse4.2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl")
    return tuple(name for name in wanted if features.get(name, False))


def _check_lanes(lanes: int) -> None:
    if lanes not in LANE_CHOICES:
        raise InputError(f"lanes must be one of {', '.join(map(str, LANE_CHOICES))}, got {lanes!r}")


def cache_key(family: str, *, lanes: int = LANES) -> str:
    """Hash of every input of the generated module: sources, library versions, lanes, family."""
    import llvmlite
    import numba
    import numpy

    digest = hashlib.sha256()
    for path in _SOURCES:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    custom = _EXPRESSION_KERNELS.get(family)
    if custom is not None:  # the family's name is its expressions' hash, but say so explicitly
        digest.update(custom.digest.encode())
    for text in (family, str(lanes), numba.__version__, llvmlite.__version__, sp.__version__, numpy.__version__,
                 sys.version):
        digest.update(text.encode())
    return digest.hexdigest()[:16]


_LOCK = threading.Lock()


def _module_name(family: str, lanes: int) -> str:
    return f"qtoolkit_batch_{family}_{lanes}lanes_{cache_key(family, lanes=lanes)}"


def _remove_other_generations(directory: Path, family: str, *, keep: str, lanes: int) -> None:
    """Delete modules (and their numba caches) of the family generated from older sources (for
    the same lane count, or named before lane counts were part of the name)."""
    prefix = f"qtoolkit_batch_{family}_"
    other_widths = tuple(f"{prefix}{width}lanes_" for width in LANE_CHOICES if width != lanes)
    for old in directory.glob(f"{prefix}*.py"):
        if old.stem != keep and not old.stem.startswith(other_widths):
            for cached in (directory / "__pycache__").glob(f"{old.stem}.*"):
                cached.unlink(missing_ok=True)
            old.unlink(missing_ok=True)


def _module_files(directory: Path, module_name: str) -> list[Path]:
    """The module's source and every cache file numba wrote for it."""
    return [directory / f"{module_name}.py", *sorted((directory / "__pycache__").glob(f"{module_name}.*"))]


def _remove_module(directory: Path, module_name: str) -> None:
    for item in (*_module_files(directory, module_name), directory / f"{module_name}.manifest"):
        item.unlink(missing_ok=True)


def _manifest_text(directory: Path, module_name: str, key: bytes) -> str:
    lines = [f"{item.relative_to(directory).as_posix()} {sign(key, module_name, item.read_bytes()).hex()}"
             for item in _module_files(directory, module_name) if item.exists()]
    body = "\n".join(lines)
    return body + f"\nmanifest {sign(key, module_name, body.encode()).hex()}\n"


def _write_manifest(directory: Path, module_name: str, key: bytes) -> None:
    """Tag the module's files (written by this process and its compiling child) for later runs."""
    handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{module_name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="ascii") as stream:
            stream.write(_manifest_text(directory, module_name, key))
        os.replace(temporary, directory / f"{module_name}.manifest")
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def _verified(directory: Path, module_name: str, key: bytes) -> bool:
    """Whether the manifest is ours and every file of the module is listed in it with its tag."""
    try:
        *lines, last = (directory / f"{module_name}.manifest").read_text(encoding="ascii").strip().split("\n")
        label, manifest_tag = last.split(" ")
        if label != "manifest" or not verify(key, module_name, "\n".join(lines).encode(), bytes.fromhex(manifest_tag)):
            return False
        tags = dict(line.split(" ") for line in lines)
        for item in _module_files(directory, module_name):
            tag = tags.get(item.relative_to(directory).as_posix())
            if tag is None or not verify(key, module_name, item.read_bytes(), bytes.fromhex(tag)):
                return False
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return True


#: Expression families (one per derivation file and target) kept in the cache, the most recently
#: built ones; older ones are deleted when a new one is built (each is ~0.3 MB with numba's code).
KEPT_EXPRESSION_FAMILIES = 16


def _prune_expression_families(directory: Path, *, keep: str) -> None:
    modules = sorted(directory.glob(f"qtoolkit_batch_{EXPRESSION_FAMILY_PREFIX}*.py"),
                     key=lambda item: item.stat().st_mtime, reverse=True)
    for old in [item for item in modules if item.stem != keep][KEPT_EXPRESSION_FAMILIES - 1:]:
        _remove_module(directory, old.stem)


@lru_cache(maxsize=1)
def _private_directory() -> Path:
    """A folder of this process only (mode 0700, removed at exit), for when the cache may not be used."""
    import atexit
    import shutil

    folder = Path(tempfile.mkdtemp(prefix="qtoolkit-batch-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


@lru_cache(maxsize=None)
def _load(family: str, lanes: int) -> ModuleType:
    """Generate, compile (in a child) and import a family's module, from the cache when its files
    verify (:mod:`qtoolkit.core.cache_integrity`): a module or numba file this installation did
    not write is never imported; the module is then discarded, with one warning, and rebuilt."""
    directory, key = cache_directory(), installation_key()
    if key is None or not safe_directory(directory):
        directory, key = _private_directory(), None
    module_name = _module_name(family, lanes)
    path = directory / f"{module_name}.py"
    # Another process may be building the same module (a cold cache under a parallel test run): it
    # would otherwise find this one's files unverified, half-written, and delete them.
    with exclusive_lock(directory / f".{module_name}.lock"):
        existing = _module_files(directory, module_name)
        if any(item.exists() for item in existing) and (key is None or not _verified(directory, module_name, key)):
            if path.exists() and key is not None:
                warn_once(f"discarded the cached {family} batch kernel: not written by this installation or damaged "
                          "(its authentication tags do not match); rebuilding it")
            _remove_module(directory, module_name)
        if not path.exists():
            _remove_other_generations(directory, family, keep=module_name, lanes=lanes)
            if family in _EXPRESSION_KERNELS:
                _prune_expression_families(directory, keep=module_name)
            source = generate_module_source(family, lanes=lanes)
            # Atomic, and never replacing an existing file: numba invalidates its cache on a new mtime.
            handle, temporary = tempfile.mkstemp(dir=directory, prefix=f".{module_name}.", suffix=".tmp")
            try:
                with os.fdopen(handle, "w", encoding="utf-8") as stream:
                    stream.write(source)
                try:
                    os.link(temporary, path)
                except FileExistsError:
                    pass
                except OSError:  # a file system without hard links
                    if not path.exists():
                        os.replace(temporary, path)
            finally:
                if os.path.exists(temporary):
                    os.unlink(temporary)
        if not os.environ.get(_COMPILING_CHILD) and not _numba_index_exists(directory, module_name):
            _compile_in_a_child(path, module_name, family)
        if key is not None:
            _write_manifest(directory, module_name, key)
    return load_module_file(path, module_name)


#: Set in the child process that compiles a family's kernels (see :func:`_compile_in_a_child`).
_COMPILING_CHILD = "QTOOLKIT_BATCH_COMPILING_CHILD"


def _numba_index_exists(directory: Path, module_name: str) -> bool:
    """Whether numba has cached the compiled ``simulate_runs`` of the module."""
    return any((directory / "__pycache__").glob(f"{module_name}.simulate_runs-*.nbi"))


def _compile_in_a_child(path: Path, module_name: str, family: str) -> None:
    """Compile the module's kernels in a child process, which writes numba's cache.

    numba optimises freshly compiled code and the code it loads from its cache differently, and
    the two can differ in the last bit of a step; a chaotic run (the Spong swing-up over 30 s)
    amplifies that into another verdict. Compiled in a child, every process runs the cache-loaded
    code, so the same inputs give the same bits whether the cache was cold or warm. The child
    loads the generated file by path, so expression families (which only this process has
    registered) compile the same way as the named ones.

    The child never outlives this process (:func:`qtoolkit.core.processes.die_with_parent`, first
    thing in the child rather than in a ``preexec_fn``, which is unsafe in a process with threads).
    An exception here (Ctrl-C, SIGTERM) kills it too (``subprocess.run``).
    """
    import signal
    import subprocess

    child_code = (
        "import sys\n"
        "from qtoolkit.core.processes import die_with_parent\n"
        "die_with_parent(int(sys.argv[3]))\n"
        "from qtoolkit.studies.batch.simulator import compile_module_file\n"
        "compile_module_file(sys.argv[1], sys.argv[2])\n"
    )
    environment = dict(os.environ, **{_COMPILING_CHILD: "1"})
    completed = subprocess.run(
        [sys.executable, "-c", child_code, str(path), module_name, str(os.getpid())],
        env=environment, capture_output=True, text=True, check=False,
    )
    if completed.returncode < 0:
        try:
            ended_by = signal.Signals(-completed.returncode).name
        except ValueError:
            ended_by = f"signal {-completed.returncode}"
        raise ComputationFailed(f"compiling the {family} batch kernel failed: the compiling process was ended by "
                                f"{ended_by}")
    if completed.returncode != 0:
        lines = (completed.stderr.strip() or "no message").splitlines()
        raise ComputationFailed(f"compiling the {family} batch kernel failed: {lines[-1]}")


def load_module_file(path: str | Path, module_name: str) -> ModuleType:
    """Import a generated module from its file under its own name (how numba finds its cache).

    The source is compiled from the file's text, never from a ``.pyc`` (which Python would take
    from ``__pycache__`` unverified)."""
    import types

    path = Path(path)
    module = types.ModuleType(module_name)
    module.__file__ = str(path)
    sys.modules[module_name] = module
    exec(compile(path.read_bytes(), str(path), "exec"), module.__dict__)  # noqa: S102 - our generated, verified source
    return module


def kernel_module(family: str, *, lanes: int | None = None) -> ModuleType:
    """The compiled module of a controller family for ``lanes`` lanes (default :func:`host_lanes`),
    generated and cached on first use.

    The module provides ``simulate_runs`` and ``closed_loop_rates_many`` (see
    :mod:`qtoolkit.studies.batch.kernel_template`), and its inlined building blocks (``_sincos``,
    ``_atan``, ``_wrap_angle``, ``_normal``) for tests to compile against.
    """
    check_family(family)
    lanes = host_lanes() if lanes is None else lanes
    _check_lanes(lanes)
    with _LOCK:
        return _load(family, lanes)

r"""A derivation file's claims, checked on the robot: equilibria, eigenvalues, involutivity, runs.

Claims are about the *robot* under the file's controller, so they are judged on the truth — the
engines (Pinocchio for values and Jacobians, a Drake diagram for runs and ``Linearize``) and, for
the kinds, the toolkit's exact symbolic model — never on the file's own equations, which the model
check may have found wrong. Where the file's own equations would answer differently, the claim
says so (a qualification). States are in the file's coordinates x = (q, v).

``equilibrium``
    the residual ẋ(x*, u) (u = 0 unless given) and the eigenvalues of the linearisation at x*,
    exact (kinds) or by central differences, classified as the paper's equilibria are
    (:func:`qtoolkit.model.stability.classify_stability`); ``stable`` is compared with the class.
``eigenvalues``
    of the closed loop linearised at ``at``, three ways: exact (the characteristic polynomial of
    the symbolic Jacobian, its rational roots exactly, multiplicities and Jordan blocks), Drake
    ``Linearize`` of the closed-loop diagram, central differences of the Pinocchio closed loop. A
    repeated eigenvalue is compared with the tolerance its sensitivity allows (a Jordan block of
    size m moves like ε^(1/m)). When the claim fails and the law is linear in its gains, the gains
    that would make it true are solved for.
``involutive`` / ``feedback_linearizable``
    Δ_k = span{g, ad_f g, …, ad_f^k g} by the exact engine on the file's own f and g and by the
    numeric jet engine on the robot's URDF (:mod:`qtoolkit.lie.brackets`).
``reaches``
    a run in a Drake diagram (:mod:`qtoolkit.sim.derivation_closed_loop`), cross-validated by
    scipy on the Pinocchio closed loop; figures over every integrator step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from qtoolkit.core import notation
from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import central_difference_jacobian, decimal_rational
from qtoolkit.derivations.claims import claims_of, controller_of
from qtoolkit.model.stability import CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE, EXACT_JACOBIAN_TOLERANCE, classify_stability

__all__ = [
    "EIGENVALUE_RELATIVE_TOLERANCE", "EQUILIBRIUM_TOLERANCE", "FINITE_DIFFERENCE_STEP", "ClaimLoop", "ClaimResult",
    "REACHES_INTEGRATOR", "REACHES_INTEGRATOR_NONSMOOTH", "SAMPLE_TIME_ROUNDING", "angle_coordinates", "check_claims",
    "claim_run", "distance_to", "reaches_integrator", "run_spec", "stays_within",
]

#: An equilibrium's residual |ẋ| must be at most this [rad/s², m/s², or rad/s] (rounding of
#: the engines is ~1e-13 at the states claims name).
EQUILIBRIUM_TOLERANCE = 1e-9
#: Step of the central differences of the closed loop, relative to max(1, |x_j|): truncation
#: ~h² ≈ 1e-12 and rounding ~1e-16/h ≈ 1e-10, both far below the tolerances they serve.
FINITE_DIFFERENCE_STEP = 1e-6
#: A computed simple eigenvalue matches a claimed one within this, relative to max(1, |λ|), unless
#: the claim gives its own ``tolerance`` (claims are typed in decimals).
EIGENVALUE_RELATIVE_TOLERANCE = 1e-6
#: States sampled for the numeric involutivity engine (seeded by the check's seed).
INVOLUTIVITY_SAMPLES = 12


@dataclass
class ClaimResult:
    """One claim's verdict: ``holds``, ``fails`` or ``holds with qualification``."""

    id: str
    kind: str
    verdict: str
    reason: str
    evidence: dict[str, object] = field(default_factory=dict)
    diverged: bool = False
    statement: str = ""

    def to_dict(self) -> dict[str, object]:
        return {"id": self.id, "kind": self.kind, "statement": self.statement, "verdict": self.verdict,
                "reason": self.reason, "evidence": self.evidence, "diverged": self.diverged}


# -- the closed loop, numerically and symbolically ------------------------------------------------


class ClaimLoop:
    """The robot's dynamics in the file's coordinates, with the file's controller when it has one
    (also what ``qtoolkit check FILE --doa`` builds its batch kernel and its Drake sample runs from)."""

    def __init__(self, derivation, context) -> None:
        from qtoolkit.robots.joint_space import create_engines

        self.derivation, self.context = derivation, context
        self.n = derivation.n
        self.engine = create_engines(context.robot, ("pinocchio",))["pinocchio"]
        self.map = context.joint_map.numeric
        self.controller = controller_of(derivation)
        self.control_expression = None if self.controller is None else self._control_expression()
        self._control = None
        #: Results several claims share (the Lie distributions), by key.
        self.cache: dict[object, object] = {}

    def _values(self, *, gains: bool = True) -> dict[sp.Symbol, sp.Expr]:
        derivation = self.derivation
        values = dict(derivation.parameter_rationals())
        if self.controller is not None and gains:
            values.update({self.controller.gain_symbols[name]: decimal_rational(value)
                           for name, value in self.controller.gains.items()})
        return values

    def _control_expression(self) -> sp.Expr | None:
        if self.controller.form != "expression":
            return None
        expression = self.derivation.expanded(self.controller.expression.expr)
        return sp.sympify(expression).xreplace(self._values())

    def builtin(self):
        """The builtin law's ControllerSpec (:func:`qtoolkit.control.registry.make_controller`),
        designed on the file's parameters, for an acrobot whose joint angles are the paper's x."""
        from qtoolkit.control.registry import ControllerChoice, make_controller
        from qtoolkit.core.params import AcrobotParams
        from qtoolkit.derivations.kinds import kind_field_values

        controller = self.controller
        if self.context.kind != "acrobot":
            raise InputError(f"{self.derivation.label}: controller.builtin: {controller.builtin!r} is the acrobot's; "
                             f"the robot is {self.context.kind or 'not one of the kinds'}")
        params = AcrobotParams(**kind_field_values("acrobot", self.derivation.parameters))
        if controller.builtin == "quotient":
            gains = tuple(controller.gains[name] for name in ("k1", "k2", "k3", "k4")) if controller.gains else None
            choice = (ControllerChoice.quotient(controller.options["angles"], gains) if gains
                      else ControllerChoice.quotient(controller.options["angles"]))
        else:
            choice = ControllerChoice.spong()
        return make_controller(choice, params), params, choice

    def builtin_control(self):
        """u(q, v) of the builtin law in the file's coordinates (the acrobot's joints are the paper's x)."""
        spec, _, _ = self.builtin()
        sigma = self.context.sigma

        def control(q: np.ndarray, v: np.ndarray) -> float:
            q_joint, v_joint = self.map.derivation_to_joint(np.asarray(q)[None, :], np.asarray(v)[None, :])
            return sigma * float(spec.scalar_torque_paper(*q_joint[0], *v_joint[0]))

        return control

    def builtin_expression(self) -> sp.Expr:
        """u(q, v) of the builtin law in the file's coordinates as one sympy expression with numbers:
        σ u(x) of the law's own expression (``law_in_paper_x``) at x = (A q + o, A v), the joint map
        written out (the acrobot's joints are the paper's x), so that Drake evaluates it in C++."""
        spec, _, _ = self.builtin()
        a, offset = self.map.a, self.map.offset

        def number(value: float) -> sp.Expr:
            return sp.Integer(int(value)) if float(value).is_integer() else sp.Float(float(value), precision=53)

        q, v = self.derivation.q, self.derivation.v
        joints = [sum((number(a[row, column]) * q[column] for column in range(self.n)), number(offset[row]))
                  for row in range(self.n)]
        rates = [sum((number(a[row, column]) * v[column] for column in range(self.n)), sp.Integer(0))
                 for row in range(self.n)]
        law = spec.law_in_paper_x()
        return number(self.context.sigma) * law.xreplace(dict(zip(notation.STATE, [*joints, *rates])))

    def use_python_control(self, law) -> None:
        """Evaluate u through the (imported) python law ``law(q, v)``."""
        self._control = lambda *state: law(np.array(state[: self.n]), np.array(state[self.n:]))

    def control(self, x: np.ndarray) -> float:
        """u(x) of the file's controller (expression, builtin, or an imported python law)."""
        if self._control is not None and self.control_expression is None:
            return float(self._control(*np.asarray(x, dtype=float)))
        if self.control_expression is None:
            if self.controller is not None and self.controller.form == "builtin":
                if self._control is None:
                    law = self.builtin_control()
                    self._control = lambda *state: law(np.array(state[: self.n]), np.array(state[self.n:]))
                return float(self._control(*np.asarray(x, dtype=float)))
            raise InputError(f"{self.derivation.label}: controller: a python law is evaluated only in runs")
        if self._control is None:
            from qtoolkit.model.codegen import compile_plain

            self._control = compile_plain((*self.derivation.q, *self.derivation.v), self.control_expression, backend="math")
        return float(self._control(*np.asarray(x, dtype=float)))

    def rates(self, x: np.ndarray, u: float) -> np.ndarray:
        """ẋ = (v, q̈) of the robot at x with input u, in the file's coordinates."""
        x = np.asarray(x, dtype=float)
        q, v = x[: self.n], x[self.n:]
        q_joint, v_joint = self.map.derivation_to_joint(q[None, :], v[None, :])
        tau = np.zeros((1, self.n))
        tau[0, self.context.robot.actuated] = self.context.sigma * u
        (row,) = self.engine.evaluate(q_joint, v_joint, tau)
        return np.concatenate([v, self.map.inverse @ row[3]])

    def closed_loop_rates(self, x: np.ndarray) -> np.ndarray:
        return self.rates(x, self.control(x))

    def symbolic_rates(self, u: sp.Expr, *, gains: bool = True) -> sp.Matrix | None:
        """(v, q̈) of the symbolic reference with input ``u`` (exact parameters; the gains' values
        too unless ``gains`` is false), or None."""
        symbolic = self.context.symbolic
        if symbolic is None:
            return None
        accelerations = symbolic.groups["accelerations"].xreplace({self.derivation.u: u})
        return sp.Matrix([*self.derivation.v, *accelerations]).xreplace(self._values(gains=gains))


def _exact_state(values) -> list[sp.Expr]:
    """Claimed numbers as exact numbers: multiples of π recognised (3.141592653589793 → π)."""
    return [sp.nsimplify(float(value), [sp.pi], tolerance=1e-15) for value in values]


def _jacobian_exact(loop: ClaimLoop, rates: sp.Matrix, at) -> np.ndarray | None:
    states = (*loop.derivation.q, *loop.derivation.v)
    point = dict(zip(states, _exact_state(at)))
    matrix = rates.jacobian(sp.Matrix(states)).xreplace(point)
    matrix = matrix.applyfunc(lambda entry: sp.nsimplify(sp.simplify(entry)) if entry.free_symbols == set() else entry)
    if matrix.free_symbols:
        return None
    return matrix


def _central_jacobian(function, at) -> np.ndarray:
    return central_difference_jacobian(function, np.asarray(at, dtype=float), step=FINITE_DIFFERENCE_STEP, relative=True)


# -- equilibria -------------------------------------------------------------------------------------


def _equilibrium(loop: ClaimLoop, claim) -> ClaimResult:
    state = np.asarray(claim.fields["state"], dtype=float)
    u = float(claim.fields.get("u", 0.0))
    residual = loop.rates(state, u)
    size = float(np.max(np.abs(residual)))
    is_equilibrium = size <= EQUILIBRIUM_TOLERANCE
    exact = None
    rates = loop.symbolic_rates(sp.nsimplify(u))
    if rates is not None:
        exact = _jacobian_exact(loop, rates, state)
    if exact is not None:
        jacobian, tolerance, method = np.array(exact, dtype=float), EXACT_JACOBIAN_TOLERANCE, "exact (symbolic model)"
    else:
        jacobian = _central_jacobian(lambda x: loop.rates(x, u), state)
        tolerance, method = CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE, "central differences (Pinocchio)"
    eigenvalues = np.linalg.eigvals(jacobian)
    hessian = None
    if u == 0.0:
        hessian = np.linalg.eigvalsh(_potential_hessian(loop, state))
    stability = classify_stability(eigenvalues, tolerance=tolerance, potential_hessian_eigenvalues=hessian)
    evidence = {"residual_max_abs": size, "residual": residual.tolist(), "u": u, "eigenvalues": _complex_list(eigenvalues),
                "jacobian_method": method, "stability": stability, "tolerance": EQUILIBRIUM_TOLERANCE}
    claimed_stable = claim.fields.get("stable")
    if not is_equilibrium:
        return ClaimResult(claim.id, claim.kind, "fails", f"not an equilibrium: |ẋ| = {size:.3g} at the state", evidence)
    if claimed_stable is None:
        return ClaimResult(claim.id, claim.kind, "holds", f"an equilibrium (|ẋ| = {size:.1e}); {stability}", evidence)
    stable = stability in ("asymptotically stable", "stable (not asymptotically)")
    if stability == "undetermined":
        return ClaimResult(claim.id, claim.kind, "holds with qualification",
                           "an equilibrium; its linearisation cannot decide stability (eigenvalues on the imaginary axis)",
                           evidence)
    if stable == bool(claimed_stable):
        return ClaimResult(claim.id, claim.kind, "holds", f"an equilibrium, {stability}", evidence)
    return ClaimResult(claim.id, claim.kind, "fails",
                       f"an equilibrium, but {stability}, not {'stable' if claimed_stable else 'unstable'}", evidence)


def _potential_hessian(loop: ClaimLoop, state: np.ndarray) -> np.ndarray:
    """∂²V/∂q² in the file's coordinates: central differences of the engine's ∂V/∂q."""
    n = loop.n
    a = loop.map.a

    def gravity(q):
        q_joint, _ = loop.map.derivation_to_joint(q[None, :], np.zeros((1, n)))
        (row,) = loop.engine.evaluate(q_joint, np.zeros((1, n)), np.zeros((1, n)))
        return a.T @ row[2]

    return 0.5 * (lambda h: h + h.T)(_central_jacobian(gravity, state[:n]))


def _complex_list(values) -> list[list[float]]:
    return [[float(np.real(value)), float(np.imag(value))] for value in values]


# -- eigenvalues -----------------------------------------------------------------------------------


def _claimed_eigenvalues(values) -> np.ndarray:
    out = []
    for value in values:
        if isinstance(value, (list, tuple)):
            out.append(complex(float(value[0]), float(value[1])))
        else:
            out.append(complex(value))
    return np.array(out, dtype=complex)


def _exact_spectrum(matrix: sp.Matrix) -> dict[str, object]:
    """Characteristic polynomial, its exact roots where they are rational (or of a quadratic
    factor), multiplicities and Jordan block sizes."""
    s = sp.Symbol("s")
    polynomial = sp.Poly(matrix.charpoly(s).as_expr(), s)
    roots: list[tuple[sp.Expr, int]] = []
    leftover = []
    for factor, power in sp.factor_list(polynomial.as_expr())[1]:
        factor_poly = sp.Poly(factor, s)
        if factor_poly.degree() <= 2:
            for root in sp.roots(factor_poly, s):
                roots.append((sp.nsimplify(root), power))
        else:
            leftover.append((factor_poly, power))
    numeric = [complex(sp.N(root, 30)) for root, power in roots for _ in range(power)]
    for factor_poly, power in leftover:
        numeric += [complex(root) for root in factor_poly.nroots(n=30) for _ in range(power)]
    jordan = {}
    size = matrix.shape[0]
    for root, power in roots:
        geometric = size - (matrix - root * sp.eye(size)).rank()
        jordan[sp.sstr(root)] = {"algebraic": power, "geometric": int(geometric)}
    factored = sp.factor(polynomial.as_expr())
    return {"characteristic_polynomial": sp.sstr(factored), "characteristic_polynomial_latex": sp.latex(factored),
            "values": numeric, "jordan": jordan,
            "exact_roots": {sp.sstr(root): power for root, power in roots}}


def _match(computed: np.ndarray, claimed: np.ndarray, matrix: np.ndarray, perturbation: float,
           tolerance: float = EIGENVALUE_RELATIVE_TOLERANCE) -> tuple[bool, float]:
    """Greedy matching of two multisets: each claimed λ to the nearest unused computed one, within
    the tolerance its multiplicity allows (a cluster of m moves like (perturbation)^(1/m))."""
    unused = list(computed)
    worst_excess = 0.0
    for value in sorted(claimed, key=lambda item: (item.real, item.imag)):
        if not unused:
            return False, math.inf
        distances = [abs(value - other) for other in unused]
        index = int(np.argmin(distances))
        multiplicity = int(np.sum(np.abs(claimed - value) <= 1e-9 * max(1.0, abs(value))))
        scale = max(1.0, abs(value), float(np.linalg.norm(matrix, 2)))
        allowed = tolerance * max(1.0, abs(value)) + scale * perturbation ** (1.0 / multiplicity)
        worst_excess = max(worst_excess, distances[index] / allowed)
        unused.pop(index)
    return worst_excess <= 1.0, worst_excess


def _eigenvalues(loop: ClaimLoop, claim, spec_builder) -> ClaimResult:
    at = np.asarray(claim.fields["at"], dtype=float)
    claimed = _claimed_eigenvalues(claim.fields["values"])
    evidence: dict[str, object] = {"claimed": _complex_list(claimed)}
    methods: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
    exact_matrix = None
    if loop.control_expression is not None and loop.context.symbolic is not None:
        rates = loop.symbolic_rates(loop.control_expression)
        exact_matrix = _jacobian_exact(loop, rates, at)
    if exact_matrix is not None:
        spectrum = _exact_spectrum(exact_matrix)
        evidence["exact"] = {key: value if key != "values" else _complex_list(value) for key, value in spectrum.items()}
        matrix = np.array(exact_matrix, dtype=float)
        methods["exact"] = (np.array(spectrum["values"]), matrix, 1e-14)
    builtin = loop.controller is not None and loop.controller.form == "builtin"
    if builtin and loop.controller.builtin == "quotient" and _is_identity(loop.map) and not np.any(at):
        # The paper's own closed loop at the upright, in the paper's coordinates: its exact and
        # Drake Jacobians (qtoolkit.checks.eigenvalues, as `qtoolkit eig` computes them).
        from qtoolkit.checks.eigenvalues import drake_jacobian, exact_eigenvalues, exact_jacobian

        _, params, choice = loop.builtin()
        exact = exact_eigenvalues(params, choice.gains)
        values = np.array([item.value for item in exact for _ in range(item.algebraic_multiplicity)])
        evidence["exact"] = {"values": _complex_list(values), "jordan": {
            item.exact: {"algebraic": item.algebraic_multiplicity, "geometric": item.geometric_multiplicity} for item in exact}}
        methods["exact"] = (values, np.array(exact_jacobian(params, choice.gains).evalf(20).tolist(), dtype=float), 1e-14)
        drake = drake_jacobian(params, choice.gains, angles=choice.angles)
        methods["drake_linearize"] = (np.linalg.eigvals(drake), drake, 1e-10)
    if builtin:
        difference = _central_jacobian(loop.closed_loop_rates, at)
        methods["central_differences"] = (np.linalg.eigvals(difference), difference, 1e-8)
    python = loop.controller is not None and loop.controller.form == "python"
    if loop.control_expression is not None or python:
        spec = spec_builder()
        if python:
            # Drake cannot differentiate the user's Python: linearize_closed_loop takes the open
            # loop's A, B and central differences of u for it; ours differences the whole loop.
            loop.use_python_control(spec.python_control)
        difference = _central_jacobian(loop.closed_loop_rates, at)
        methods["central_differences"] = (np.linalg.eigvals(difference), difference, 1e-8)
        if spec is not None:
            from qtoolkit.sim.derivation_closed_loop import linearize_closed_loop

            drake = linearize_closed_loop(spec, at)
            methods["drake_linearize"] = (np.linalg.eigvals(drake), drake, 1e-10)
    if not methods:
        return ClaimResult(claim.id, claim.kind, "holds with qualification", "not checked: no controller to linearise",
                           evidence)
    matches = {}
    tolerance = float(claim.fields.get("tolerance") or EIGENVALUE_RELATIVE_TOLERANCE)
    evidence["tolerance"] = tolerance
    for name, (values, matrix, perturbation) in methods.items():
        ok, excess = _match(values, claimed, matrix, perturbation, tolerance)
        matches[name] = ok
        evidence.setdefault("computed", {})[name] = _complex_list(values)
        evidence.setdefault("match_excess", {})[name] = excess
    decisive = "exact" if "exact" in methods else next(iter(methods))
    agree = len(set(matches.values())) == 1
    computed = ", ".join(_format_complex(value) for value in sorted(methods[decisive][0], key=lambda z: (z.real, z.imag)))
    if matches[decisive]:
        verdict = "holds" if agree else "holds with qualification"
        reason = f"the closed loop's eigenvalues at the state are {computed} ({decisive})"
        if not agree:
            reason += "; " + ", ".join(name for name, ok in matches.items() if not ok) + " disagree"
        return ClaimResult(claim.id, claim.kind, verdict, reason, evidence)
    placed = _gains_for(loop, at, claimed)
    if placed is None and builtin and loop.controller.builtin == "quotient" and "exact" in methods:
        from qtoolkit.checks.linearization import place_gains

        _, params, _ = loop.builtin()
        try:
            placed = dict(zip(("k1", "k2", "k3", "k4"), place_gains(claimed.real, params)))
        except InputError:
            placed = None
    if placed is not None:
        evidence["gains_that_would_hold"] = placed
    reason = f"the closed loop's eigenvalues at the state are {computed} ({decisive}), not the claimed ones"
    if placed:
        reason += "; gains " + ", ".join(f"{name} = {value:.6g}" for name, value in placed.items()) + " would give them"
    return ClaimResult(claim.id, claim.kind, "fails", reason, evidence)


def _is_identity(joint_map) -> bool:
    return bool(np.array_equal(joint_map.a, np.eye(len(joint_map.offset))) and not np.any(joint_map.offset))


def _format_complex(value: complex) -> str:
    if abs(value.imag) <= 1e-12 * max(1.0, abs(value)):
        return f"{value.real:.6g}"
    return f"{value.real:.6g}{value.imag:+.6g}j"


def _gains_for(loop: ClaimLoop, at, claimed: np.ndarray) -> dict[str, float] | None:
    """Gains that give the claimed characteristic polynomial, when the law is linear in its gains
    and the symbolic model is at hand (single input: the coefficients are affine in the gains)."""
    controller = loop.controller
    if controller is None or controller.form != "expression" or loop.context.symbolic is None or not controller.gains:
        return None
    derivation = loop.derivation
    gains = list(controller.gain_symbols.values())
    expression = derivation.expanded(controller.expression.expr)
    values = derivation.parameter_rationals()
    law = sp.sympify(expression).xreplace(values)
    if any(sp.degree(sp.expand(law), gain) > 1 for gain in gains if law.has(gain)):
        return None
    rates = loop.symbolic_rates(law, gains=False)
    states = (*derivation.q, *derivation.v)
    point = dict(zip(states, _exact_state(at)))
    matrix = rates.jacobian(sp.Matrix(states)).xreplace(point).applyfunc(sp.simplify)
    if matrix.free_symbols - set(gains):
        return None
    s = sp.Symbol("s")
    polynomial = sp.Poly(sp.expand(matrix.charpoly(s).as_expr()), s)
    target = np.poly(claimed)
    leading = polynomial.all_coeffs()[0]
    equations = [sp.expand(coefficient - sp.nsimplify(float(np.real(wanted))) * leading)
                 for coefficient, wanted in zip(polynomial.all_coeffs()[1:], target[1:])]
    try:
        solution = sp.solve(equations, gains, dict=True)
    except (NotImplementedError, ValueError):
        return None
    if len(solution) != 1 or set(solution[0]) != set(gains):
        return None
    try:
        return {str(gain): float(solution[0][gain]) for gain in gains}
    except TypeError:
        return None


# -- involutivity and feedback linearizability ----------------------------------------------------------


def _own_fields(loop: ClaimLoop) -> tuple[sp.Matrix, sp.Matrix] | None:
    """f and g of the file's own equations (f, g given; or from q̈(u); or from M, bias, gravity
    with the input column of the robot), exact parameters substituted."""
    derivation = loop.derivation
    groups = derivation.groups
    values = loop._values()
    n = derivation.n

    def column(group: str) -> sp.Matrix:
        return sp.Matrix([derivation.expanded(entry.expression.expr) for entry in groups[group]]).xreplace(values)

    if "f" in groups and "g" in groups:
        return column("f"), column("g")
    if "accelerations" in groups:
        accelerations = column("accelerations")
        drift = accelerations.xreplace({derivation.u: 0})
        return sp.Matrix([*derivation.v, *drift]), sp.Matrix([*([0] * n), *accelerations.diff(derivation.u)])
    if {"M", "bias", "gravity"} <= set(groups):
        entries = [derivation.expanded(entry.expression.expr) for entry in groups["M"]]
        mass = sp.Matrix(n, n, entries).xreplace(values)
        row = loop.map.a[loop.context.robot.actuated] * loop.context.sigma
        input_column = sp.Matrix([sp.nsimplify(value) for value in row])
        inverse = mass.inv()
        drift = inverse * (-column("bias") - column("gravity"))
        return sp.Matrix([*derivation.v, *drift]), sp.Matrix([*([0] * n), *(inverse * input_column)])
    return None


def angle_coordinates(loop: ClaimLoop) -> tuple[sp.Symbol, ...]:
    """The file's coordinates that move only revolute joints (angles, for the exact engine)."""
    kinds = loop.context.robot.joint_kinds
    a = loop.map.a
    return tuple(symbol for column, symbol in enumerate(loop.derivation.q)
                 if all(kinds[row] == "revolute" for row in range(len(kinds)) if a[row, column] != 0.0))


def _distributions(loop: ClaimLoop, depth: int, *, seed: int) -> dict[str, dict[int, tuple[int, bool | None]]]:
    """{engine: {k: (rank, involutive)}} for k ≤ depth + 1 (involutivity for k ≤ depth), from the
    file's f, g (exact) and the URDF (jets). Computed once per file, to the depth its deepest
    involutivity or feedback-linearizability claim needs, and read off for each claim."""
    key = ("distributions", seed)
    if key not in loop.cache:
        deepest = max([2 * loop.n - 2] + [int(claim.fields["order"]) for claim in claims_of(loop.derivation)
                                          if claim.kind == "involutive"])
        loop.cache[key] = _all_distributions(loop, deepest, seed=seed)
    return {engine: {k: (rank, involutive if k <= depth else None) for k, (rank, involutive) in rows.items()
                     if k <= depth + 1}
            for engine, rows in loop.cache[key].items()}


def _all_distributions(loop: ClaimLoop, depth: int, *, seed: int) -> dict[str, dict[int, tuple[int, bool | None]]]:
    from qtoolkit.lie import brackets as lie
    from qtoolkit.robots.rigid_body_fields import RigidBodyInputAffineSystem

    out: dict[str, dict[int, tuple[int, bool | None]]] = {}
    fields = _own_fields(loop)
    if fields is not None:
        engine = lie.SymbolicLieEngine(*fields, (*loop.derivation.q, *loop.derivation.v),
                                       angle_states=angle_coordinates(loop))
        out["the file's f, g (exact)"] = {}
        for k in range(depth + 2):
            exact = engine.exact_distribution(k, involutivity=k <= depth)
            out["the file's f, g (exact)"][k] = (exact.rank, exact.involutive if k <= depth else None)
    body = RigidBodyInputAffineSystem(loop.context.robot.path, include_damping=True)
    states = lie.sample_states(body.state_kinds, INVOLUTIVITY_SAMPLES, seed=seed)
    values = lie.NumericLieEngine(body.taylor_jets).values(states, depth=depth + 1, involutivity_depth=depth)
    out["the robot's URDF (jets)"] = {}
    for k in range(depth + 2):
        assessment = lie.assess_distribution(values, k, involutivity=k <= depth)
        out["the robot's URDF (jets)"][k] = (int(assessment.rank), assessment.involutive if k <= depth else None)
    return out


def _involutive(loop: ClaimLoop, claim, *, seed: int) -> ClaimResult:
    order, claimed = int(claim.fields["order"]), bool(claim.fields["holds"])
    found = _distributions(loop, order, seed=seed)
    evidence = {engine: {f"Delta{k}": {"rank": rank, "involutive": involutive} for k, (rank, involutive) in rows.items()}
                for engine, rows in found.items()}
    truth = found["the robot's URDF (jets)"][order][1]
    own = found.get("the file's f, g (exact)", {}).get(order, (None, None))[1]
    return _lie_verdict(claim, f"Δ{order} is {'' if truth else 'not '}involutive", truth, own, claimed, evidence)


def _feedback_linearizable(loop: ClaimLoop, claim, *, seed: int) -> ClaimResult:
    from qtoolkit.lie.brackets import feedback_linearizable

    n = 2 * loop.n
    found = _distributions(loop, n - 2, seed=seed)
    evidence, decisions = {}, {}
    for engine, rows in found.items():
        ranks = {k: rank for k, (rank, _) in rows.items()}
        involutive = {k: value for k, (_, value) in rows.items()}
        decisions[engine] = feedback_linearizable(n, ranks, involutive)
        evidence[engine] = {"rank_Delta%d" % (n - 1): ranks.get(n - 1), "Delta%d_involutive" % (n - 2): involutive.get(n - 2),
                            "feedback_linearizable": decisions[engine]}
    truth = decisions["the robot's URDF (jets)"]
    own = decisions.get("the file's f, g (exact)")
    urdf = evidence["the robot's URDF (jets)"]
    text = (f"{'' if truth else 'not '}feedback linearizable: rank Δ{n - 1} = {urdf['rank_Delta%d' % (n - 1)]} of {n}, "
            f"Δ{n - 2} {'' if urdf['Delta%d_involutive' % (n - 2)] else 'not '}involutive (Isidori's test needs both)")
    return _lie_verdict(claim, text, truth, own, bool(claim.fields["holds"]), evidence)


def _lie_verdict(claim, text: str, truth, own, claimed: bool, evidence) -> ClaimResult:
    if truth is None:
        return ClaimResult(claim.id, claim.kind, "holds with qualification", "undecided by the URDF's jets", evidence)
    if truth != claimed:
        return ClaimResult(claim.id, claim.kind, "fails", f"{text}, by the robot's URDF", evidence)
    if own is not None and own != truth:
        return ClaimResult(claim.id, claim.kind, "holds with qualification",
                           f"{text} by the robot's URDF; the file's own f, g say otherwise", evidence)
    return ClaimResult(claim.id, claim.kind, "holds", f"{text}, by both engines" if own is not None else text, evidence)


# -- runs -------------------------------------------------------------------------------------------

#: Drake and scipy agree on a run when their times to reach differ by at most this [s] (or the
#: longest step of either run, whichever is longer) and their final states by at most
#: :data:`RUN_AGREEMENT_STATE` (both integrate to ~1e-8 relative).
#: Sample times are compared with ``within`` up to this [s]: the rounding of a time summed from steps.
SAMPLE_TIME_ROUNDING = 1e-12
RUN_AGREEMENT_TIME = 0.05
RUN_AGREEMENT_STATE = 1e-4

#: The Drake integrators of a ``reaches`` claim's run, at the closed-loop simulator's accuracy
#: (1e-9), chosen by :func:`reaches_integrator`: Drake's fifth-order Runge–Kutta for a smooth
#: closed loop, its third-order one for a law with kinks or jumps (a torque limit, a Piecewise,
#: Abs, Min, Max, floor, ceiling or sign, or a python law, whose smoothness is unknown). On the
#: paper's three 30-s runs (smooth) the fifth-order method took 4160, 3654 and 5161 steps where the
#: third-order one took 49 405, 33 714 and 79 379, with the same verdicts and the same figures to
#: the three digits a verdict prints; the check of the file's ``reaches`` claims (its model check
#: included) took 5.1 s instead of 21.7 s (AMD EPYC, 2026-12-25). Across kinks its error estimate
#: is not to be trusted: on the pendubot's catch from 0.2 rad under a 20 N·m limit it ended
#: 2.7e-2 rad/s from scipy's DOP853, the third-order method 4.7e-5.
REACHES_INTEGRATOR = "runge_kutta5"
REACHES_INTEGRATOR_NONSMOOTH = "runge_kutta3"
#: sympy functions whose value or slope jumps: a law that uses one is integrated as non-smooth.
_NONSMOOTH_FUNCTIONS = (sp.Piecewise, sp.Abs, sp.Min, sp.Max, sp.floor, sp.ceiling, sp.sign, sp.Heaviside)


def reaches_integrator(spec) -> str:
    """The Drake integrator of a ``reaches`` run of ``spec`` (:data:`REACHES_INTEGRATOR`)."""
    control = spec.control
    smooth = spec.torque_limit is None and isinstance(control, sp.Basic) and not control.has(*_NONSMOOTH_FUNCTIONS)
    return REACHES_INTEGRATOR if smooth else REACHES_INTEGRATOR_NONSMOOTH


def distance_to(loop: ClaimLoop, states: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Distance of each state to ``target``, angles compared modulo 2π."""
    difference = states - target
    angles = [index for index, symbol in enumerate(loop.derivation.q) if symbol in angle_coordinates(loop)]
    difference[:, angles] = (difference[:, angles] + np.pi) % (2 * np.pi) - np.pi
    return np.linalg.norm(difference, axis=1)


def stays_within(loop: ClaimLoop, times: np.ndarray, states: np.ndarray, target: np.ndarray, within: float,
                 tolerance: float) -> bool:
    """The ``reaches`` criterion: within ``tolerance`` of ``target`` at every sample from ``within`` on."""
    late = times >= within - SAMPLE_TIME_ROUNDING
    return bool(np.all(distance_to(loop, states[late], target) <= tolerance)) if np.any(late) else False


def _time_to_reach(times: np.ndarray, distance: np.ndarray, tolerance: float) -> float | None:
    """The first time after which the distance stays within ``tolerance`` to the end, or None."""
    outside = np.nonzero(distance > tolerance)[0]
    if len(outside) == 0:
        return float(times[0])
    last = int(outside[-1])
    return None if last == len(times) - 1 else float(times[last + 1])


def _run_figures(loop: ClaimLoop, run, target: np.ndarray, tolerance: float) -> dict[str, object]:
    reached = _time_to_reach(run.times, distance_to(loop, run.states, target), tolerance) if len(run.times) else None
    return {
        "time_to_reach_s": reached, "final_state": run.states[-1].tolist() if len(run.times) else None,
        "peak_abs_u": run.peak_abs_u, "peak_abs_rates": list(np.atleast_1d(run.peak_abs_rates)),
        "integral_u_squared": run.integral_u_squared, "steps": run.steps, "wall_time_s": run.wall_time_s,
        "integrator": run.integrator, "diverged": run.diverged, "message": run.message,
    }


def run_spec(loop: ClaimLoop, torque_limit: float | None, *, allow_python: bool):
    """The :class:`qtoolkit.sim.derivation_closed_loop.ClosedLoopSpec` of the file's controller on the robot."""
    from qtoolkit.sim.derivation_closed_loop import ClosedLoopSpec

    controller = loop.controller
    context = loop.context
    common = dict(robot=context.robot, joint_map=loop.map, sigma=context.sigma, q=tuple(loop.derivation.q),
                  v=tuple(loop.derivation.v), torque_limit=torque_limit)
    if controller.form == "expression":
        return ClosedLoopSpec(control=loop.control_expression, **common)
    if controller.form == "python":
        return ClosedLoopSpec(control=None, python_control=_python_controller(loop, allow_python=allow_python), **common)
    return ClosedLoopSpec(control=loop.builtin_expression(), **common)


def _python_controller(loop: ClaimLoop, *, allow_python: bool):
    """The ``python = "module:function"`` law, imported only when the user asked (trusted code)."""
    import importlib

    name = loop.controller.python
    where = f"{loop.derivation.label}: controller.python"
    if not allow_python:
        raise InputError(f"{where}: a python controller runs code; it is imported only for a file given on the command line")
    module_name, _, function_name = name.partition(":")
    try:
        function = getattr(importlib.import_module(module_name), function_name)
    except (ImportError, AttributeError) as error:
        raise InputError(f"{where}: cannot import {name!r}: {error}") from None
    parameters = dict(loop.derivation.parameters)

    def control(q: np.ndarray, v: np.ndarray) -> float:
        try:
            value = float(function(np.array(q), np.array(v), dict(parameters)))
        except Exception as error:  # the user's code: any failure is reported as theirs, in one line
            raise InputError(f"{where}: {name} raised {type(error).__name__}: {error}") from None
        if not math.isfinite(value):
            raise InputError(f"{where}: {name} returned {value!r} at q = {list(q)}, v = {list(v)}")
        return value

    return control


def claim_run(loop: ClaimLoop, start: np.ndarray, duration: float, torque_limit: float | None, *,
              allow_python: bool, accuracy: float | None = None):
    """The Drake run of a ``reaches`` claim (:func:`qtoolkit.sim.derivation_closed_loop.simulate_closed_loop`):
    the robot's MultibodyPlant with the file's controller — a ``SymbolicVectorSystem`` for an
    expression, a LeafSystem for a python or builtin law — figures over every integrator step."""
    from qtoolkit.sim.derivation_closed_loop import DEFAULT_ACCURACY, simulate_closed_loop

    spec = run_spec(loop, torque_limit, allow_python=allow_python)
    return simulate_closed_loop(spec, start, duration, integrator=reaches_integrator(spec),
                                accuracy=DEFAULT_ACCURACY if accuracy is None else accuracy)


def _reaches(loop: ClaimLoop, claim, *, allow_python: bool) -> ClaimResult:
    from qtoolkit.sim.derivation_closed_loop import scipy_closed_loop, simulate_closed_loop

    fields = claim.fields
    start, target = np.asarray(fields["from"], dtype=float), np.asarray(fields["to"], dtype=float)
    within, tolerance = float(fields["within"]), float(fields["tolerance"])
    duration = float(fields.get("duration") or within)
    # Every form runs in the same diagram (a builtin law as a LeafSystem on the URDF's plant, as
    # `qtoolkit simulate` runs it), cross-validated by scipy on the Pinocchio closed loop.
    spec = run_spec(loop, fields.get("torque_limit"), allow_python=allow_python)
    drake = simulate_closed_loop(spec, start, duration, integrator=reaches_integrator(spec))
    reference = scipy_closed_loop(spec, start, duration)
    evidence = {"drake": _run_figures(loop, drake, target, tolerance), "scipy": _run_figures(loop, reference, target, tolerance),
                "duration_s": duration, "tolerance": tolerance, "within_s": within}
    if drake.diverged:
        return ClaimResult(claim.id, claim.kind, "fails", f"the run diverged: {drake.message}", evidence, diverged=True)
    reached = evidence["drake"]["time_to_reach_s"]
    other = evidence["scipy"]["time_to_reach_s"]
    # The claim (see qtoolkit.derivations.claims): inside the ball at every step from `within` to
    # `duration`; the time to reach is when it enters the ball for good.
    inside = stays_within(loop, drake.times, drake.states, target, within, tolerance)
    # scipy's steps are long (DOP853 takes ~0.2 s steps here), and a time to reach is known to a step.
    coarsest = max([RUN_AGREEMENT_TIME] + [float(np.max(np.diff(run.times))) for run in (drake, reference) if len(run.times) > 1])
    agree = (reached is None) == (other is None) and (reached is None or abs(reached - other) <= coarsest)
    if evidence["scipy"]["final_state"] is not None and evidence["drake"]["final_state"] is not None:
        agree = agree and float(np.max(np.abs(np.subtract(evidence["scipy"]["final_state"],
                                                          evidence["drake"]["final_state"])))) <= RUN_AGREEMENT_STATE
    evidence["drake_and_scipy_agree"] = agree
    limit = f", under |u| ≤ {fields['torque_limit']:g}" if fields.get("torque_limit") else ""
    if inside:
        verdict = "holds" if agree else "holds with qualification"
        reason = (f"within {tolerance:g} of the target from t = {reached:.3g} s to {duration:g} s{limit} "
                  f"(peak |u| {drake.peak_abs_u:.3g}, ∫u² dt {drake.integral_u_squared:.3g})")
        return ClaimResult(claim.id, claim.kind, verdict, reason + ("" if agree else "; scipy's run differs"), evidence)
    final = distance_to(loop, drake.states[-1:], target)[0]
    reason = (f"does not reach the target within {within:g} s{limit}" +
              (f" (it does at {reached:.3g} s)" if reached is not None else f" (distance {final:.3g} at {duration:g} s)"))
    return ClaimResult(claim.id, claim.kind, "fails" if agree else "holds with qualification",
                       reason + ("" if agree else "; scipy's run differs"), evidence)


# -- all claims -----------------------------------------------------------------------------------


def check_claims(derivation, context, *, seed: int = 0, allow_python: bool = False,
                 kinds: tuple[str, ...] | None = None) -> list[ClaimResult]:
    """Every claim of ``derivation`` (:func:`qtoolkit.derivations.claims.claims_of`) on the robot of
    ``context`` (:class:`qtoolkit.checks.derivation_check.CheckContext`); only those of ``kinds``
    when given (the quick report leaves out the runs)."""
    claims = tuple(claim for claim in claims_of(derivation) if kinds is None or claim.kind in kinds)
    if not claims:
        return []
    loop = ClaimLoop(derivation, context)
    results = []
    for claim in claims:
        results.append(_check_one(loop, claim, seed=seed, allow_python=allow_python))
        results[-1].statement = claim.statement
    return results


def _check_one(loop: ClaimLoop, claim, *, seed: int, allow_python: bool) -> ClaimResult:
    if claim.kind == "equilibrium":
        return _equilibrium(loop, claim)
    if claim.kind == "eigenvalues":
        return _eigenvalues(loop, claim, lambda: run_spec(loop, None, allow_python=allow_python))
    if claim.kind == "involutive":
        return _involutive(loop, claim, seed=seed)
    if claim.kind == "feedback_linearizable":
        return _feedback_linearizable(loop, claim, seed=seed)
    if claim.kind == "reaches":
        return _reaches(loop, claim, allow_python=allow_python)
    raise ValueError(f"no check for claim kind {claim.kind!r}")  # the claims module refuses unknown kinds

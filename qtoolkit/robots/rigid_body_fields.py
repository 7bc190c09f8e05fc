r"""ẋ = f(x) + g(x) u from a URDF, through Pinocchio: values, Jacobians and exact Taylor jets.

Any two-degree-of-freedom serial chain of revolute, continuous or prismatic joints with exactly
one actuated joint (the joint a ``<transmission>`` names) is accepted. The state is
x = (q1, q2, v1, v2) in the URDF's own joint coordinates (angles in rad, positions in m; a
continuous joint's angle θ is Pinocchio's (cos θ, sin θ)), and

.. math::

    M(q)\dot v + h(q, v) + \phi(q) = B u - D v, \qquad
    f = \begin{pmatrix} v \\ M^{-1}(-h - \phi - D v) \end{pmatrix}, \quad
    g = \begin{pmatrix} 0 \\ M^{-1} B \end{pmatrix},

B selecting the actuated joint and D = diag(``<dynamics damping>``) (Pinocchio parses but never
applies it, so it is added here; ``include_damping=False`` leaves it out). Pinocchio is reached
through :class:`qtoolkit.robots.pinocchio_adapter.PinocchioAdapter`. Friction is not
modelled (it is not smooth), nor a transmission's ``mechanicalReduction`` (a constant factor on
u, which changes no distribution span{g, ad_f g, …}).

Derivatives, and why they are exact
-----------------------------------
*First order* is Pinocchio's: f from ``aba`` and its Jacobian from ``computeABADerivatives``
(∂v̇/∂q, ∂v̇/∂v, M⁻¹); the Jacobian of g from ``computeABADerivatives`` at v = 0 with τ = B
minus τ = 0 (v̇ is affine in τ, so the difference is ∂(M⁻¹B)/∂q exactly, not a finite
difference).

*Higher orders* (needed from [g, [f, g]] on) come from an exact interpolant. For a serial chain
every centre of mass is multi-affine in (cos q_i, sin q_i) of each revolute joint and affine in
each prismatic joint, and so is every link's body-frame angular-velocity Jacobian; therefore
each entry of M(q), of φ(q) and of the Christoffel coefficients of h(q, v) = Σ_jk S_ijk(q) v_j v_k
is a trigonometric polynomial of degree ≤ 2 in each revolute angle and a polynomial of degree
≤ 2 in each prismatic coordinate. Such a function is determined exactly by its values on a
5-point (revolute) × 3-point (prismatic) tensor grid, where Pinocchio evaluates it (``crba``,
``computeGeneralizedGravity``, ``rnea``; S by polarisation of h). The interpolant is then
differentiated analytically to any order inside the jet arithmetic of :mod:`qtoolkit.model.jets`,
and v̇ = M⁻¹(…) is solved in jets. The interpolant is *verified*, not assumed: at seeded random
configurations it must reproduce Pinocchio's M, φ and h (``interpolation_residual``), and its
first-order jets must reproduce Pinocchio's analytic derivatives (``first_order_consistency``);
both are at rounding level on the bundled URDFs, and a model outside this class would fail the
check (:class:`qtoolkit.core.errors.ComputationFailed`).

Chosen over Drake's symbolic MultibodyPlant (a second, unrelated model source that expands M⁻¹
into very large expressions) and over nested finite differences (forbidden: they lose half the
digits per order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import ComputationFailed, InputError
from qtoolkit.model import jets
from qtoolkit.model.jets import Jet
from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model
from qtoolkit.robots.urdf_io import read_urdf, transmission_joint_names

__all__ = [
    "DEFAULT_CHECK_SAMPLES", "DEFAULT_CHECK_SEED", "DEFAULT_GRAVITY", "INTERPOLATION_TOLERANCE",
    "POSITIVE_DEFINITE_MARGIN", "JointInfo", "JointKind", "RigidBodyInputAffineSystem"
]

JointKind = Literal["revolute", "continuous", "prismatic"]

#: Pinocchio's joint model short names (one per axis X, Y, Z, and unaligned) by kind.
_JOINT_KINDS: dict[str, JointKind] = {
    name: kind
    for prefix, unaligned, kind in (("R", "Revolute", "revolute"), ("RUB", "RevoluteUnbounded", "continuous"),
                                    ("P", "Prismatic", "prismatic"))
    for name in (*(f"JointModel{prefix}{axis}" for axis in "XYZ"), f"JointModel{unaligned}Unaligned")
}

#: Interpolation nodes: 5 angles for degree-2 trigonometric polynomials, 3 positions [m] for
#: quadratics (any 3 distinct nodes are exact; ±1 m keeps the Vandermonde matrix well scaled).
_REVOLUTE_NODES = 2.0 * np.pi * np.arange(5) / 5.0
_PRISMATIC_NODES = np.array([-1.0, 0.0, 1.0])

#: The interpolant must reproduce Pinocchio to this relative accuracy, or loading fails: an exact
#: interpolant is off by rounding only (~1e-14), a model outside the class by far more.
INTERPOLATION_TOLERANCE = 1e-10
#: The smallest eigenvalue of M must exceed this fraction of the largest, or M is taken as
#: singular: rounding of a 2 × 2 matrix of unit size is ~1e-16.
POSITIVE_DEFINITE_MARGIN = 1e-12
#: Gravitational acceleration [m/s²] along −z when the caller states none (a URDF does not).
DEFAULT_GRAVITY = 9.81
#: Configurations, and their seed, at which M and the interpolant are verified on loading: the
#: checks do not depend on any user seed (the interpolant's check uses ``seed + 1``).
DEFAULT_CHECK_SAMPLES = 16
DEFAULT_CHECK_SEED = 0


@dataclass(frozen=True)
class JointInfo:
    """A movable joint: URDF name, kind, Pinocchio's q index and nq (2 for continuous)."""

    name: str
    kind: JointKind
    index_q: int
    nq: int


def _basis_values(kind: JointKind, coordinate: NDArray[np.float64]) -> NDArray[np.float64]:
    """Interpolation basis of one joint at coordinates (...,) → (..., 5 or 3)."""
    if kind == "prismatic":
        return np.stack([np.ones_like(coordinate), coordinate, coordinate**2], axis=-1)
    one, double = np.ones_like(coordinate), 2 * coordinate
    return np.stack([one, np.cos(coordinate), np.sin(coordinate), np.cos(double), np.sin(double)], axis=-1)


def _basis_jets(kind: JointKind, coordinate: Jet) -> Jet:
    """The same basis as jets of one joint coordinate: shape (..., 5 or 3)."""
    one = coordinate * 0.0 + 1.0
    if kind == "prismatic":
        return jets.stack([one, coordinate, coordinate * coordinate], axis=-1)
    double = coordinate * 2.0
    return jets.stack(
        [one, jets.cos(coordinate), jets.sin(coordinate), jets.cos(double), jets.sin(double)], axis=-1
    )


class RigidBodyInputAffineSystem:
    """A URDF's two-DOF serial chain with one actuated joint, as ẋ = f(x) + g(x) u.

    Parameters
    ----------
    urdf_path : str or Path
        The URDF (read with :func:`qtoolkit.robots.urdf_io.read_urdf`; a ``world`` link that Drake
        implies is added in memory; a free root link is fixed, as Pinocchio does without a root
        joint).
    include_damping : bool
        Whether the joints' ``<dynamics damping>`` enters f (default True: the model as the file
        states it).
    gravity : float
        Gravitational acceleration along −z [m/s²] (a URDF does not state it).
    check_samples, check_seed : int
        Configurations at which the interpolant is verified against Pinocchio.

    Raises
    ------
    qtoolkit.core.errors.InputError
        Unreadable or malformed URDF; not two movable joints in a serial chain; a joint that is
        not revolute, continuous or prismatic; not exactly one actuated joint ("not
        input-affine with one input"); a mass matrix that is not positive definite.
    """

    def __init__(
        self, urdf_path: str | Path, *, include_damping: bool = True, gravity: float = DEFAULT_GRAVITY,
        check_samples: int = DEFAULT_CHECK_SAMPLES, check_seed: int = DEFAULT_CHECK_SEED,
    ) -> None:
        document = read_urdf(urdf_path)
        self.path = document.path.resolve()
        self.adapter = PinocchioAdapter(build_pinocchio_model(document, gravity=gravity))
        self.model = model = self.adapter.model
        self.gravity = float(gravity)
        self.joints = self._movable_joints()
        self.actuated_joint = self._actuated_joint(transmission_joint_names(document))
        self.input_matrix = np.zeros(2)
        self.input_matrix[[joint.name for joint in self.joints].index(self.actuated_joint)] = 1.0
        self.include_damping = bool(include_damping)
        self.damping = np.array(model.damping, dtype=float) if include_damping else np.zeros(2)
        self._check_samples = check_samples
        self._check_seed = check_seed
        self._check_mass_matrix()
        self._coefficients = self._interpolate()

    # -- validation ------------------------------------------------------------------------

    def _movable_joints(self) -> tuple[JointInfo, JointInfo]:
        model = self.model
        joints = []
        for index in range(1, model.njoints):
            joint = model.joints[index]
            shortname = joint.shortname()
            kind = _JOINT_KINDS.get(shortname)
            if kind is None:
                raise InputError(
                    f"{self.path}: joint {model.names[index]!r} ({shortname}) is not revolute, "
                    f"continuous or prismatic"
                )
            joints.append(JointInfo(name=model.names[index], kind=kind, index_q=joint.idx_q, nq=joint.nq))
        if len(joints) != 2 or model.nv != 2:
            raise InputError(
                f"{self.path} is not a two-degree-of-freedom chain: {len(joints)} movable joints "
                f"({', '.join(joint.name for joint in joints) or 'none'})"
            )
        if model.parents[2] != 1:
            raise InputError(f"{self.path}: joints {joints[0].name!r} and {joints[1].name!r} are not in series")
        return joints[0], joints[1]

    def _actuated_joint(self, named: list[str]) -> str:
        movable = [joint.name for joint in self.joints]
        if len(named) != 1:
            raise InputError(
                f"{self.path} is not input-affine with one input: {len(named)} joints are actuated "
                f"by <transmission> elements ({', '.join(named) or 'none'}), expected exactly 1"
            )
        if named[0] not in movable:
            raise InputError(
                f"{self.path} is not input-affine with one input: the <transmission> joint "
                f"{named[0]!r} is not one of the movable joints ({', '.join(movable)})"
            )
        return named[0]

    def _check_mass_matrix(self) -> None:
        rng = np.random.default_rng(self._check_seed)
        for coordinates in self._random_coordinates(rng, self._check_samples):
            eigenvalues = np.linalg.eigvalsh(self.mass_matrix(coordinates))
            if eigenvalues.min() <= POSITIVE_DEFINITE_MARGIN * max(eigenvalues.max(), np.finfo(float).tiny):
                raise InputError(
                    f"{self.path}: the mass matrix is not positive definite at q = "
                    f"{np.round(coordinates, 3).tolist()} (eigenvalues {eigenvalues.tolist()}); "
                    f"check the links' masses and inertias"
                )

    # -- coordinates ---------------------------------------------------------------------------

    @property
    def joint_names(self) -> tuple[str, str]:
        """URDF names of the two movable joints, in chain order."""
        return (self.joints[0].name, self.joints[1].name)

    @property
    def joint_kinds(self) -> tuple[JointKind, JointKind]:
        """Kind of each movable joint."""
        return (self.joints[0].kind, self.joints[1].kind)

    @property
    def state_kinds(self) -> tuple[str, str, str, str]:
        """"angle" or "position" for each joint coordinate, then "rate" twice."""
        coordinates = tuple("position" if joint.kind == "prismatic" else "angle" for joint in self.joints)
        return coordinates + ("rate", "rate")

    def _random_coordinates(self, rng: np.random.Generator, count: int) -> NDArray[np.float64]:
        return np.column_stack([
            rng.uniform(-np.pi, np.pi, count) if joint.kind != "prismatic" else rng.uniform(-1.0, 1.0, count)
            for joint in self.joints
        ])

    def configuration(self, coordinates: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio's q (nq entries) from the two joint coordinates.

        A continuous joint's pair is (cos θ, sin θ) as computed here, not through
        ``pinocchio.integrate``, which renormalises the pair and may change its last bit.
        """
        coordinates = np.asarray(coordinates, dtype=float)
        q = np.zeros(self.model.nq)
        for joint, value in zip(self.joints, coordinates):
            if joint.nq == 2:
                q[joint.index_q : joint.index_q + 2] = (math.cos(value), math.sin(value))
            else:
                q[joint.index_q] = value
        return q

    # -- Pinocchio, one configuration at a time ------------------------------------------------

    def mass_matrix(self, coordinates: ArrayLike) -> NDArray[np.float64]:
        """M(q)."""
        return self.adapter.mass_matrix(self.configuration(coordinates))

    def gravity_torque(self, coordinates: ArrayLike) -> NDArray[np.float64]:
        """φ(q) = ∂V/∂q (M v̇ + h + φ = τ)."""
        return self.adapter.gravity_torque(self.configuration(coordinates))

    def bias(self, coordinates: ArrayLike, rates: ArrayLike) -> NDArray[np.float64]:
        """h(q, v): centrifugal and Coriolis torques."""
        return self.adapter.bias(self.configuration(coordinates), rates)

    # -- vector fields and first derivatives (Pinocchio) --------------------------------------

    def _as_states(self, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        if x.shape[-1:] != (4,):
            raise ValueError(f"states have shape (..., 4) (q1, q2, v1, v2), got {x.shape}")
        return x

    def f(self, x: ArrayLike) -> NDArray[np.float64]:
        """Drift f(x) (..., 4) from ``aba`` with the damping torque −D v."""
        x = self._as_states(x)
        out = np.empty(x.shape)
        for index in np.ndindex(x.shape[:-1]):
            q, v = self.configuration(x[index][:2]), x[index][2:]
            out[index][:2] = v
            out[index][2:] = self.adapter.forward_dynamics(q, v, -self.damping * v)
        return out

    def g(self, x: ArrayLike) -> NDArray[np.float64]:
        """Input field g(x) = (0, M⁻¹B) (..., 4)."""
        x = self._as_states(x)
        out = np.zeros(x.shape)
        for index in np.ndindex(x.shape[:-1]):
            out[index][2:] = self.adapter.inverse_mass_matrix(self.configuration(x[index][:2])) @ self.input_matrix
        return out

    def first_order(self, x: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """f, g (N, 4) and their Jacobians ∂f/∂x, ∂g/∂x (N, 4, 4) at states (N, 4), from
        Pinocchio's derivatives."""
        x = self._as_states(x).reshape(-1, 4)
        count = x.shape[0]
        f, g = np.zeros((count, 4)), np.zeros((count, 4))
        f_jacobian, g_jacobian = np.zeros((count, 4, 4)), np.zeros((count, 4, 4))
        adapter = self.adapter
        zero = np.zeros(2)
        for row, state in enumerate(x):
            q, v = self.configuration(state[:2]), state[2:]
            torque = -self.damping * v
            da_dq, da_dv, minverse = adapter.forward_dynamics_derivatives(q, v, torque)
            f[row, :2] = v
            f[row, 2:] = adapter.forward_dynamics(q, v, torque)
            f_jacobian[row, :2, 2:] = np.eye(2)
            f_jacobian[row, 2:, :2] = da_dq
            f_jacobian[row, 2:, 2:] = da_dv - minverse @ np.diag(self.damping)
            # v̇ is affine in τ: the difference of ∂v̇/∂q at τ = B and τ = 0 is ∂(M⁻¹B)/∂q exactly.
            with_input = adapter.forward_dynamics_derivatives(q, zero, self.input_matrix)[0]
            without_input = adapter.forward_dynamics_derivatives(q, zero, zero)[0]
            g[row, 2:] = minverse @ self.input_matrix
            g_jacobian[row, 2:, :2] = with_input - without_input
        return f, g, f_jacobian, g_jacobian

    # -- the exact interpolant -----------------------------------------------------------------

    def _grid(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Tensor grid of nodes (P, 2) and the interpolation matrix (P, P)."""
        nodes = [_PRISMATIC_NODES if joint.kind == "prismatic" else _REVOLUTE_NODES for joint in self.joints]
        first, second = np.meshgrid(nodes[0], nodes[1], indexing="ij")
        grid = np.column_stack([first.ravel(), second.ravel()])
        return grid, self._tensor_basis(grid)

    def _tensor_basis(self, coordinates: NDArray[np.float64]) -> NDArray[np.float64]:
        first = _basis_values(self.joints[0].kind, coordinates[..., 0])
        second = _basis_values(self.joints[1].kind, coordinates[..., 1])
        return (first[..., :, None] * second[..., None, :]).reshape(coordinates.shape[:-1] + (-1,))

    def _sampled_terms(self, coordinates: NDArray[np.float64]) -> NDArray[np.float64]:
        """[M (4), φ (2), S (8)] flattened, at configurations (P, 2)."""
        rows = []
        unit = np.eye(2)
        for point in coordinates:
            mass = self.mass_matrix(point)
            gravity = self.gravity_torque(point)
            h1, h2 = self.bias(point, unit[0]), self.bias(point, unit[1])
            h12 = self.bias(point, unit[0] + unit[1])
            mixed = (h12 - h1 - h2) / 2.0  # polarisation: S_i12 = S_i21
            christoffel = np.stack(
                [np.stack([h1, mixed], axis=-1), np.stack([mixed, h2], axis=-1)], axis=-1
            )  # [i, j, k] with h_i = Σ S_ijk v_j v_k
            rows.append(np.concatenate([mass.ravel(), gravity, christoffel.ravel()]))
        return np.array(rows)

    def _interpolate(self) -> NDArray[np.float64]:
        grid, basis = self._grid()
        coefficients = np.linalg.solve(basis, self._sampled_terms(grid))
        rng = np.random.default_rng(self._check_seed + 1)
        check = self._random_coordinates(rng, self._check_samples)
        reference = self._sampled_terms(check)
        predicted = self._tensor_basis(check) @ coefficients
        # Relative to each term's magnitude (M, φ, S blocks; single entries may vanish). Terms
        # that vanish identically (h of a constant M, φ without gravity) are judged against the
        # mass matrix's size (times g per metre for φ), so that rounding is not divided by ~0.
        mass_scale = np.abs(reference[:, :4]).max()
        floors = (mass_scale, self.gravity * mass_scale, mass_scale)
        residual = 0.0
        for block, floor in zip((slice(0, 4), slice(4, 6), slice(6, 14)), floors):
            scale = max(np.abs(reference[:, block]).max(), floor, np.finfo(float).tiny)
            residual = max(residual, np.abs(predicted[:, block] - reference[:, block]).max() / scale)
        self.interpolation_residual = float(residual)
        if not self.interpolation_residual <= INTERPOLATION_TOLERANCE:
            raise ComputationFailed(
                f"{self.path}: M, φ, h are not reproduced by degree-2 trigonometric/polynomial "
                f"interpolation (relative residual {self.interpolation_residual:.2e} > "
                f"{INTERPOLATION_TOLERANCE:.0e}); the model is outside the supported class"
            )
        return coefficients

    def interpolated_terms(self, coordinates: ArrayLike) -> tuple[NDArray[np.float64], ...]:
        """M (…, 2, 2), φ (…, 2), S (…, 2, 2, 2) from the interpolant at joint coordinates (…, 2)."""
        coordinates = np.asarray(coordinates, dtype=float)
        flat = self._tensor_basis(coordinates) @ self._coefficients
        lead = coordinates.shape[:-1]
        return flat[..., :4].reshape(lead + (2, 2)), flat[..., 4:6], flat[..., 6:].reshape(lead + (2, 2, 2))

    def _interpolated_jets(self, x: NDArray[np.float64], order: int) -> tuple[Jet, Jet]:
        state = Jet.point(x, order=order)  # (N, 4)
        first = _basis_jets(self.joints[0].kind, state[..., 0])
        second = _basis_jets(self.joints[1].kind, state[..., 1])
        tensor = first[..., :, None] * second[..., None, :]  # (N, b1, b2)
        flat_tensor = tensor.coefficients.reshape(x.shape[0], -1, tensor.coefficients.shape[-1])
        basis = Jet(flat_tensor, variables=4, order=order)  # (N, P)
        # Linear in the basis: contract the interpolation coefficients with the basis jets.
        contracted = np.einsum("npm,pt->ntm", basis.coefficients, self._coefficients)
        terms = Jet(contracted, variables=4, order=order)  # (N, 14)
        mass = Jet(terms.coefficients[:, :4].reshape(x.shape[0], 2, 2, -1), variables=4, order=order)
        gravity = terms[:, 4:6]
        christoffel = Jet(terms.coefficients[:, 6:].reshape(x.shape[0], 2, 2, 2, -1), variables=4, order=order)
        rates = state[:, 2:]
        quadratic = christoffel * rates[:, None, :, None] * rates[:, None, None, :]
        bias = quadratic.sum(axis=-1).sum(axis=-1)
        rhs = -bias - gravity - rates * self.damping
        accelerations = jets.solve(mass, rhs)
        input_rhs = Jet.constant(np.broadcast_to(self.input_matrix, (x.shape[0], 2)), variables=4, order=order)
        input_accelerations = jets.solve(mass, input_rhs)
        f = jets.stack([rates[:, 0], rates[:, 1], accelerations[:, 0], accelerations[:, 1]], axis=-1)
        zero = Jet.constant(np.zeros(x.shape[0]), variables=4, order=order)
        g = jets.stack([zero, zero, input_accelerations[:, 0], input_accelerations[:, 1]], axis=-1)
        return f, g

    def taylor_jets(self, x: ArrayLike, order: int) -> tuple[Jet, Jet]:
        """Jets of f and g of the given order at states (N, 4): each a :class:`Jet` (N, 4).

        Orders 0 and 1 are Pinocchio's (``aba``, ``computeABADerivatives``); orders ≥ 2 are the
        interpolant's. ``self.first_order_consistency`` records how far the interpolant's own
        orders 0–1 were from Pinocchio's (relative), and loading fails above
        :data:`INTERPOLATION_TOLERANCE`.
        """
        x = self._as_states(x).reshape(-1, 4)
        f_jet, g_jet = self._interpolated_jets(x, order)
        f, g, f_jacobian, g_jacobian = self.first_order(x)
        discrepancy = 0.0
        for jet, value, jacobian in ((f_jet, f, f_jacobian), (g_jet, g, g_jacobian)):
            scale = max(np.abs(value).max(), np.finfo(float).tiny)
            discrepancy = max(discrepancy, np.abs(jet.value - value).max() / scale)
            jet.coefficients[..., 0] = value
            if order >= 1:
                # Floored at the field's size (per unit of state): a Jacobian may vanish.
                jacobian_scale = max(np.abs(jacobian).max(), scale)
                discrepancy = max(discrepancy, np.abs(jet.gradient - jacobian).max() / jacobian_scale)
                jet.coefficients[..., 1:5] = jacobian
        self.first_order_consistency = float(discrepancy)
        if not discrepancy <= INTERPOLATION_TOLERANCE:
            raise ComputationFailed(
                f"{self.path}: the interpolant's first-order jets differ from Pinocchio's analytic "
                f"derivatives by {discrepancy:.2e} (relative)"
            )
        return f_jet, g_jet

    @cached_property
    def description(self) -> str:
        """One line: joints, kinds, actuated joint, damping."""
        joints = ", ".join(f"{joint.name} ({joint.kind})" for joint in self.joints)
        damping = "damping ignored"
        if self.include_damping:
            damping = f"damping {self.damping.tolist()} N·m·s/rad from the URDF"
        return f"{self.path.name}: joints {joints}; actuated {self.actuated_joint}; {damping}; g = {self.gravity} m/s²"

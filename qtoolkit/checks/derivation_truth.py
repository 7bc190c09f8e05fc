r"""The truth a derivation file is checked against: the engines' terms, in the derivation's coordinates.

The robot's joint states are sampled (seeded): revolute joints uniform in [−π, π] rad,
prismatic joints uniform in ±:data:`PRISMATIC_RANGE` m, rates normal with standard deviation
:data:`RATE_SCALE`, the input normal with standard deviation :data:`INPUT_SCALE`. Four sets of
states share the positions: ``full`` (q, v, u), ``rest`` (q, 0, 0), ``drift`` (q, v, 0) and
``unit`` (q, v, 1), so that residuals can be split into position-, velocity- and input-dependent
parts and g = ∂ẋ/∂u read off exactly.

With the joint map q_joint = A q + o (:class:`qtoolkit.core.conventions.DerivationJointMap`),
v_joint = A v, and the input acting on the actuated joint a as τ_joint = σ e_a u (σ = the sign
that makes u positive along the derivation's own coordinate, see :func:`input_sign`), the
derivation's terms are

.. math::

    M_q = A^\top M A,\quad \mathrm{bias}_q = A^\top \mathrm{bias},\quad
    \mathrm{gravity}_q = A^\top \partial V/\partial q_{\mathrm{joint}},\quad
    \ddot q = A^{-1}\ddot q_{\mathrm{joint}},\quad
    f = (v,\ A^{-1}\ddot q_{\mathrm{joint}}|_{u=0}),\quad g = (0,\ \sigma A^{-1}(\ddot q|_{u=1} - \ddot q|_{u=0})),

and T, V unchanged (V compared up to an additive constant: its zero is a convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from qtoolkit.core.conventions import DerivationJointMap
from qtoolkit.robots.joint_space import ChainRobot, JointSpaceTerms, evaluate_engines

__all__ = [
    "PARAMETER_POINTS", "POINT_SAMPLES", "PERTURBATION_RANGE", "Evidence", "collect_evidence", "derivation_inputs",
    "perturbed_parameters", "joint_state_sets", "GROUPS", "INPUT_SCALE", "PRISMATIC_RANGE", "RATE_SCALE", "STATE_SETS", "SAMPLING", "JointSamples",
    "input_sign", "sample_joint_states", "truth_in_derivation_coordinates", "engine_terms",
]

#: Standard deviation of the sampled rates [rad/s or m/s].
RATE_SCALE = 3.0
#: Standard deviation of the sampled input [N·m or N].
INPUT_SCALE = 5.0
#: Half-width of the sampled prismatic displacements [m].
PRISMATIC_RANGE = 1.0
#: The four state sets (see the module docstring).
STATE_SETS = ("full", "rest", "drift", "unit")
#: The [model] groups, in the order tables list them.
GROUPS = ("M", "bias", "gravity", "accelerations", "f", "g", "kinetic_energy", "potential_energy")

SAMPLING = (
    f"joint angles uniform in [-pi, pi] rad, prismatic joints uniform in +-{PRISMATIC_RANGE:g} m, rates normal "
    f"(sd {RATE_SCALE:g}), input normal (sd {INPUT_SCALE:g}), numpy default_rng(seed); mapped to the "
    "derivation's coordinates through the joint map"
)


@dataclass(frozen=True)
class JointSamples:
    """Seeded joint positions (N, n), rates (N, n) and inputs (N,) of the robot."""

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    u: NDArray[np.float64]

    def subset(self, count: int) -> "JointSamples":
        return JointSamples(self.q[:count], self.v[:count], self.u[:count])


def sample_joint_states(robot: ChainRobot, samples: int, *, seed: int) -> JointSamples:
    """:data:`SAMPLING`: ``samples`` joint states of ``robot``."""
    rng = np.random.default_rng(seed)
    q = np.empty((samples, robot.n))
    for column, kind in enumerate(robot.joint_kinds):
        limit = np.pi if kind == "revolute" else PRISMATIC_RANGE
        q[:, column] = rng.uniform(-limit, limit, samples)
    v = rng.normal(0.0, RATE_SCALE, (samples, robot.n))
    u = rng.normal(0.0, INPUT_SCALE, samples)
    return JointSamples(q, v, u)


def joint_state_sets(robot: ChainRobot, samples: JointSamples) -> dict[str, tuple]:
    """``{state set: (q, v, τ)}`` in joint coordinates, τ on the actuated joint (see the module docstring)."""
    zero = np.zeros_like(samples.v)
    unit_force = np.zeros_like(samples.v)
    unit_force[:, robot.actuated] = 1.0
    force = unit_force * samples.u[:, None]
    return {
        "full": (samples.q, samples.v, force), "rest": (samples.q, zero, np.zeros_like(force)),
        "drift": (samples.q, samples.v, np.zeros_like(force)), "unit": (samples.q, samples.v, unit_force),
    }


def engine_terms(engines: dict[str, object], robot: ChainRobot, samples: JointSamples) -> dict[str, dict[str, JointSpaceTerms]]:
    """``{state set: {engine: terms}}`` at the four state sets."""
    return {name: evaluate_engines(engines, q, v, tau) for name, (q, v, tau) in joint_state_sets(robot, samples).items()}


def input_sign(joint_map: DerivationJointMap, actuated: int) -> float:
    """σ: +1 when the actuated joint turns with the derivation's coordinate that it mostly moves
    (the diagonal entry of A, or the largest of its row when that is zero), else −1."""
    row = joint_map.a[actuated]
    pivot = row[actuated] if row[actuated] != 0.0 else row[np.argmax(np.abs(row))]
    return 1.0 if pivot > 0 else -1.0


def truth_in_derivation_coordinates(
    terms: dict[str, JointSpaceTerms], samples: JointSamples, joint_map: DerivationJointMap, actuated: int,
) -> dict[str, dict[str, NDArray[np.float64]]]:
    """``{state set: {group: values}}`` of one engine's terms, in the derivation's coordinates.

    ``terms`` maps each state set to that engine's :class:`JointSpaceTerms`. Shapes: M (N, n, n),
    bias, gravity, accelerations (N, n), f, g (N, 2n), energies (N,).
    """
    a, inverse = joint_map.a, joint_map.inverse
    sigma = input_sign(joint_map, actuated)
    _, v_derivation = joint_map.joint_to_derivation(samples.q, samples.v)
    drift = terms["drift"].accelerations @ inverse.T
    input_field = sigma * (terms["unit"].accelerations - terms["drift"].accelerations) @ inverse.T
    out = {}
    for name, term in terms.items():
        velocity = np.zeros_like(v_derivation) if name == "rest" else v_derivation
        out[name] = {
            "M": np.einsum("ji,njk,kl->nil", a, term.mass_matrix, a),
            "bias": term.bias @ a,
            "gravity": term.gravity @ a,
            "accelerations": term.accelerations @ inverse.T,
            "f": np.concatenate([velocity, drift if name != "rest" else terms["rest"].accelerations @ inverse.T], axis=1),
            "g": np.concatenate([np.zeros_like(velocity), input_field], axis=1),
            "kinetic_energy": term.kinetic_energy,
            "potential_energy": term.potential_energy,
        }
    return out


def derivation_inputs(samples: JointSamples, joint_map: DerivationJointMap, actuated: int) -> dict[str, tuple]:
    """``{state set: (q, v, u)}`` in the derivation's coordinates (u = σ u_joint)."""
    sigma = input_sign(joint_map, actuated)
    q, v = joint_map.joint_to_derivation(samples.q, samples.v)
    zero = np.zeros_like(v)
    return {
        "full": (q, v, sigma * samples.u), "rest": (q, zero, np.zeros(len(q))),
        "drift": (q, v, np.zeros(len(q))), "unit": (q, v, np.full(len(q), sigma)),
    }


# -- several parameter points -------------------------------------------------------------------

#: Besides the file's own parameters, the truth is computed at this many seeded *other*
#: parameter points when the robot can be regenerated from its parameters (a kind, or a bundled
#: URDF generated from one): a formula that agrees at one point only by coincidence — c2 = m1 lc2²
#: and m2 lc2² are equal when m1 = 1 kg — disagrees at the others.
PARAMETER_POINTS = 2
#: States per other parameter point.
POINT_SAMPLES = 24
#: Each parameter of another point is the file's value times a factor uniform in this range
#: (redrawn, up to :data:`POINT_DRAWS` times, until the parameters are valid for the kind).
PERTURBATION_RANGE = (0.8, 1.25)
POINT_DRAWS = 50
#: Of the file's own states, this many lead the screening set (then every other point's first half).
SCREENING_OWN_SAMPLES = 24


@dataclass(frozen=True)
class Evidence:
    """States of every parameter point, one after the other, with each sample's parameters.

    ``parameters`` maps each derivation parameter to its value per sample (N,); ``terms`` is
    ``{state set: {engine: JointSpaceTerms}}``; ``point`` (N,) numbers the parameter point of each
    sample (0: the file's own); ``screening`` indexes the states used to screen candidates.
    """

    samples: JointSamples
    parameters: dict[str, NDArray[np.float64]]
    terms: dict[str, dict[str, JointSpaceTerms]]
    point: NDArray[np.int64]
    screening: NDArray[np.int64]
    labels: tuple[str, ...]

    def take(self, indices) -> "Evidence":
        indices = np.asarray(indices)
        samples = JointSamples(self.samples.q[indices], self.samples.v[indices], self.samples.u[indices])
        return Evidence(
            samples, {name: values[indices] for name, values in self.parameters.items()},
            {name: {engine: terms.take(indices) for engine, terms in engines.items()} for name, engines in self.terms.items()},
            self.point[indices], np.arange(len(indices)), self.labels,
        )

    def screen(self) -> "Evidence":
        return self.take(self.screening)

    def engine(self, name: str) -> dict[str, JointSpaceTerms]:
        """``{state set: terms}`` of one engine."""
        return {state_set: engines[name] for state_set, engines in self.terms.items()}


def collect_evidence(points: list[tuple[str, dict[str, float], ChainRobot, dict[str, object], int]], *, seed: int) -> Evidence:
    """Sample and evaluate every point: ``(label, parameters, robot, engines, samples)``; the
    first point is the file's own. Each point's states come from its own seeded stream."""
    parts, parameter_parts, labels, point_of, screening, offset = [], [], [], [], [], 0
    for index, (label, parameters, robot, engines, count) in enumerate(points):
        samples = sample_joint_states(robot, count, seed=seed if index == 0 else hash_seed(seed, index))
        parts.append((samples, engine_terms(engines, robot, samples)))
        parameter_parts.append({name: np.full(count, value) for name, value in parameters.items()})
        labels.append(label)
        point_of.append(np.full(count, index))
        lead = SCREENING_OWN_SAMPLES if index == 0 else max(1, count // 2)
        screening.append(offset + np.arange(min(lead, count)))
        offset += count
    samples = JointSamples(*(np.concatenate([getattr(part[0], name) for part in parts]) for name in ("q", "v", "u")))
    terms = {
        state_set: {engine: JointSpaceTerms.concatenate([part[1][state_set][engine] for part in parts])
                    for engine in parts[0][1][state_set]}
        for state_set in STATE_SETS
    }
    parameters = {name: np.concatenate([part[name] for part in parameter_parts]) for name in parameter_parts[0]}
    return Evidence(samples, parameters, terms, np.concatenate(point_of), np.concatenate(screening), tuple(labels))


def hash_seed(seed: int, index: int) -> list[int]:
    """The seed of parameter point ``index``'s stream: numpy's SeedSequence of (seed, index)."""
    return [int(seed), int(index)]


def perturbed_parameters(parameters: dict[str, float], names: tuple[str, ...], *, seed: int, index: int, valid) -> dict[str, float] | None:
    """The file's parameters with each of ``names`` scaled by a seeded factor (see
    :data:`PERTURBATION_RANGE`), redrawn until ``valid(parameters)`` is true; None if it never is."""
    rng = np.random.default_rng([int(seed), int(index), 7])
    low, high = PERTURBATION_RANGE
    for _ in range(POINT_DRAWS):
        trial = dict(parameters)
        for name in names:
            trial[name] = float(parameters[name] * rng.uniform(low, high))
        if valid(trial):
            return trial
    return None

"""How far a real two-link URDF is from the textbook model class, and what that does to each term.

A textbook two-link derivation assumes two rigid links on parallel revolute axes, each centre of
mass on its link's axis, gravity in the plane of motion. A real URDF rarely is exactly that:
example-robot-data's double pendulum has link 1's centre of mass 2 µm off the link axis. The
engines model the URDF as it is, so a derivation that is right *for the model class* misses them
by the size of the departure — which is no mistake of the derivation.

:func:`class_model_terms` identifies the class's parameters from the URDF's geometry
(:func:`qtoolkit.robots.identification.identify_planar_geometry` and
:func:`~qtoolkit.robots.identification.params_from_geometry`, the identification
``qtoolkit crosscheck`` uses) and evaluates the class model
(:class:`qtoolkit.model.dynamics.AcrobotModel`) at the same joint states as the engines. Its
distance from the engines, entry by entry, is the departure's *effect on each term*; the check
then accepts an entry that misses the engines by no more than :data:`DEPARTURE_MARGIN` times that
effect, and says so.
"""

from __future__ import annotations

import numpy as np

from qtoolkit.core.conventions import JointAngleMap
from qtoolkit.robots.joint_space import ChainRobot, JointSpaceTerms

__all__ = ["DEPARTURE_MARGIN", "class_model_terms"]

#: An entry within this multiple of the departure's effect (plus the verdict tolerance) agrees
#: "within the URDF's departure from the model class": the effect is measured at the same states,
#: so a factor of a few covers the difference between the derivation's and the class model's
#: rounding; a real mistake is orders of magnitude larger.
DEPARTURE_MARGIN = 4.0


def class_model_terms(robot: ChainRobot, states: dict[str, tuple]) -> tuple[dict[str, JointSpaceTerms], dict[str, object]] | None:
    """The model class's terms at ``states`` (``{set: (q, v, tau)}`` in joint coordinates) and the
    identified geometry's departures, or None when the robot is not two revolute joints."""
    if robot.n != 2 or robot.joint_kinds != ("revolute", "revolute"):
        return None
    from qtoolkit.model.dynamics import AcrobotModel
    from qtoolkit.robots.identification import identify_planar_geometry, params_from_geometry
    from qtoolkit.robots.pinocchio_adapter import PinocchioAdapter, build_pinocchio_model

    adapter = PinocchioAdapter(build_pinocchio_model(robot.document, gravity=robot.gravity))
    geometry = identify_planar_geometry(adapter, robot.path)
    damping = np.asarray(adapter.model.damping, dtype=float)
    params = params_from_geometry(geometry, damping=(float(damping[0]), float(damping[1])), path=robot.path)
    identified = geometry.joint_angle_map()
    # The class's joint offsets are multiples of π/2 (those a derivation's map can state); the
    # rest of the identified offset (link 2's centre of mass a few nrad off its joint line) is
    # part of the departure, so it is left out of the class model.
    snapped = tuple(float(np.round(offset / (np.pi / 2)) * (np.pi / 2)) for offset in identified.offset)
    angle_map = JointAngleMap(sign=identified.sign, offset=snapped)
    sign = np.asarray(angle_map.sign, dtype=float)
    model = AcrobotModel(params)
    terms = {}
    for name, (q, v, tau) in states.items():
        x = angle_map.urdf_to_paper(q, v)
        mass = model.mass_matrix(x[:, :2]) * sign[:, None] * sign[None, :]
        coriolis = model.bias(x) * sign
        gravity = model.gravity(x[:, :2]) * sign
        viscous = damping * v
        accelerations = np.linalg.solve(mass, (tau - coriolis - viscous - gravity)[..., None])[..., 0]
        kinetic = 0.5 * np.einsum("ni,nij,nj->n", v, mass, v)
        terms[name] = JointSpaceTerms(mass, coriolis + viscous, gravity, accelerations, kinetic,
                                      model.potential_energy(x[:, :2]))
    departure = {
        "link2_centre_angle_rad": float(np.max(np.abs(np.subtract(identified.offset, snapped)))),
        "gravity_tilt_rad": geometry.gravity_tilt(),
        "link1_centre_angle_rad": geometry.link1_centre_angle(),
        "link1_centre_offset_m": geometry.link1_centre_offset(),
    }
    return terms, {"identified_parameters": params.as_dict(), "departure": departure}

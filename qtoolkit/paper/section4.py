"""Section IV, "Numerical simulation", as printed: gains, eigenvalue claim, initial states, observations."""

from __future__ import annotations

import numpy as np

__all__ = [
    "GAINS_AS_PRINTED", "CLAIMED_EIGENVALUES", "INITIAL_STATES_AS_PRINTED", "SIMULATION_DURATION",
    "OBSERVATIONS_AS_PRINTED"
]

#: "…the gains determined so that all four eigenvalues are at −1, which results in
#: k1 = 10, k2 = 1, k3 = 1, k4 = 1."
GAINS_AS_PRINTED = (10.0, 1.0, 1.0, 1.0)
CLAIMED_EIGENVALUES = (-1.0, -1.0, -1.0, -1.0)

#: The three initial states of Figs. 2 and 3, in the paper's x (x1 from the upward vertical).
INITIAL_STATES_AS_PRINTED: dict[str, tuple[float, float, float, float]] = {
    "swing-up from hanging": (np.pi, 0.0, 0.0, 0.0),
    "swing-up from perturbed hanging": (np.pi, 0.1, -0.2, -0.3),
    "stabilization from arbitrary state": (np.pi / 2, np.pi / 2, 1.0, 1.0),
}

#: The simulations' horizon in Figs. 2 and 3 [s] (the brief's reading of the figures).
SIMULATION_DURATION = 30.0

#: Observations 1)–3) of Section IV, verbatim.
OBSERVATIONS_AS_PRINTED = {
    "observation_1": "The trajectories first come together before converging to the origin.",
    "observation_2": "The angular velocities x3 and x4 reach very large values in all three cases, "
    "which calls for smaller controller gains.",
    "observation_3": "Since sharp changes in angular velocities require large torques, the controller "
    "gains require tuning before practical implementation.",
}

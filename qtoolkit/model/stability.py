"""Linear stability of an equilibrium from the eigenvalues of its Jacobian: the one classifier.

The vocabulary, used by every check and study:

* ``"unstable"``: an eigenvalue with real part > tolerance;
* ``"asymptotically stable"``: every real part < −tolerance;
* ``"stable (not asymptotically)"``: marginal eigenvalues, and the potential energy has a strict
  minimum there (Lagrange–Dirichlet, for a conservative mechanical system; only when its
  Hessian's eigenvalues are given);
* ``"undetermined"``: marginal, and linearisation cannot decide.

The tolerance is relative to the largest eigenvalue modulus (at least 1), and depends on how
accurately the Jacobian is known: see the constants below.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE", "EXACT_JACOBIAN_TOLERANCE", "STABILITY_CLASSES",
    "STABLE_CLASSES", "classify_stability"
]

STABILITY_CLASSES = ("unstable", "asymptotically stable", "stable (not asymptotically)", "undetermined")
#: The classes that count as "stable" when a printed claim says so.
STABLE_CLASSES = frozenset({"asymptotically stable", "stable (not asymptotically)"})

#: Relative tolerance on real parts for a Jacobian evaluated from exact expressions (rounding only).
EXACT_JACOBIAN_TOLERANCE = 1e-9
#: Relative tolerance on real parts for a central-difference Jacobian (accurate to about 1e-6).
CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE = 1e-6


def classify_stability(
    eigenvalues: ArrayLike, *, tolerance: float, potential_hessian_eigenvalues: ArrayLike | None = None
) -> str:
    """One of :data:`STABILITY_CLASSES` from the Jacobian's eigenvalues (see the module docstring).

    ``tolerance`` is relative to max(1, max |λ|): pass :data:`EXACT_JACOBIAN_TOLERANCE` or
    :data:`CENTRAL_DIFFERENCE_JACOBIAN_TOLERANCE` for the Jacobian at hand.
    """
    eigenvalues = np.asarray(eigenvalues, dtype=complex)
    scale = max(1.0, float(np.max(np.abs(eigenvalues))))
    largest_real = float(np.max(eigenvalues.real))
    if largest_real > tolerance * scale:
        return "unstable"
    if largest_real < -tolerance * scale:
        return "asymptotically stable"
    if potential_hessian_eigenvalues is not None and float(np.min(potential_hessian_eigenvalues)) > 0:
        return "stable (not asymptotically)"
    return "undetermined"

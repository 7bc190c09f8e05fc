"""Which controller a run uses: :class:`ControllerChoice`, and the one factory that builds it.

Every command and study names its controller with a :class:`ControllerChoice` and turns it into
the Drake-side controller (a :class:`qtoolkit.sim.diagram.ControllerSpec`: a factory of Drake
systems plus the same law in numpy) with :func:`make_controller`. The controllers:

``quotient``
    The quotient-method law (:class:`qtoolkit.control.quotient.QuotientControllerSpec`), designed
    on the plant's own c1…c5 and g (damping is not modelled), in an angle treatment, with gains.
``spong``
    The toolkit's re-implementation of Drake's energy swing-up with LQR balancing
    (:class:`qtoolkit.control.spong.SpongControllerSpec`), designed on the plant's own
    parameters, damping included, with Drake's gains, or with the
    :class:`~qtoolkit.control.spong.SpongControllerParameters` (gains, LQR weights, threshold and
    torque bound) the choice carries, e.g. those tuned for one arm
    (:func:`qtoolkit.studies.comparison.tuned_spong.tuned_spong_choice`).
``drake_spong``
    Drake's own ``AcrobotSpongController`` (:class:`qtoolkit.control.spong.DrakeSpongControllerSpec`),
    whose design model is always Drake's default acrobot whatever the plant.

A choice may also carry an external torque limit ±``torque_limit`` [N·m], applied in the diagram
(Drake's ``Saturation``) by whoever simulates it; the Spong controllers saturate at their own
bound themselves (±20 N·m with Drake's parameters), as Drake's does. The batch studies run a choice through the compiled kernel of its
:attr:`ControllerChoice.family`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.method.backward import ANGLE_TREATMENTS, AngleTreatment, check_gains
from qtoolkit.paper.section4 import GAINS_AS_PRINTED

if TYPE_CHECKING:
    from qtoolkit.control.spong import SpongControllerParameters

__all__ = [
    "CONTROLLER_NAMES", "PLANT_DESIGNED_CONTROLLERS", "KERNEL_FAMILIES", "MAX_GAIN", "ControllerName",
    "ControllerChoice", "check_gain_limit", "make_controller", "choice_from_name", "closed_loop_field"
]

ControllerName = Literal["quotient", "spong", "drake_spong"]
#: Every controller a :class:`ControllerChoice` can name.
CONTROLLER_NAMES: tuple[ControllerName, ...] = ("quotient", "spong", "drake_spong")
#: The controllers designed on the simulated plant's own parameters, which a command given one
#: plant can build by name (:func:`choice_from_name`); ``drake_spong`` always uses Drake's
#: default acrobot, so it is chosen only where plants are compared.
PLANT_DESIGNED_CONTROLLERS: tuple[ControllerName, ...] = ("quotient", "spong")
#: The batch kernels' controller families, one per quotient angle treatment and one for Spong.
KERNEL_FAMILIES: tuple[str, ...] = (*(f"quotient_{angles}" for angles in ANGLE_TREATMENTS), "spong")

_SHORT_LABELS = {"spong": "spong (re-impl.)", "drake_spong": "Drake spong"}

#: Largest quotient gain k1…k4 accepted [the paper's units; k2…k4 in 1/s]. The closed loop's
#: eigenvalues at the upright are −k1/(c1 + c2 + 2c3), −k2, −k3, −k4 (Section IV), so 1e6 is a
#: time constant of about a microsecond, 1e4 times below the 10 ms log period and at least 2e4
#: times the gains any study uses (tune draws k1 ≤ 50, k2…k4 ≤ 10). The law multiplies gains
#: together (up to k1·k2·k3·k4), so far past this it overflows double precision: with
#: 1e308,1,1,1 Drake's Linearize and LAPACK failed and a simulation hung at ever smaller steps.
MAX_GAIN = 1e6


def check_gain_limit(gains: ArrayLike) -> tuple[float, float, float, float]:
    """:func:`qtoolkit.method.backward.check_gains`, and each gain at most :data:`MAX_GAIN` (one-line InputError)."""
    values = check_gains(gains)
    for index, value in enumerate(values):
        if value > MAX_GAIN:
            raise InputError(
                f"gain k{index + 1} = {value:g} exceeds the limit of {MAX_GAIN:g} (the closed-loop eigenvalues "
                "at the upright are about −k [1/s]; far past it the law overflows double precision)"
            )
    return values


@dataclass(frozen=True)
class ControllerChoice:
    """One controller configuration: which law, its angle treatment and gains, a torque limit.

    Parameters
    ----------
    name : {"quotient", "spong", "drake_spong"}
        See the module docstring.
    angles : {"unwrapped", "wrapped"} or None
        The quotient law's angle treatment (:data:`qtoolkit.method.backward.ANGLE_TREATMENTS`);
        required for ``quotient``, None for the others.
    gains : 4 floats or None
        k1…k4 of the quotient law, positive, finite and at most :data:`MAX_GAIN`; None for ``quotient`` means the paper's
        :data:`qtoolkit.paper.section4.GAINS_AS_PRINTED` (stored as such). The Spong controllers
        take none (their gains are ``spong_parameters``).
    torque_limit : float or None
        An external saturation ±torque_limit [N·m] in the diagram, positive and finite; None: no
        limit beyond the controller's own.
    spong_parameters : SpongControllerParameters or None
        ``spong`` only: the energy and PD gains, LQR weights, balancing threshold and the law's own
        torque bound [N·m]; None means Drake's
        (:meth:`~qtoolkit.control.spong.SpongControllerParameters.drake_default`).
    tuned_for : str or None
        The name of the plant the choice was made for, e.g. the plant ``spong_parameters`` were
        tuned on: the comparison runs such a choice on that plant only. None: any plant.

    Raises
    ------
    InputError
        for an unknown name, a missing or unknown angle treatment, angles or gains given to a
        Spong controller, Spong parameters given to another, bad gains or a bad torque limit.
    """

    name: ControllerName
    angles: AngleTreatment | None = None
    gains: tuple[float, float, float, float] | None = None
    torque_limit: float | None = None
    spong_parameters: "SpongControllerParameters | None" = None
    tuned_for: str | None = None

    def __post_init__(self) -> None:
        if self.name not in CONTROLLER_NAMES:
            raise InputError(f"unknown controller {self.name!r}; expected one of {', '.join(CONTROLLER_NAMES)}")
        if self.name == "quotient":
            if self.angles not in ANGLE_TREATMENTS:
                treatments = " or ".join(repr(angles) for angles in ANGLE_TREATMENTS)
                raise InputError(f"the quotient controller needs angles={treatments}, got {self.angles!r}")
            object.__setattr__(self, "gains", check_gain_limit(GAINS_AS_PRINTED if self.gains is None else self.gains))
        else:
            for option in ("angles", "gains"):
                if getattr(self, option) is not None:
                    raise InputError(f"{option} apply to the quotient controller only, not {self.name!r}")
        self._check_spong_parameters()
        if self.torque_limit is not None and not (math.isfinite(self.torque_limit) and self.torque_limit > 0):
            raise InputError(f"torque limit must be positive and finite, got {self.torque_limit!r} N·m")

    def _check_spong_parameters(self) -> None:
        if self.tuned_for is not None and not (isinstance(self.tuned_for, str) and self.tuned_for):
            raise InputError(f"tuned_for must be a plant name, got {self.tuned_for!r}")
        if self.spong_parameters is None:
            return
        if self.name != "spong":
            raise InputError(f"spong_parameters apply to the spong controller only, not {self.name!r}")
        from qtoolkit.control.spong import SpongControllerParameters

        if not isinstance(self.spong_parameters, SpongControllerParameters):
            raise InputError(f"spong_parameters must be SpongControllerParameters, got {self.spong_parameters!r}")

    @classmethod
    def quotient(cls, angles: AngleTreatment, gains: ArrayLike = GAINS_AS_PRINTED, *,
                 torque_limit: float | None = None) -> "ControllerChoice":
        """The quotient law in treatment ``angles`` with ``gains`` (default the paper's)."""
        return cls("quotient", angles=angles, gains=tuple(gains), torque_limit=torque_limit)

    @classmethod
    def spong(cls, *, torque_limit: float | None = None, parameters: "SpongControllerParameters | None" = None,
              tuned_for: str | None = None) -> "ControllerChoice":
        """The re-implemented Spong controller, designed on the plant's parameters, with Drake's
        gains and ±20 N·m or with ``parameters`` (tuned for the plant named ``tuned_for``, if given)."""
        return cls("spong", torque_limit=torque_limit, spong_parameters=parameters, tuned_for=tuned_for)

    @classmethod
    def drake_spong(cls, *, torque_limit: float | None = None) -> "ControllerChoice":
        """Drake's own ``AcrobotSpongController`` (designed on Drake's default acrobot)."""
        return cls("drake_spong", torque_limit=torque_limit)

    @property
    def uses_paper_gains(self) -> bool:
        """Whether this is the quotient law with the paper's k = (10, 1, 1, 1)."""
        return self.name == "quotient" and self.gains == GAINS_AS_PRINTED

    @property
    def label(self) -> str:
        """A short name for tables, e.g. ``"quotient unwrapped |u|≤20"``; other than the paper's
        gains are named, e.g. ``"quotient wrapped k = 5, 1, 1, 1"``."""
        if self.name == "quotient":
            text = f"quotient {self.angles}"
            if not self.uses_paper_gains:
                text += f" k = {_gains_text(self.gains)}"
        elif self.spong_parameters is not None:
            kind = "tuned" if self.tuned_for is not None else "own gains"
            text = f"spong {kind} ±{self.spong_parameters.torque_bound:.3g}"
        else:
            text = _SHORT_LABELS[self.name]
        if self.torque_limit is not None:
            text += f" |u|≤{self.torque_limit:g}"
        return text

    @property
    def long_label(self) -> str:
        """The controller with its gains, without the torque limit, e.g.
        ``"quotient (unwrapped, k = 10, 1, 1, 1)"`` or ``"Spong (Drake's gains, LQR on the design model)"``."""
        if self.name == "quotient":
            return f"quotient ({self.angles}, k = {_gains_text(self.gains)})"
        if self.name == "spong" and self.spong_parameters is not None:
            bound = f"±{self.spong_parameters.torque_bound:.3g} N·m"
            if self.tuned_for is not None:
                return f"Spong tuned for {self.tuned_for} (searched gains, {bound})"
            return f"Spong (given gains, {bound}, LQR on the design model)"
        if self.name == "spong":
            return "Spong (Drake's gains, LQR on the design model)"
        return "Drake's AcrobotSpongController (Drake's default acrobot)"

    @property
    def family(self) -> str:
        """The batch kernel family (:data:`KERNEL_FAMILIES`): ``"quotient_<angles>"`` or ``"spong"``.

        Raises InputError for ``drake_spong``, which runs only in Drake diagrams.
        """
        if self.name == "quotient":
            return f"quotient_{self.angles}"
        if self.name == "spong":
            return "spong"
        raise InputError("Drake's own Spong controller has no batch kernel; choose spong (the re-implementation)")

    def design_description(self, plant_name: str) -> str:
        """Which model the controller is designed on, in words, for a plant called ``plant_name``."""
        if self.name == "drake_spong":
            return "Drake defaults (b = 0.1)"
        if self.name == "quotient":
            return f"{plant_name} (c1…c5, g; damping not modelled)"
        if self.spong_parameters is not None:
            return f"{plant_name} (incl. damping), {'tuned' if self.tuned_for is not None else 'given'} gains"
        return f"{plant_name} (incl. damping)"


def _gains_text(gains: tuple[float, ...]) -> str:
    return ", ".join(f"{k:g}" for k in gains)


def make_controller(choice: ControllerChoice, params: AcrobotParams):
    """The ControllerSpec of ``choice`` for a plant with parameters ``params``.

    The quotient and re-implemented Spong controllers are designed on ``params`` (the Spong one
    with the choice's ``spong_parameters``, Drake's by default); Drake's Spong controller always on
    Drake's default acrobot. The choice's torque limit is not part of the controller: pass it to
    the simulation.

    Returns
    -------
    QuotientControllerSpec, SpongControllerSpec or DrakeSpongControllerSpec
    """
    if choice.name == "quotient":
        from qtoolkit.control.quotient import QuotientControllerSpec

        return QuotientControllerSpec(params, choice.gains, angles=choice.angles)
    from qtoolkit.control.spong import DrakeSpongControllerSpec, SpongControllerSpec

    if choice.name == "spong":
        return SpongControllerSpec(params, controller_parameters=choice.spong_parameters)
    return DrakeSpongControllerSpec()


def choice_from_name(name: str, *, gains: ArrayLike | None = None,
                     angles: AngleTreatment | None = None) -> ControllerChoice:
    """The choice a command builds from ``--controller``, ``--gains`` and ``--angles``.

    ``quotient``: ``gains`` default the paper's, ``angles`` default ``"unwrapped"``. ``spong``
    takes neither. Only :data:`PLANT_DESIGNED_CONTROLLERS` are accepted.
    """
    if name not in PLANT_DESIGNED_CONTROLLERS:
        raise InputError(f"unknown controller {name!r}; expected one of {', '.join(PLANT_DESIGNED_CONTROLLERS)}")
    if name == "quotient":
        return ControllerChoice("quotient", angles=angles or "unwrapped", gains=None if gains is None else tuple(gains))
    if gains is not None or angles is not None:
        raise InputError("--gains and --angles belong to the quotient controller, not to spong")
    return ControllerChoice("spong")


def closed_loop_field(controller, plant: AcrobotParams, *,
                      torque_limit: float | None = None) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
    """F(x) = f(x) + g(x) u(x): the continuous closed loop of ``controller`` on ``plant``'s derived model.

    Parameters
    ----------
    controller : ControllerSpec
        Its numpy ``torque_paper`` is evaluated (e.g. from :func:`make_controller`).
    plant : AcrobotParams
        The simulated plant (:class:`qtoolkit.model.dynamics.AcrobotModel`, damping included).
    torque_limit : float or None
        u clipped to ±torque_limit [N·m] before it enters the plant.

    Returns
    -------
    callable
        Paper states x of shape (..., 4) → ẋ of the same shape.
    """
    from qtoolkit.model.dynamics import AcrobotModel

    model = AcrobotModel(plant)

    def field(x: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.asarray(controller.torque_paper(x), dtype=float)
        if torque_limit is not None:
            u = np.clip(u, -torque_limit, torque_limit)
        return model.xdot(x, u)

    return field

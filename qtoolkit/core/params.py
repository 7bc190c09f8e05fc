"""Physical parameters of a two-link acrobot: the one source of truth for their values and units.

Every study in qtoolkit takes an :class:`AcrobotParams`; nothing else holds a mass or a length.
The lumped constants c1–c5 of the paper's Section II are *derived* here from the toolkit's own
Lagrangian (see :mod:`qtoolkit.model.derivation`, whose symbolic identification a test compares with
:meth:`AcrobotParams.lumped_constants`); the paper's printed formulas live, untouched, in
:mod:`qtoolkit.paper.section2`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

from qtoolkit.core.errors import InputError

__all__ = [
    "AcrobotParams", "LumpedConstants", "TABLE1_ASSUMPTION", "UNITS", "from_drake_params",
    "parameter_table_rows"
]

#: Units of every field, used for tables and error messages.
UNITS: dict[str, str] = {
    "m1": "kg", "m2": "kg", "l1": "m", "l2": "m", "lc1": "m", "lc2": "m", "I1": "kg·m²", "I2": "kg·m²",
    "g": "m/s²", "b1": "N·m·s/rad", "b2": "N·m·s/rad",
}


class LumpedConstants(NamedTuple):
    """The paper's c1–c5 (Section II), as the toolkit derives them from the Lagrangian.

    With x1 measured from the upright and x2 the elbow angle,

    .. math::

        M(q) = \\begin{pmatrix} c_1 + c_2 + 2 c_3 \\cos x_2 & c_2 + c_3 \\cos x_2 \\\\
                                c_2 + c_3 \\cos x_2 & c_2 \\end{pmatrix},\\qquad
        V(q) = g\\,(c_4 \\cos x_1 + c_5 \\cos(x_1 + x_2)).

    Units: c1, c2, c3 in kg·m²; c4, c5 in kg·m.
    """

    c1: float
    c2: float
    c3: float
    c4: float
    c5: float


@dataclass(frozen=True)
class AcrobotParams:
    """Parameters of the planar acrobot, SI units.

    Parameters
    ----------
    m1, m2 : float
        Link masses [kg].
    l1, l2 : float
        Link lengths, joint to joint and joint to tip [m]. ``l2`` does not enter the dynamics;
        it is kept for drawings and URDF generation.
    lc1, lc2 : float
        Distance from each link's proximal joint to its centre of mass, along the link [m].
    I1, I2 : float
        Moment of inertia of each link about *its centre of mass*, about the joint axis [kg·m²].
    g : float
        Gravitational acceleration [m/s²], default 9.81.
    b1, b2 : float
        Viscous damping at the shoulder and the elbow [N·m·s/rad], default 0. The damping
        torque is ``-b_i * qdot_i``.

    Raises
    ------
    qtoolkit.core.errors.InputError
        (a :class:`ValueError`) for a non-finite value, a non-positive mass, length or inertia,
        a negative damping or gravity, or a centre of mass outside its link.
    """

    m1: float
    m2: float
    l1: float
    l2: float
    lc1: float
    lc2: float
    I1: float
    I2: float
    g: float = 9.81
    b1: float = 0.0
    b2: float = 0.0

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"AcrobotParams.{field.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"AcrobotParams.{field.name} must be finite, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        for name in ("m1", "m2", "l1", "l2", "I1", "I2"):
            if (value := getattr(self, name)) <= 0.0:
                raise InputError(f"AcrobotParams.{name} must be positive, got {value!r} {UNITS[name]}")
        for name in ("g", "b1", "b2"):
            if getattr(self, name) < 0.0:
                raise InputError(f"AcrobotParams.{name} must not be negative, got {getattr(self, name)!r}")
        for centre, length in (("lc1", "l1"), ("lc2", "l2")):
            if not 0.0 <= getattr(self, centre) <= getattr(self, length):
                raise InputError(f"AcrobotParams.{centre} = {getattr(self, centre)!r} m lies outside its "
                                 f"link [0, {length} = {getattr(self, length)!r} m]")

    # -- named parameter sets ---------------------------------------------------------------

    @classmethod
    def table1(cls) -> "AcrobotParams":
        """The paper's Table I: l1 = 1 m, l2 = 2 m, m1 = 1 kg, m2 = 2 kg, I1 = 0.083 kg·m²,
        I2 = 0.667 kg·m², no damping.

        Table I gives no centre-of-mass distances. I1 ≈ m1 l1²/12 and I2 ≈ m2 l2²/12 are the
        inertias of uniform rods, so the toolkit *assumes* lc1 = l1/2 and lc2 = l2/2
        (see :data:`TABLE1_ASSUMPTION`).
        """
        l1, l2 = 1.0, 2.0
        return cls(m1=1.0, m2=2.0, l1=l1, l2=l2, lc1=l1 / 2, lc2=l2 / 2, I1=0.083, I2=0.667)

    @classmethod
    def drake_default(cls) -> "AcrobotParams":
        """The defaults of ``pydrake.examples.AcrobotParams()`` (damping b1 = b2 = 0.1 included).

        Values are read from pydrake at call time. Drake's parameters have no ``l2`` (it does not
        enter the dynamics); the toolkit sets l2 = 2 lc2, the length drawn by Drake's
        ``Acrobot.urdf``.
        """
        from pydrake.examples import AcrobotParams as DrakeAcrobotParams

        return from_drake_params(DrakeAcrobotParams())

    # -- derived quantities -------------------------------------------------------------------

    def lumped_constants(self) -> LumpedConstants:
        """c1–c5 as derived by the toolkit (not as printed; see :mod:`qtoolkit.paper.section2`)."""
        return LumpedConstants(
            c1=self.m1 * self.lc1**2 + self.m2 * self.l1**2 + self.I1,
            c2=self.m2 * self.lc2**2 + self.I2,
            c3=self.m2 * self.l1 * self.lc2,
            c4=self.m1 * self.lc1 + self.m2 * self.l1,
            c5=self.m2 * self.lc2,
        )

    def as_dict(self) -> dict[str, float]:
        """Field name → value, in declaration order."""
        return {field.name: getattr(self, field.name) for field in fields(self)}

    def replace(self, **changes: float) -> "AcrobotParams":
        """A copy with some fields changed (validated like a new instance)."""
        values = self.as_dict()
        unknown = set(changes) - set(values)
        if unknown:
            raise InputError(f"AcrobotParams has no field(s) {sorted(unknown)}")
        values.update(changes)
        return AcrobotParams(**values)


#: The assumption the toolkit makes about Table I, to be shown wherever its parameters are.
TABLE1_ASSUMPTION = (
    "Table I gives no centre-of-mass distances; the toolkit assumes uniform rods "
    "(I1 = m1 l1²/12, I2 = m2 l2²/12 as Table I implies), so lc1 = l1/2 and lc2 = l2/2."
)


def from_drake_params(drake_params) -> AcrobotParams:
    """Convert a ``pydrake.examples.AcrobotParams`` (Ic1, Ic2, gravity, ...) to AcrobotParams."""
    return AcrobotParams(
        m1=drake_params.m1(), m2=drake_params.m2(), l1=drake_params.l1(), l2=2.0 * drake_params.lc2(),
        lc1=drake_params.lc1(), lc2=drake_params.lc2(), I1=drake_params.Ic1(), I2=drake_params.Ic2(),
        g=drake_params.gravity(), b1=drake_params.b1(), b2=drake_params.b2(),
    )


def parameter_table_rows(params: AcrobotParams) -> list[tuple[str, float, str]]:
    """(name, value, unit) rows for printing, generated from the single source above."""
    return [(name, value, UNITS[name]) for name, value in params.as_dict().items()]

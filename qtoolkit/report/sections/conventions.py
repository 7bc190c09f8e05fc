"""Conventions: the three angle conventions, with a drawing of the acrobot, and the lumped constants."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Arc

from qtoolkit.checks.display import readable, report_latex
from qtoolkit.core.params import TABLE1_ASSUMPTION
from qtoolkit.report.blocks import Anchor, Figure, Heading, Math, SectionOutput, Table, Text

__all__ = ["acrobot_drawing", "build"]


def acrobot_drawing(params, *, x1: float = 0.55, x2: float = 0.75) -> MplFigure:
    """The arm at paper angles (x1, x2), drawn to scale, with the three angle references."""
    figure = MplFigure(figsize=(6.0, 5.2))
    axes = figure.add_subplot()
    elbow = params.l1 * np.array([np.sin(x1), np.cos(x1)])
    tip = elbow + params.l2 * np.array([np.sin(x1 + x2), np.cos(x1 + x2)])
    reach = params.l1 + params.l2
    grey = "#666666"
    axes.plot([0, 0], [0, reach], "--", color=grey, linewidth=0.8)
    axes.plot([0, 0], [0, -0.55 * reach], ":", color=grey, linewidth=0.9)
    axes.plot([-0.55 * reach, 0], [0, 0], "-.", color=grey, linewidth=0.8)
    axes.text(0.05, reach, "upward vertical: $x_1 = 0$ (upright)", fontsize=8, va="top", color=grey)
    axes.text(-0.05, -0.55 * reach, r"downward vertical: $\theta_1 = 0$ (hanging)", fontsize=8, va="bottom", ha="right",
              color=grey)
    axes.text(-0.55 * reach, -0.2, "$q_1 = 0$ (horizontal)", fontsize=8, color=grey)
    axes.plot([0, elbow[0]], [0, elbow[1]], color="#b22222", linewidth=5, solid_capstyle="round",
              label=r"link 1 ($\ell_1$, $m_1$)")
    axes.plot([elbow[0], tip[0]], [elbow[1], tip[1]], color="#1f4e9c", linewidth=5, solid_capstyle="round",
              label=r"link 2 ($\ell_2$, $m_2$)")
    axes.plot(0, 0, "o", color="black", markersize=7, zorder=5)
    axes.plot(*elbow, "o", color="black", markersize=7, zorder=5)
    axes.annotate("shoulder (passive)", (0, 0), textcoords="offset points", xytext=(10, -14), fontsize=8)
    axes.annotate("elbow: torque u", elbow, textcoords="offset points", xytext=(10, -12), fontsize=8)
    link_angle = 90 - np.degrees(x1)  # matplotlib angles are counter-clockwise from +x
    arcs = (
        (1.1, link_angle, 90, "#b22222", "$x_1$", 90 - np.degrees(x1) / 2, 0.7),
        (1.7, link_angle, 180, "#6a1b9a", r"$q_1 = x_1 + \pi/2$", 150, 1.22),
        (0.6, link_angle, 270, "#2e7d32", r"$\theta_1 = x_1 + \pi$", 215, 0.62),
    )
    for diameter, start, stop, colour, label, label_angle, label_radius in arcs:
        axes.add_patch(Arc((0, 0), diameter, diameter, theta1=start, theta2=stop, color=colour, linewidth=1.2))
        direction = np.radians(label_angle)
        axes.text(label_radius * np.cos(direction), label_radius * np.sin(direction), label, color=colour,
                  fontsize=9, ha="center", va="center")
    unit = elbow / np.linalg.norm(elbow)
    extension = elbow + 0.9 * unit
    axes.plot([elbow[0], extension[0]], [elbow[1], extension[1]], "--", color="#b22222", linewidth=0.8)
    axes.add_patch(Arc(elbow, 1.2, 1.2, theta1=90 - np.degrees(x1 + x2), theta2=link_angle, color="#1f4e9c",
                       linewidth=1.2))
    middle = np.radians(90 - np.degrees(x1 + x2 / 2))
    axes.text(elbow[0] + 0.78 * np.cos(middle), elbow[1] + 0.78 * np.sin(middle), r"$x_2 = \theta_2$", color="#1f4e9c",
              fontsize=9, ha="center", va="center")
    axes.set_aspect("equal")
    axes.set_xlim(-0.6 * reach, 1.0 * reach)
    axes.set_ylim(-0.6 * reach, 1.05 * reach)
    axes.set_xlabel("horizontal position [m]")
    axes.set_ylabel("height above the shoulder [m]")
    axes.legend(loc="lower right")
    return figure


def _lumped_definitions() -> list[Math]:
    """M(q) and V(q) in the lumped constants, as the toolkit's own derivation gives them."""
    from qtoolkit.model import derivation

    mass = derivation.lumped_mass_matrix()
    entries = r",\quad ".join(f"M_{{{row + 1}{column + 1}}} = {report_latex(mass[row, column])}"
                              for row, column in ((0, 0), (0, 1), (1, 1)))
    return [Math(entries, font_size=10), Math("V = " + report_latex(derivation.lumped_potential_energy()), font_size=10)]


def build(context) -> SectionOutput:
    params = context.params
    constants = params.lumped_constants()
    blocks = [
        Heading("Conventions and parameters"),
        Anchor("conventions"),
        Text(readable(
            "Three angle conventions meet in this report. They are converted in one place "
            "(<i>qtoolkit/core/conventions.py</i>), and every table names the one it uses. Positive angles turn "
            "about the joint axis +y, the same in all three; x2 is the elbow angle relative to link 1 everywhere. "
            "Lengths are written ℓ (the paper's l: ℓ1, ℓ2, and ℓc1, ℓc2 to the centres of mass), so that they "
            "cannot be mistaken for the inertias I1, I2."
        )),
        Table(
            header=("convention", "state", "upright", "hanging"),
            rows=tuple(tuple(readable(cell) for cell in row) for row in (
                ("paper", "x = (q1 − π/2, q2, q̇1, q̇2); x1 from the upward vertical", "(0, 0, 0, 0)", "(π, 0, 0, 0)"),
                ("bundled URDF", "joint angles = the paper's (x1, x2)", "(0, 0)", "(π, 0)"),
                ("Drake", "θ = (x1 + π, x2, ẋ1, ẋ2); θ1 from the downward vertical", "(π, 0, 0, 0)", "(0, 0, 0, 0)"),
            )),
            widths=(1.3, 4.5, 1.3, 1.3),
        ),
        Figure(
            acrobot_drawing(params), width=0.65,
            caption=readable("The acrobot and its three angle conventions: the Table I arm drawn to scale at "
                             "x1 = 0.55 rad, x2 = 0.75 rad; positive angles turn about the joint axis +y (towards +x "
                             "here)."),
        ),
        Heading("Lumped constants", level=2),
        Text(readable("The toolkit derives c1–c5 from its own Lagrangian by reading them off M(q) and V(q):")),
        *_lumped_definitions(),
        Text(readable(TABLE1_ASSUMPTION)),
        Table(
            header=("constant", "value (Table I, derived)", "unit"),
            rows=tuple(
                (readable(name), f"{value:.6g}", "kg·m²" if name in ("c1", "c2", "c3") else "kg·m")
                for name, value in constants._asdict().items()
            ),
            widths=(1, 2, 1),
        ),
    ]
    return SectionOutput(blocks=blocks, claims=[])

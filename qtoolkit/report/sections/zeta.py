"""ζ(z2): the continuous branch, the principal-branch closed form and quadrature, plotted."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as MplFigure

from qtoolkit.method.zeta import zeta, zeta_by_quadrature, zeta_findings
from qtoolkit.report.blocks import Anchor, Figure, Heading, SectionOutput, Table, Text

__all__ = ["build", "zeta_figure"]

#: About this many quadrature points are marked on the curve (quadrature is the slow method).
QUADRATURE_MARKERS = 60
#: A step of the principal form larger than this [rad] between neighbouring plot points is one of
#: its jumps (a smooth step on the plotted grids is a few hundredths), not drawn as a line.
PLOTTED_JUMP = 0.1
#: Added to the differences [rad] before a logarithmic axis, where an exact agreement (0) has no place.
LOG_FLOOR = 1e-17


def zeta_figure(c1: float, c2: float, c3: float, *, periods: int, points: int) -> MplFigure:
    """ζ on [−(2p+1)π, (2p+1)π]: both branches and quadrature, and their differences."""
    limit = (2 * periods + 1) * np.pi
    z = np.linspace(-limit, limit, points)
    continuous = zeta(z, c1, c2, c3, branch="continuous")
    principal = zeta(z, c1, c2, c3, branch="principal")
    quadrature_grid = z[:: max(1, points // QUADRATURE_MARKERS)]
    quadrature = zeta_by_quadrature(quadrature_grid, c1, c2, c3)
    figure = MplFigure(figsize=(7.0, 5.2))
    top, bottom = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2.2, 1)})
    top.plot(z, continuous, color="#1f4e9c", linewidth=1.6, label="continuous branch")
    jumps = np.abs(np.diff(principal)) > PLOTTED_JUMP
    principal_plot = principal.copy()
    principal_plot[1:][jumps] = np.nan  # do not draw the vertical jumps as lines
    top.plot(z, principal_plot, color="#d2691e", linewidth=1.2, linestyle="--", label="principal closed form (tan(z/2))")
    top.plot(quadrature_grid, quadrature, "o", markersize=3, color="black", label="quadrature of the integrand")
    for n in range(-periods, periods + 1):
        top.axvline((2 * n + 1) * np.pi, color="#999999", linewidth=0.6, linestyle=":")
    top.set_ylabel("ζ(z2) [rad]")
    top.legend(loc="upper left")
    top.set_title("ζ(z2) = ∫ (c2 + c3 cos z2)/(c1 + c2 + 2 c3 cos z2) dz2, ζ(0) = 0 (Table I)")
    bottom.semilogy(quadrature_grid, np.abs(zeta(quadrature_grid, c1, c2, c3, branch="continuous") - quadrature) + LOG_FLOOR,
                    color="#1f4e9c", label="|continuous − quadrature|")
    bottom.semilogy(quadrature_grid, np.abs(zeta(quadrature_grid, c1, c2, c3, branch="principal") - quadrature) + LOG_FLOOR,
                    color="#d2691e", linestyle="--", label="|principal − quadrature|")
    bottom.set_xlabel("z2 = x2 [rad] (dotted: odd multiples of π)")
    bottom.set_ylabel("difference [rad]")
    bottom.legend(loc="center left", fontsize=7)
    figure.tight_layout()
    return figure


def build(context) -> SectionOutput:
    c1, c2, c3, _c4, _c5 = context.params.lumped_constants()
    periods = context.choose(full=3, quick=1)
    findings = zeta_findings(c1, c2, c3, periods=periods)
    jumps = tuple(
        (f"{jump.odd_multiple}π", f"{jump.location:.12f}", f"{jump.location_error:.1e}", f"{jump.left_limit:.6f}",
         f"{jump.right_limit:.6f}", f"{jump.size:+.9f}")
        for jump in findings.jumps
    )
    blocks = [
        Heading("ζ: closed form, continuation and the claimed singularity"),
        Anchor("zeta-section"),
        Text(
            "The paper writes ζ as an integral and says that, because of tan(x2/2) in ζ, the equilibria with "
            "x2 = π “become singularity points, where ζ is no longer defined”. The toolkit evaluates ζ three ways: "
            "the principal-branch closed form with tan(z/2), its analytic continuation (a smooth form valid on the "
            "whole real line), and adaptive quadrature of the integrand."
        ),
        Text(findings.statement()),
        Figure(zeta_figure(c1, c2, c3, periods=periods, points=context.choose(full=2001, quick=601)),
               caption="ζ by three methods; the principal closed form loses Δ − π per period and jumps at odd "
               "multiples of π, the continuous branch follows quadrature everywhere.", width=0.9),
        Table(
            header=("near", "location [rad]", "distance to (2n+1)π", "left limit", "right limit", "jump"),
            rows=jumps, widths=(0.8, 1.6, 1.3, 1.1, 1.1, 1.3),
            caption="Discontinuities of the principal closed form, located by bisection.",
        ),
    ]
    return SectionOutput(blocks=blocks, claims=[])

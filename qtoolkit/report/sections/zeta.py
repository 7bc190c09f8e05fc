"""ζ(z2): the continuous branch, the principal-branch closed form and quadrature, plotted."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as MplFigure

from qtoolkit.checks.display import readable
from qtoolkit.method.zeta import zeta, zeta_by_quadrature, zeta_findings
from qtoolkit.report.blocks import Anchor, Figure, Heading, SectionOutput, Table, Text

__all__ = ["build", "zeta_figure"]

#: About this many quadrature points are marked on the curve (quadrature is the slow method).
QUADRATURE_MARKERS = 60
#: A step of the principal form larger than this [rad] between neighbouring plot points is one of
#: its jumps (a smooth step on the plotted grids is a few hundredths), not drawn as a line.
PLOTTED_JUMP = 0.1


def _positive(values: np.ndarray) -> np.ndarray:
    """The values where they are positive, NaN (not drawn) where a logarithmic axis has no place for them."""
    return np.where(values > 0, values, np.nan)


def zeta_figure(c1: float, c2: float, c3: float, *, periods: int, points: int) -> tuple[MplFigure, int]:
    """ζ on [−(2p+1)π, (2p+1)π]: both branches and quadrature, and their differences; and how many
    differences are exactly 0 (a logarithmic axis has no place for them: they are left out, not moved)."""
    limit = (2 * periods + 1) * np.pi
    z = np.linspace(-limit, limit, points)
    continuous = zeta(z, c1, c2, c3, branch="continuous")
    principal = zeta(z, c1, c2, c3, branch="principal")
    quadrature_grid = z[:: max(1, points // QUADRATURE_MARKERS)]
    quadrature = zeta_by_quadrature(quadrature_grid, c1, c2, c3)
    figure = MplFigure(figsize=(7.0, 5.6), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2.2, 1)})
    top.plot(z, continuous, color="#1f4e9c", linewidth=1.6, label="continuous branch")
    jumps = np.abs(np.diff(principal)) > PLOTTED_JUMP
    principal_plot = principal.copy()
    principal_plot[1:][jumps] = np.nan  # do not draw the vertical jumps as lines
    top.plot(z, principal_plot, color="#d2691e", linewidth=1.2, linestyle="--",
             label=r"principal closed form ($\tan(z/2)$)")
    top.plot(quadrature_grid, quadrature, "o", markersize=3, color="black", label="quadrature of the integrand")
    for n in range(-periods, periods + 1):
        top.axvline((2 * n + 1) * np.pi, color="#999999", linewidth=0.6, linestyle=":")
    top.set_ylabel(r"$\zeta(z_2)$ [rad]")
    top.legend(loc="upper left")
    top.set_title(r"$\zeta(z_2) = \int_0^{z_2} \frac{c_2 + c_3\cos s}{c_1 + c_2 + 2c_3\cos s}\,ds$ (Table I)",
                  fontsize=10)
    continuous_error = np.abs(zeta(quadrature_grid, c1, c2, c3, branch="continuous") - quadrature)
    principal_error = np.abs(zeta(quadrature_grid, c1, c2, c3, branch="principal") - quadrature)
    bottom.semilogy(quadrature_grid, _positive(continuous_error), "o-", markersize=2, color="#1f4e9c",
                    label="|continuous − quadrature|")
    bottom.semilogy(quadrature_grid, _positive(principal_error), "s--", markersize=2, color="#d2691e",
                    label="|principal − quadrature|")
    bottom.set_xlabel(r"$z_2 = x_2$ [rad] (dotted: odd multiples of $\pi$)")
    bottom.set_ylabel("difference [rad]")
    # Above the panel, not over its data.
    bottom.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, frameon=False, fontsize=7)
    return figure, int(np.sum(continuous_error == 0) + np.sum(principal_error == 0))


def build(context) -> SectionOutput:
    c1, c2, c3, _c4, _c5 = context.params.lumped_constants()
    periods = context.choose(full=3, quick=1)
    figure, exact_agreements = zeta_figure(c1, c2, c3, periods=periods, points=context.choose(full=2001, quick=601))
    findings = zeta_findings(c1, c2, c3, periods=periods)
    jumps = tuple(
        (f"{jump.odd_multiple}π", f"{jump.location:.12f}", f"{jump.location_error:.1e}", f"{jump.left_limit:.6f}",
         f"{jump.right_limit:.6f}", f"{jump.size:+.9f}")
        for jump in findings.jumps
    )
    blocks = [
        Heading("ζ: closed form, continuation and the claimed singularity"),
        Anchor("zeta-section"),
        Text(readable(
            "The paper writes ζ as an integral and says that, because of tan(x2/2) in ζ, the equilibria with "
            "x2 = π “become singularity points, where ζ is no longer defined”. The toolkit evaluates ζ three ways: "
            "the principal-branch closed form with tan(z/2), its analytic continuation (a smooth form valid on the "
            "whole real line), and adaptive quadrature of the integrand."
        )),
        Text(readable(findings.statement())),
        Figure(figure, caption=readable(
            "ζ by three methods; the principal closed form loses Δ − π per period and jumps at odd multiples of π, "
            "the continuous branch follows quadrature everywhere"
            + (f" (lower panel: {exact_agreements} points where a method equals quadrature exactly are not "
               "drawn, a logarithmic axis has no place for 0)." if exact_agreements else ".")), width=0.9),
        Table(
            header=("near", "location [rad]", "distance to (2n+1)π", "left limit", "right limit", "jump"),
            rows=tuple(tuple(readable(cell) for cell in row) for row in jumps), widths=(0.8, 1.6, 1.3, 1.1, 1.1, 1.3),
            caption="Discontinuities of the principal closed form, located by bisection.",
        ),
    ]
    return SectionOutput(blocks=blocks, claims=[])

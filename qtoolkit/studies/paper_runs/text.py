"""The runs of Section IV in words: one line per run, its outcome in a few words, and flat rows for
CSV or Markdown tables."""

from __future__ import annotations

from qtoolkit.sim.metrics import UPRIGHT_BALL

__all__ = ["outcome_cell", "run_line", "table_rows"]


def outcome_cell(summary) -> str:
    """A run's outcome class in a few words, for a table cell (:meth:`qtoolkit.sim.outcomes.Outcome.cell`)."""
    return summary.outcome.cell()


def run_line(run) -> str:
    """One readable line about a reproduced run."""
    summary = run.summary
    outcome = (
        f"converged, in the {UPRIGHT_BALL:g} ball from t = {summary.time_to_upright:.2f} s"
        if summary.converged
        else f"NOT converged, ends at x = ({', '.join(f'{v:.4g}' for v in summary.final_state)}): "
        f"{summary.outcome.describe()}"
    )
    return (
        f"[{run.angles}] {run.label} x0 = ({', '.join(f'{v:.4g}' for v in run.x0)}): {outcome}; "
        f"peak |x3| = {summary.peak_abs_x3:.4g} rad/s, |x4| = {summary.peak_abs_x4:.4g} rad/s, "
        f"|u| = {summary.peak_abs_u:.4g} N·m, ∫u² = {summary.integral_u_squared:.4g} N²·m²·s; "
        f"{summary.wrap_crossings} wrap crossings (largest |Δu| = {run.largest_jump:.4g} N·m); "
        f"cross-check: {'agree' if run.cross_validation.agree else 'DISAGREE'} "
        f"(max deviation {run.cross_validation.max_deviation:.1e})"
    )


def table_rows(simulations) -> list[dict]:
    """One flat row per run (for CSV / Markdown tables)."""
    rows = []
    for run in simulations.runs:
        summary = run.summary
        rows.append(
            {
                "angles": run.angles,
                "initial state": run.label,
                "x0": "(" + ", ".join(f"{v:.4g}" for v in run.x0) + ")",
                "converged": summary.converged,
                "outcome": summary.outcome.name,
                "outcome detail": summary.outcome.describe(),
                "time to upright [s]": summary.time_to_upright,
                "final state (wrapped)": "(" + ", ".join(f"{v:.3g}" for v in summary.final_state_wrapped) + ")",
                "peak |x3| [rad/s]": summary.peak_abs_x3,
                "peak |x4| [rad/s]": summary.peak_abs_x4,
                "peak |u| [N·m]": summary.peak_abs_u,
                "∫u² dt [N²·m²·s]": summary.integral_u_squared,
                "wrap crossings": summary.wrap_crossings,
                "largest |Δu| at a crossing [N·m]": run.largest_jump,
                "Drake vs scipy": "agree" if run.cross_validation.agree else "DISAGREE",
                "max deviation": run.cross_validation.max_deviation,
            }
        )
    return rows

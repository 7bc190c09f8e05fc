"""The comparison in words: the text table, the notes computed from the rows, the progress lines.

The functions take a :class:`qtoolkit.studies.comparison.runner.ComparisonResult` or one of its
rows and return strings; nothing here computes a number of the study.
"""

from __future__ import annotations

from qtoolkit.core.text_table import format_table as format_text_table
from qtoolkit.studies.comparison.plan import DRAKE_TEST_STATES_SOURCE
from qtoolkit.studies.comparison.start import ESCAPE_SIZE, ROUNDING_SIZE

__all__ = [
    "INTEGRATION_SCHEME_WORDS", "TABLE_COLUMNS", "comparison_notes", "cross_validation_text", "format_table",
    "integrator_words", "outcome_text", "progress_line", "table_cells"
]

TABLE_COLUMNS = ("plant", "initial state", "controller", "design", "outcome", "time to upright [s]",
                 "peak |u| [N·m]", "∫u² dt [N²m²s]", "peak |x3| [rad/s]", "peak |x4| [rad/s]",
                 "check by SciPy", "start")

#: Drake's integration schemes (``pydrake.systems.analysis.GetIntegrationSchemes``) in words, for
#: text a reader sees (the JSON and the command line keep Drake's names).
INTEGRATION_SCHEME_WORDS = {
    "bogacki_shampine3": "Drake's third-order Bogacki–Shampine integrator",
    "cenic": "Drake's CENIC integrator",
    "explicit_euler": "Drake's explicit Euler integrator",
    "implicit_euler": "Drake's implicit Euler integrator",
    "radau1": "Drake's first-order Radau integrator",
    "radau3": "Drake's third-order Radau integrator",
    "runge_kutta2": "Drake's second-order Runge–Kutta integrator",
    "runge_kutta3": "Drake's third-order Runge–Kutta integrator",
    "runge_kutta5": "Drake's fifth-order Runge–Kutta integrator",
    "semi_explicit_euler": "Drake's semi-explicit Euler integrator",
    "velocity_implicit_euler": "Drake's velocity-implicit Euler integrator",
}


def integrator_words(description: str) -> str:
    """A run's integrator as a reader reads it: ``"runge_kutta5 (error-controlled, accuracy 1e-09,
    max step 0.01 s)"`` (:attr:`qtoolkit.sim.simulation.ClosedLoopRun.integrator`) becomes
    "Drake's fifth-order Runge–Kutta integrator (error-controlled, accuracy 1e-09, max step 0.01 s)";
    a scheme not in :data:`INTEGRATION_SCHEME_WORDS` keeps its name with spaces for underscores."""
    scheme, separator, details = description.partition(" ")
    words = INTEGRATION_SCHEME_WORDS.get(scheme, scheme.replace("_", " "))
    return words + separator + details


def progress_line(index: int, total: int, row) -> str:
    """One line after run ``index`` of ``total``: where, which controller, the outcome, the check."""
    outcome = outcome_text(row)
    if row.summary.converged:
        outcome = f"upright at {row.summary.time_to_upright:.2f} s"
    check = "" if row.cross_validation is None else f", solve_ivp: {cross_validation_text(row.cross_validation)}"
    return f"[{index}/{total}] {row.plant} | {row.initial_state} | {row.controller}: {outcome}{check} ({row.wall_time:.1f} s)"


def outcome_text(row) -> str:
    """The run's outcome class (:mod:`qtoolkit.sim.outcomes`) with its figures, in a few words.

    A run still moving at the end says whether it is approaching the upright and by when it
    would be inside the ball (an extrapolation from the closed loop's slowest decay there); a
    run stopped by the simulator says why.
    """
    if row.status not in ("ok", "diverged"):
        return row.status.replace("_", " ")
    return row.summary.outcome.cell()


def table_cells(row) -> tuple[str, ...]:
    """The row as strings, in :data:`TABLE_COLUMNS` order."""
    summary = row.summary
    outcome = outcome_text(row)
    efforts = (summary.peak_abs_u, summary.integral_u_squared, summary.peak_abs_x3, summary.peak_abs_x4)
    return (
        row.plant, row.initial_state, row.controller, row.design, outcome,
        "—" if summary.time_to_upright is None else f"{summary.time_to_upright:.2f}",
        *(f"{value:.4g}" for value in efforts),
        "—" if row.cross_validation is None else cross_validation_text(row.cross_validation),
        "ok" if row.start.can_start else "cannot start (exact)",
    )


def cross_validation_text(check) -> str:
    """The cross-validation in a few words: same outcome? same final state? when paths separate."""
    if not check.same_outcome or not check.same_status:
        return "DIFFERENT outcome"
    if check.agree:
        return "same outcome and final state"
    if check.separation_time is not None:
        return f"same outcome; paths separate at {check.separation_time:.3g} s"
    return f"same outcome; finals {check.final_state_difference:.1e} apart"


def comparison_notes(result) -> list[str]:
    """Findings in words, computed from the rows.

    One note per (controller, initial state) that cannot start in exact arithmetic (with each
    plant's growth rate), one per Drake/solve_ivp outcome disagreement, and one per plant on
    which both Spong controllers ran: whether they followed the same path.
    """
    notes: list[str] = []
    groups: dict[tuple[str, str, bool], list] = {}
    for row in result.cannot_start():
        groups.setdefault((row.controller, row.initial_state, row.start.equilibrium), []).append(row)
    for (controller, state, equilibrium), rows in groups.items():
        obstacle = (
            "the initial state is an equilibrium of the closed loop (u(x0) = 0 to rounding)"
            if equilibrium
            else "the set x2 = x4 = 0 (elbow straight, at rest) is invariant under the closed loop "
            "(ẍ2 = 0 on it, and the energy pumping ∝ x4 stays off)"
        )
        rates = "; ".join(
            f"{row.plant}: {row.start.transverse_growth_rate:.4g} 1/s, {row.start.escape_time:.2g} s"
            if row.start.escape_time is not None else f"{row.plant}: not unstable" for row in rows
        )
        observed = "; ".join(
            f"{row.plant}: {'never' if row.departure_time is None else f'{row.departure_time:.3g} s'}"
            for row in rows
        )
        notes.append(
            f"{controller} from {state}: {obstacle}, so in exact arithmetic it cannot start. The "
            f"{'equilibrium' if equilibrium else 'set'} repels (growth rate, and the time a "
            f"{ROUNDING_SIZE:g} rounding error needs to reach {ESCAPE_SIZE:g}: {rates}), so in floating "
            f"point the run does leave, on a path decided by rounding; the Drake runs got {ESCAPE_SIZE:g} "
            f"away after {observed} (a later departure means a smaller seed; Drake's controller "
            "on Drake's own plant evaluates the plant's own expressions)."
        )
    for row in result.rows:
        check = row.cross_validation
        if check is not None and not (check.same_outcome and check.same_status):
            notes.append(
                f"Drake and solve_ivp reach different outcomes for {row.controller} on {row.plant} from "
                f"{row.initial_state}: {check.explanation}"
            )
    for plant, pairs in result.spong_pairs().items():
        if pairs:
            text = "; ".join(
                f"{state}: " + ("same path (max ‖Δx‖ = " f"{deviation:.1e})" if separation is None
                                else f"paths separate at {separation:.3g} s")
                for state, (deviation, separation) in pairs.items()
            )
            notes.append(f"The re-implemented and Drake's Spong controllers on {plant} ({text}).")
    return notes


def format_table(result) -> str:
    """The comparison as a plain-text table fitted to the terminal (:mod:`qtoolkit.core.text_table`),
    with the criterion, integrator and notes below; an interrupted comparison says how many runs it kept."""
    lines = [format_text_table(TABLE_COLUMNS, [table_cells(row) for row in result.rows])]
    if result.interrupted:
        lines += ["", f"interrupted: {len(result.rows)} of {result.planned_runs} runs had finished; these are they."]
    lines += [
        "",
        f"horizon {result.duration:g} s; integrator {result.integrator}; {result.criterion}.",
        "Initial states (paper x): " + "; ".join(
            f"{name} = ({', '.join(f'{value:.4g}' for value in x)})" for name, x in result.initial_states.items()
        ) + f". Drake's from {DRAKE_TEST_STATES_SOURCE}.",
    ]
    notes = comparison_notes(result)
    if notes:
        lines += ["", "Notes:"] + [f"- {note}" for note in notes]
    return "\n".join(lines)

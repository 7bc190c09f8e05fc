"""The quotient controller against Drake's energy-based swing-up (AcrobotSpongController)."""

from __future__ import annotations

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.control.spong import DRAKE_TORQUE_BOUND
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.sim.metrics import UPRIGHT_BALL, UPRIGHT_HOLD
from qtoolkit.studies.comparison.figures import effort_figure, trajectory_figure
from qtoolkit.studies.comparison.plan import DEFAULT_DURATION, comparison_initial_states
from qtoolkit.studies.comparison.runner import run_comparison
from qtoolkit.studies.comparison.spong_equality import EQUALITY_STATES, spong_equality_study
from qtoolkit.studies.comparison.text import TABLE_COLUMNS, comparison_notes, table_cells

__all__ = ["build"]

#: Horizon of the quick report's runs [s], and the number of states of its equality check: the
#: start of each swing-up, and every branch of the Spong law still hit.
_QUICK_DURATION = 2.0
_QUICK_EQUALITY_STATES = 400
#: Torque limits [N·m] of the limited quotient runs: Drake's Spong bound, and a looser one.
_TORQUE_LIMITS = (20.0, 1000.0)

#: Initial states of the report's comparison: the paper's three and Drake's swing-up test state.
_STATES = ("swing-up from hanging", "swing-up from perturbed hanging", "stabilization from arbitrary state",
           "Drake run_swing_up test")


def _comparison(context):
    states = comparison_initial_states()
    chosen = context.choose(full=_STATES, quick=_STATES[:1])
    # Each worker process pays the start-up of pydrake and the compiled law: only worth it for
    # the full report's 30-s runs.
    workers = context.choose(full=2, quick=1)
    controllers = (ControllerChoice.quotient("unwrapped"), ControllerChoice.spong(), ControllerChoice.drake_spong())
    duration = context.choose(full=DEFAULT_DURATION, quick=_QUICK_DURATION)
    main = run_comparison(duration=duration, plants=("table1", "drake"),
                          initial_states={name: states[name] for name in chosen}, controllers=controllers,
                          limited_plants=(), workers=workers)
    limits = context.choose(full=_TORQUE_LIMITS, quick=_TORQUE_LIMITS[:1])
    limited = run_comparison(
        duration=duration, plants=("table1",), initial_states={_STATES[0]: states[_STATES[0]]},
        controllers=tuple(ControllerChoice.quotient("unwrapped", torque_limit=limit) for limit in limits),
        limited_plants=("table1",), workers=workers,
    )
    return main, limited


def _rows(result) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...], tuple[tuple[int, str], ...]]:
    columns = tuple(name for name in TABLE_COLUMNS if name != "design")
    keep = [index for index, name in enumerate(TABLE_COLUMNS) if name != "design"]
    rows = tuple(tuple(cells[i] for i in keep) for cells in map(table_cells, result.rows))
    highlights = tuple((index, VERDICT_COLOURS["holds" if row.summary.converged else "fails"])
                       for index, row in enumerate(result.rows))
    return columns, rows, highlights


def build(context) -> SectionOutput:
    main, limited = context.cached("comparison", lambda: _comparison(context))
    states = context.choose(full=EQUALITY_STATES, quick=_QUICK_EQUALITY_STATES)
    equality = context.cached("spong_equality",
                              lambda: spong_equality_study(states=states, seed=context.seed))
    columns, rows, highlights = _rows(main)
    limited_columns, limited_rows, limited_highlights = _rows(limited)
    widths = (0.9, 1.6, 1.3, 2.2, 0.6, 0.8, 0.8, 0.7, 0.7, 1.4, 0.9)
    blocks: list = [
        Heading("Comparison with Drake's energy-based swing-up"),
        Anchor("comparison"),
        Text(
            "pydrake.examples.AcrobotSpongController (partial feedback linearisation of the elbow, energy pumping, "
            f"LQR balancing near the upright, ±{DRAKE_TORQUE_BOUND:g} N·m) builds its LQR and energy target from an internal acrobot with "
            "Drake's default parameters, whatever plant it drives. The toolkit re-implements the same algorithm for "
            "any parameters (qtoolkit.control.spong) and proves it equal to Drake's on Drake's defaults: "
            f"max |Δu| = {equality.max_abs_du:.1e} N·m over {equality.states} seeded states "
            f"(branches: {', '.join(f'{name} {count}' for name, count in equality.branch_counts.items())}), and the "
            f"same closed-loop trajectory over {equality.horizon:g} s from Drake's test state "
            f"(max deviation {equality.max_trajectory_deviation:.1e}, final {equality.final_deviation:.1e}; "
            f"{equality.integrator})."
        ),
        Text(
            f"Runs: {main.duration:g} s in Drake diagrams ({main.integrator}), each checked against solve_ivp; success "
            f"is the state (angles mod 2π) within {UPRIGHT_BALL:g} of the upright for the last {UPRIGHT_HOLD:g} s. "
            "Plants: Table I, and Drake's defaults with their damping (b1 = b2 = 0.1 N·m·s/rad, which the quotient "
            f"law does not model). The quotient controller uses k = ({', '.join(f'{k:g}' for k in GAINS_AS_PRINTED)}), "
            "unwrapped angles; 'spong (re-impl.)' is designed on each plant's own parameters, 'Drake spong' always "
            "on Drake's defaults."
        ),
        Table(header=columns, rows=rows, widths=widths, font_size=6.2, highlights=highlights,
              caption="Quotient vs Spong: outcome, time to upright, effort and peak rates per run."),
        Heading("Under torque limits", level=2),
        Anchor("comparison-limits"),
        Table(header=limited_columns, rows=limited_rows, widths=widths, font_size=6.2, highlights=limited_highlights,
              caption="The quotient controller behind a saturation ±U (Drake's Saturation) on the Table I plant."),
        Heading("What the runs show", level=2),
    ]
    for note in comparison_notes(main) + comparison_notes(limited):
        blocks.append(Text(note, "note"))
    blocks.append(Figure(effort_figure(main), caption="Peak torque and time to upright per run.", width=0.85))
    for plant in main.plants:
        state = next(iter(main.initial_states))
        blocks.append(Figure(trajectory_figure(main, plant=plant, initial_state=state),
                             caption=f"Trajectories on the {plant} plant from {state}.", width=0.8))

    def successes(plant: str, kind: str) -> tuple[int, int]:
        rows = [row for row in main.rows if row.plant == plant and row.kind == kind]
        return sum(row.summary.converged for row in rows), len(rows)

    quotient_table1, quotient_drake = successes("table1", "quotient"), successes("drake", "quotient")
    spong_table1 = successes("table1", "spong")
    quotient_peak = max(row.summary.peak_abs_u for row in main.rows if row.kind == "quotient")
    limited_success = ", ".join(
        f"|u| ≤ {row.torque_limit:g} N·m: {'upright' if row.summary.converged else 'not upright'}" for row in limited.rows
    )
    if quotient_table1[0] == quotient_table1[1] and quotient_drake[0] == quotient_drake[1]:
        verdict = "holds"
    elif quotient_table1[0] or quotient_drake[0]:
        verdict = "holds with qualification"
    else:
        verdict = "fails"
    claim = Claim(
        id="single_controller_swing_up_and_balance", verdict=verdict, anchor="comparison",
        statement="Section V: a single controller achieves both swing-up and balancing (no switching to a "
        "second strategy, unlike energy-based swing-up)",
        reason=(
            f"quotient law (unwrapped) upright from {quotient_table1[0]}/{quotient_table1[1]} states on Table I and "
            f"{quotient_drake[0]}/{quotient_drake[1]} on Drake's damped plant, with peak |u| up to "
            f"{quotient_peak:.3g} N·m ({limited_success} from hanging); Spong (switching to LQR, "
            f"±{DRAKE_TORQUE_BOUND:g} N·m) upright from {spong_table1[0]}/{spong_table1[1]} on Table I"
        ),
    )
    return SectionOutput(blocks=blocks, claims=[claim])

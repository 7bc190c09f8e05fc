"""The quotient controller against Drake's energy-based swing-up (AcrobotSpongController), out of the
box and tuned for the Table I arm."""

from __future__ import annotations

import math

import sympy as sp

from qtoolkit.control.registry import ControllerChoice
from qtoolkit.control.spong import DRAKE_TORQUE_BOUND, balancing_lqr
from qtoolkit.core.params import AcrobotParams
from qtoolkit.paper.section4 import GAINS_AS_PRINTED
from qtoolkit.report.blocks import Anchor, Claim, Figure, Finding, Heading, Math, SectionOutput, Table, Text
from qtoolkit.report.front_matter import VERDICT_COLOURS
from qtoolkit.report.sections.simulations import limited_runs_for_report
from qtoolkit.robots.registry import named_plant
from qtoolkit.sim.metrics import UPRIGHT_BALL, UPRIGHT_HOLD
from qtoolkit.core.processes import available_cores
from qtoolkit.studies.batch.study import default_settings
from qtoolkit.studies.comparison.figures import (PEAK_FLOOR, effort_figure, energy_figure, trajectory_figure,
                                                 trajectory_zoom)
from qtoolkit.studies.comparison.plan import DEFAULT_DURATION, comparison_initial_states
from qtoolkit.studies.paper_runs.figures import ZOOM_AFTER_PEAK, ZOOM_MINIMUM
from qtoolkit.studies.comparison.runner import run_comparison
from qtoolkit.studies.comparison.spong_equality import (EQUALITY_STATES, LAW_RELATIVE_TOLERANCE, TRAJECTORY_TOLERANCE,
                                                        spong_equality_study)
from qtoolkit.studies.comparison.text import TABLE_COLUMNS, comparison_notes, integrator_words, table_cells
from qtoolkit.studies.comparison.tuned_spong import (NEAR_HANGING_SPREAD, RANGE_FACTOR, SEARCHED_PARAMETERS,
                                                     TUNING_SAMPLES, TUNING_STATES, batch_verdicts, tuned_spong_choice)

__all__ = ["build"]

#: Horizon of the quick report's runs [s], and the number of states of its equality check: the
#: start of each swing-up, and every branch of the Spong law still hit.
_QUICK_DURATION = 2.0
_QUICK_EQUALITY_STATES = 400
#: The quick report's Spong search: enough sets and states to lay out its page, not to tune.
_QUICK_TUNING_SAMPLES = 12
_QUICK_TUNING_STATES = 6
#: The plant the Spong controller is tuned for: the paper's.
_TUNED_PLANT = "table1"

#: Initial states of the report's comparison: the paper's three and Drake's swing-up test state.
_STATES = ("swing-up from hanging", "swing-up from perturbed hanging", "stabilization from arbitrary state",
           "Drake run_swing_up test")
#: The state of the energy figure: off the hanging equilibrium, so that every controller starts by
#: its own law rather than by rounding (the quick report has only the first state).
_ENERGY_STATE = "swing-up from perturbed hanging"


def _tuning(context):
    samples = context.choose(full=TUNING_SAMPLES, quick=_QUICK_TUNING_SAMPLES)
    states = context.choose(full=TUNING_STATES, quick=_QUICK_TUNING_STATES)
    # The tuned controller is a design, like the paper's gains: its search keeps its own seed
    # (TUNING_SEED) whatever the report's, so that the report and `qtoolkit compare` run the same law.
    return context.cached("spong_tuning", lambda: tuned_spong_choice(_TUNED_PLANT, samples=samples, states=states))


def _comparison(context):
    states = comparison_initial_states()
    chosen = context.choose(full=_STATES, quick=_STATES[:1])
    # Each worker process pays the start-up of pydrake and the compiled law: only worth it for
    # the full report's 30-s runs.
    workers = context.choose(full=available_cores(), quick=1)
    tuned, _ = _tuning(context)
    controllers = (ControllerChoice.quotient("unwrapped"), ControllerChoice.spong(), tuned,
                   ControllerChoice.drake_spong())
    duration = context.choose(full=DEFAULT_DURATION, quick=_QUICK_DURATION)
    # The torque-limited quotient runs from hanging are Section IV's (computed once, there).
    return run_comparison(duration=duration, plants=("table1", "drake"),
                          initial_states={name: states[name] for name in chosen}, controllers=controllers,
                          workers=workers)


def _outcome_colour(row) -> str:
    approach = row.summary.outcome.approach
    if row.summary.converged:
        return VERDICT_COLOURS["holds"]
    if approach is not None and approach.decaying:
        return VERDICT_COLOURS["holds with qualification"]
    return VERDICT_COLOURS["fails"]


def _rows(result) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...], tuple[tuple[int, str], ...]]:
    columns = tuple(name for name in TABLE_COLUMNS if name != "design")
    keep = [index for index, name in enumerate(TABLE_COLUMNS) if name != "design"]
    rows = tuple(tuple(cells[i] for i in keep) for cells in map(table_cells, result.rows))
    highlights = tuple((index, _outcome_colour(row)) for index, row in enumerate(result.rows))
    return columns, rows, highlights


def _latex(expression) -> str:
    return sp.latex(expression).replace(r"\left(", "(").replace(r"\right)", ")")


def _scaling_math(tuning) -> list[Math]:
    """The scaling of step 1 of the search, typeset: the ratios, then the three scaled parameters."""
    m2, g, lc2, delta_v = sp.symbols(r"m_2 g l_{c2} \Delta{}V")
    m2_d, lc2_d, delta_v_d = sp.symbols(r"m_2^{D} l_{c2}^{D} \Delta{}V^{D}")
    rho_t, rho_e = sp.symbols(r"\rho_\tau \rho_E")
    u_max, u_max_d, r, r_d, k_e, k_e_d = sp.symbols(r"u_{\max} u_{\max}^{D} R R^{D} k_e k_e^{D}")
    scaling = tuning.scaling
    ratios = (
        f"{_latex(rho_t)} = {_latex(m2 * g * lc2 / (m2_d * g * lc2_d))} = {scaling.torque_ratio:.4g},\\quad "
        f"{_latex(rho_e)} = {_latex(delta_v / delta_v_d)} = {scaling.energy_ratio:.4g}"
    )
    scaled = (f"{_latex(u_max)} = {_latex(rho_t * u_max_d)},\\quad {_latex(r)} = {_latex(r_d / rho_t**2)},\\quad "
              f"{_latex(k_e)} = {_latex(k_e_d * rho_t / rho_e)}")
    return [Math(ratios, font_size=10), Math(scaled, font_size=10)]


def _parameter_table(tuning) -> Table:
    """Drake's parameters, the scaled ones and the chosen ones, with the LQR gain each gives."""
    sets = {"Drake's (out of the box)": (tuning.drake, AcrobotParams.drake_default()),
            "scaled to the arm": (tuning.scaled, tuning.plant), "tuned (chosen)": (tuning.chosen, tuning.plant)}
    names = {"k_e": "k<sub>e</sub> [s]", "k_p": "k<sub>p</sub> [1/s²]", "k_d": "k<sub>d</sub> [1/s]",
             "q_angle": "Q, angles (q<sub>θ</sub>)", "q_rate": "Q, rates (q<sub>ω</sub>)", "r": "R [1/(N·m)²]",
             "balancing_threshold": "balancing threshold"}

    def value(parameters, name: str) -> float:
        return {"q_angle": parameters.lqr_state_weights[0], "q_rate": parameters.lqr_state_weights[2],
                "r": parameters.lqr_input_weight}.get(name, getattr(parameters, name, None))

    rows = [(names[name], *(f"{value(parameters, name):.4g}" for parameters, _ in sets.values()))
            for name in SEARCHED_PARAMETERS]
    rows.append(("torque bound [N·m]", *(f"±{parameters.torque_bound:.4g}" for parameters, _ in sets.values())))
    rows.append(("LQR gain K (on its design model)",
                 *(", ".join(f"{k:.3g}" for k in balancing_lqr(design, parameters).K[0])
                   for parameters, design in sets.values())))
    rows.append((f"criterion states swung up (of {tuning.state_count})", str(tuning.drake_successes),
                 str(int(tuning.successes[0])), "{} (h), {} (h/2)".format(*tuning.chosen_successes)))
    medians = (tuning.drake_median_time, float(tuning.median_time[0]), float(tuning.median_time[tuning.chosen_index]))
    rows.append(("median time to upright [s]", *("—" if not math.isfinite(m) else f"{m:.3g}" for m in medians)))
    return Table(header=("parameter", *sets), rows=tuple(rows), widths=(2.2, 1.6, 1.6, 1.6), font_size=7.5,
                 caption=f"The Spong controller's parameters: Drake's, scaled to the {_TUNED_PLANT} arm, and "
                 "chosen by the search, with the criterion's result for each (Drake's gains designed on Drake's "
                 "default arm, the others on Table I).")


def _tuning_blocks(tuning, tuned_choice, main, verdicts) -> list:
    scaling = tuning.scaling
    tuned_rows = [row for row in main.rows if row.controller == tuned_choice.label]
    agreeing = sum(verdicts[row.initial_state][0] == bool(row.summary.converged) for row in tuned_rows)
    upright = sum(bool(row.summary.converged) for row in tuned_rows)
    return [
        Heading("A Spong controller tuned for the Table I arm", level=2),
        Anchor("comparison-tuned"),
        Text(
            f"Drake's controller keeps its gains and its ±{DRAKE_TORQUE_BOUND:g} N·m bound on the heavier Table I "
            f"arm (m<sub>2</sub> = {tuning.plant.m2:g} kg against {AcrobotParams.drake_default().m2:g} kg), which is "
            "what a user gets out of the box. A fair comparison also needs the same algorithm tuned for the arm. "
            "The toolkit first scales Drake's parameters to it (superscript D: Drake's default arm and gains): the "
            "torque bound by ρ<sub>τ</sub>, the ratio of the largest gravity torque on the elbow (m<sub>2</sub> g "
            "l<sub>c2</sub>, link 2 horizontal); R by 1/ρ<sub>τ</sub>² (the same cost for the same fraction of the "
            "bound); the energy gain k<sub>e</sub> by ρ<sub>τ</sub>/ρ<sub>E</sub>, where ρ<sub>E</sub> is the ratio "
            "of the energy a swing-up from hanging must add, ΔV = V(upright) − V(hanging). The PD gains "
            "k<sub>p</sub>, k<sub>d</sub> (an elbow acceleration per rad and per rad/s) and the LQR state weights "
            "do not depend on the masses."
        ),
        *_scaling_math(tuning),
        Text(
            f"The bound is then fixed (it is the actuator: ±{tuning.scaled.torque_bound:.3g} N·m) and the other "
            f"seven parameters are searched by the batch machinery of the gain tuning (qtoolkit.studies.batch): "
            f"{len(tuning.samples)} sets, each log-uniform within a factor {RANGE_FACTOR:g} of its scaled value "
            f"(seed {tuning.seed}; the scaled set is sample 0), each run from the same {tuning.state_count} seeded "
            f"states, half within ±{NEAR_HANGING_SPREAD:g} of hanging and half anywhere. Criterion: "
            f"{tuning.criterion}. It costs {tuning.state_count * len(tuning.samples)} runs (plus the recheck), "
            "seconds on the batch simulator."
        ),
        _parameter_table(tuning),
        Text(
            f"In the Drake diagram (the runs below: {integrator_words(main.integrator)}, each checked by an "
            f"independent SciPy integration) the chosen "
            f"law is upright from {upright} of {len(tuned_rows)} of the comparison's states on Table I; the batch "
            f"simulator's verdict for the same states agrees at {agreeing} of {len(tuned_rows)}. With "
            f"ρ<sub>τ</sub> = {scaling.torque_ratio:.3g} its bound is {scaling.torque_ratio:.3g} times Drake's."
        ),
    ]


def _findings(main, limited, tuning, tuned_choice) -> list[Finding]:
    findings: list[Finding] = []

    def rows_of(plant: str, label: str) -> list:
        return [row for row in main.rows if row.plant == plant and row.controller == label]

    quotient_label, drake_label = ControllerChoice.quotient("unwrapped").label, ControllerChoice.drake_spong().label

    def upright(rows) -> str:
        return f"{sum(bool(row.summary.converged) for row in rows)} of {len(rows)}"

    quotient_rows, tuned_rows = rows_of("table1", quotient_label), rows_of("table1", tuned_choice.label)
    drake_rows = rows_of("table1", drake_label)
    if quotient_rows and tuned_rows:
        peak = max(row.summary.peak_abs_u for row in quotient_rows)
        findings.append(Finding(
            f"On the Table I arm, from the comparison's {len(quotient_rows)} initial "
            f"state{'s' if len(quotient_rows) != 1 else ''}, the quotient law is "
            f"upright from {upright(quotient_rows)} with peak |u| up to {peak:.3g} N·m; Drake's Spong controller out "
            f"of the box (±{DRAKE_TORQUE_BOUND:g} N·m, designed on its own lighter arm) from {upright(drake_rows)}; "
            f"the same algorithm tuned for the arm (±{tuning.chosen.torque_bound:.3g} N·m, searched gains) from "
            f"{upright(tuned_rows)}, and from {tuning.chosen_successes[0]} of {tuning.state_count} seeded states "
            f"where Drake's gains manage {tuning.drake_successes}.",
            anchor="comparison", rank=40))
    damped = rows_of("drake", quotient_label)
    approaching = [row for row in damped if not row.summary.converged and row.summary.outcome.approach is not None
                   and row.summary.outcome.approach.decaying]
    if approaching:
        entries = [row.summary.outcome.approach.estimated_entry_time for row in approaching]
        rate = approaching[0].summary.outcome.approach.decay_rate
        damping = named_plant("drake").params
        findings.append(Finding(
            f"On Drake's damped plant (b1 = {damping.b1:g}, b2 = {damping.b2:g} N·m·s/rad, not in the quotient "
            f"law's model) {len(approaching)} of {len(damped)} quotient runs are not upright at {main.duration:g} s "
            f"but still approaching it (the slowest closed-loop decay rate there is {rate:.2g} /s): in the {UPRIGHT_BALL:g} "
            f"ball by an estimated {min(entries):.3g}–{max(entries):.3g} s, an artefact of the horizon rather than "
            "a failure to stabilise.", anchor="comparison", rank=42))
    if limited:
        parts = []
        for item in limited:
            limit, summary = item.run.torque_limit, item.summary
            if summary.converged:
                parts.append(f"behind ±{limit:g} N·m it is upright at {summary.time_to_upright:.3g} s")
            else:
                parts.append(f"behind ±{limit:g} N·m it does not swing up ({summary.outcome.description})")
        findings.append(Finding(f"From hanging on Table I, the quotient law with the paper's gains: {'; '.join(parts)}.",
                                anchor="simulations-limited", rank=44))
    return findings


def build(context) -> SectionOutput:
    main = context.cached("comparison", lambda: _comparison(context))
    limited = limited_runs_for_report(context)
    tuned_choice, tuning = _tuning(context)
    states = context.choose(full=EQUALITY_STATES, quick=_QUICK_EQUALITY_STATES)
    equality = context.cached("spong_equality",
                              lambda: spong_equality_study(states=states, seed=context.seed))
    tuned_states = {row.initial_state: row.x0 for row in main.rows if row.controller == tuned_choice.label}
    verdicts = context.cached("spong_tuned_batch", lambda: batch_verdicts(
        tuning.chosen, tuning.plant, tuned_states, settings=default_settings(duration=main.duration)))
    columns, rows, highlights = _rows(main)
    widths = (0.9, 1.5, 1.3, 2.4, 0.6, 0.8, 0.8, 0.7, 0.7, 1.4, 0.9)
    # The law's branches by name in words ("swing_up" → "swing-up").
    branches = ", ".join(f"{name.replace('_', '-')} {count}" for name, count in equality.branch_counts.items())
    blocks: list = [
        Heading("Comparison with Drake's energy-based swing-up"),
        Anchor("comparison"),
        Text(
            "Drake's AcrobotSpongController (partial feedback linearisation of the elbow, energy pumping, "
            f"LQR balancing near the upright, ±{DRAKE_TORQUE_BOUND:g} N·m) builds its LQR and energy target from an "
            "internal acrobot with Drake's default parameters, whatever plant it drives. The toolkit re-implements "
            "the same algorithm for any parameters (qtoolkit.control.spong) and proves it equal to Drake's on "
            f"Drake's defaults: max |Δu| = {equality.max_abs_du:.1e} N·m over {equality.states} seeded states "
            f"(relative to the swing-up terms {equality.max_relative_du:.1e}; tolerance {LAW_RELATIVE_TOLERANCE:g}; "
            f"branches: {branches}), and the "
            f"same closed-loop trajectory over {equality.horizon:g} s from Drake's test state "
            f"(max deviation {equality.max_trajectory_deviation:.1e}, tolerance {TRAJECTORY_TOLERANCE:g}; final "
            f"{equality.final_deviation:.1e}; {integrator_words(equality.integrator)})."
        ),
        *_tuning_blocks(tuning, tuned_choice, main, verdicts),
        Heading("The runs", level=2),
        Text(
            f"Runs: {main.duration:g} s in Drake diagrams ({integrator_words(main.integrator)}), each checked by an "
            "independent SciPy integration; "
            f"upright is the state (angles mod 2π) within {UPRIGHT_BALL:g} of the upright for the last "
            f"{UPRIGHT_HOLD:g} s. Every other run is classed: at rest at an offset or a spurious equilibrium (with "
            "where, and the torque that holds it), still moving at the end (and then whether it is still "
            "approaching the upright, with its estimated arrival from the closed loop's slowest decay there), "
            "or diverged. Plants: Table I, and Drake's defaults with their damping (b<sub>1</sub> = b<sub>2</sub> = "
            f"{named_plant('drake').params.b1:g} N·m·s/rad, which "
            f"the quotient law does not model). The quotient controller uses k = "
            f"({', '.join(f'{k:g}' for k in GAINS_AS_PRINTED)}), unwrapped angles; 'spong (re-impl.)' is Drake's "
            f"algorithm with Drake's gains designed on each plant's own parameters, '{tuned_choice.label}' the tuned "
            "one on Table I, 'Drake spong' Drake's own, always designed on Drake's defaults. Row colours: upright "
            "(green), still approaching the upright (yellow), anything else (red)."
        ),
        Table(header=columns, rows=rows, widths=widths, font_size=6.2, highlights=highlights,
              caption="Quotient vs Spong: outcome class, time to upright, effort and peak rates per run."),
        Heading("What the runs show", level=2),
    ]
    for note in comparison_notes(main):
        blocks.append(Text(note, "note"))
    blocks.append(Figure(effort_figure(main), width=0.85, caption=(
        "Peak torque (log axis) and time to upright per run. Filled markers: upright at that time; open markers "
        "above the horizon: still moving but approaching the upright, at the estimated arrival; crosses: not "
        "upright and not approaching; a downward triangle on the floor of the torque axis: a peak below "
        f"{PEAK_FLOOR:g} N·m (a run that never left its equilibrium).")))
    energy_state = _ENERGY_STATE if _ENERGY_STATE in main.initial_states else next(iter(main.initial_states))
    blocks.append(Figure(energy_figure(main, plant="table1", initial_state=energy_state), width=0.85, caption=(
        f"Energy E(t) of the Table I arm from {energy_state} against the target, its energy at rest upright, for "
        "each controller on one y-scale (symlog: linear within twice the target). Drake's controller drives "
        "the energy its internal model (Drake's default arm) computes to that model's target, which is not the "
        "arm's.")))
    for plant in main.plants:
        state = next(iter(main.initial_states))
        zoom = trajectory_zoom(main, plant=plant, initial_state=state)
        blocks.append(Figure(trajectory_figure(main, plant=plant, initial_state=state), width=0.9,
                             caption=f"Trajectories on the {plant} plant from {state}: the whole run (left) and "
                             f"a zoom on its first {zoom[1] - zoom[0]:.3g} s (right: the later of {ZOOM_MINIMUM:g} s and "
                             f"{ZOOM_AFTER_PEAK:g} s past each run's largest torque), each row on one y-scale: angles modulo 2π (grey band: within "
                             f"{UPRIGHT_BALL:g} rad of the upright), rates and torque (symmetric log axis)."))

    def successes(plant: str, label: str) -> tuple[int, int]:
        rows = [row for row in main.rows if row.plant == plant and row.controller == label]
        return sum(row.summary.converged for row in rows), len(rows)

    quotient_label = ControllerChoice.quotient("unwrapped").label
    quotient_table1, quotient_drake = successes("table1", quotient_label), successes("drake", quotient_label)
    spong_table1, tuned_table1 = successes("table1", ControllerChoice.spong().label), successes("table1",
                                                                                               tuned_choice.label)
    approaching_drake = sum(1 for row in main.rows if row.plant == "drake" and row.controller == quotient_label
                            and not row.summary.converged and row.summary.outcome.approach is not None
                            and row.summary.outcome.approach.decaying)
    quotient_peak = max(row.summary.peak_abs_u for row in main.rows if row.kind == "quotient")
    limited_success = ", ".join(
        f"|u| ≤ {item.run.torque_limit:g} N·m: "
        f"{'upright' if item.summary.converged else item.summary.outcome.description}"
        for item in limited
    )
    if quotient_table1[0] == quotient_table1[1] and quotient_drake[0] == quotient_drake[1]:
        verdict = "holds"
    elif quotient_table1[0] or quotient_drake[0]:
        verdict = "holds with qualification"
    else:
        verdict = "fails"
    claims = [Claim(
        id="single_controller_swing_up_and_balance", verdict=verdict, anchor="comparison", origin="paper",
        statement="Section V: a single controller achieves both swing-up and balancing (no switching to a "
        "second strategy, unlike energy-based swing-up)",
        reason=(
            f"quotient law (unwrapped) upright from {quotient_table1[0]}/{quotient_table1[1]} states on Table I and "
            f"{quotient_drake[0]}/{quotient_drake[1]} on Drake's damped plant at {main.duration:g} s "
            f"({approaching_drake} more still approaching), with peak |u| up to {quotient_peak:.3g} N·m "
            f"({limited_success} from hanging); Spong (switching to LQR) upright from {spong_table1[0]}/"
            f"{spong_table1[1]} on Table I with Drake's gains, {tuned_table1[0]}/{tuned_table1[1]} tuned "
            f"(±{tuning.chosen.torque_bound:.3g} N·m)"
        ),
    ), Claim(
        id="spong_reimplementation_equals_drake", anchor="comparison", origin="toolkit",
        verdict="holds" if equality.holds else "fails",
        statement="The re-implemented Spong controller equals Drake's AcrobotSpongController on Drake's defaults",
        reason=(f"max |Δu| / (1 + |u_p| + |u_e|) = {equality.max_relative_du:.1e} over {equality.states} states "
                f"(tolerance {LAW_RELATIVE_TOLERANCE:g}); closed loops {equality.max_trajectory_deviation:.1e} "
                f"apart over {equality.horizon:g} s (tolerance {TRAJECTORY_TOLERANCE:g})"),
    )]
    tuned_rows = [row for row in main.rows if row.controller == tuned_choice.label]
    if tuned_rows:
        agreeing = sum(verdicts[row.initial_state][0] == bool(row.summary.converged) for row in tuned_rows)
        claims.append(Claim(
            id="tuned_spong_in_drake_diagram", anchor="comparison-tuned", origin="toolkit",
            verdict="holds" if agreeing == len(tuned_rows) else "holds with qualification",
            statement="The Spong controller tuned on the batch simulator behaves so in the Drake diagram",
            reason=(f"batch (RK4, h = {default_settings().step:g} s) and Drake-diagram verdicts agree from "
                    f"{agreeing}/{len(tuned_rows)} of the comparison's Table I states; upright in Drake from "
                    f"{tuned_table1[0]}/{tuned_table1[1]}"),
        ))
    return SectionOutput(blocks=blocks, claims=claims, findings=_findings(main, limited, tuning, tuned_choice))

"""qtoolkit.studies.comparison and qtoolkit.control.registry: a reduced comparison runs and keeps its table contract; start analysis."""

from __future__ import annotations

import json

import numpy as np
import pytest

from qtoolkit.control.registry import ControllerChoice, make_controller
from qtoolkit.core.conventions import PAPER_HANGING, drake_theta_to_paper, wrap_paper_angles
from qtoolkit.core.errors import InputError
from qtoolkit.core.files import check_writable_directory
from qtoolkit.robots.registry import named_plant
from qtoolkit.studies.comparison.figures import comparison_figures, trajectory_figure, trajectory_zoom, write_figures
from qtoolkit.studies.comparison.plan import DRAKE_TEST_STATES_THETA, comparison_initial_states, default_controllers
from qtoolkit.studies.comparison.runner import run_comparison
from qtoolkit.studies.comparison.start import analyse_start
from qtoolkit.studies.comparison.text import TABLE_COLUMNS, comparison_notes, format_table, outcome_text, table_cells

ROW_KEYS = {
    "plant", "initial_state", "x0", "controller", "kind", "angles", "design", "torque_limit", "status",
    "message", "converged", "time_to_upright", "peak_abs_u", "integral_u_squared", "peak_abs_x3",
    "peak_abs_x4", "wrap_crossings", "final_state", "final_state_wrapped", "cross_validation", "start",
    "departure_time", "integrator", "wall_time_s", "outcome",
    "spong_parameters",
}
DRAKE_TEST_STATE = drake_theta_to_paper(DRAKE_TEST_STATES_THETA["Drake run_swing_up test"])
SPONG_EXAMPLE_STATE = drake_theta_to_paper(DRAKE_TEST_STATES_THETA["Drake spong_sim example"])


@pytest.fixture(scope="module")
def reduced():
    """Drake's plant, Drake's test state, 1.5 s: quotient, the re-implemented and Drake's Spong."""
    controllers = (
        ControllerChoice("quotient", angles="unwrapped"),
        ControllerChoice("quotient", angles="unwrapped", torque_limit=20.0),
        ControllerChoice("spong"),
        ControllerChoice("drake_spong"),
    )
    lines: list[str] = []
    result = run_comparison(duration=1.5, plants=("drake",), initial_states={"drake test": DRAKE_TEST_STATE},
                            controllers=controllers, limited_plants=("drake",), progress=lines.append)
    return result, lines


def test_reduced_comparison_rows(reduced):
    result, lines = reduced
    assert [row.controller for row in result.rows] == [choice.label for choice in result.controllers]
    assert len(lines) == len(result.rows) and all(line.startswith(f"[{i + 1}/4]") for i, line in enumerate(lines))
    for row in result.rows:
        assert set(row.as_dict()) == ROW_KEYS
        assert row.cross_validation is not None and row.status == "ok"


def test_table_rows_are_strict_json(reduced):
    result, _ = reduced
    text = json.dumps(result.table_rows(), allow_nan=False)
    assert isinstance(json.loads(text), list)


def test_text_table_has_every_column_and_row(reduced, monkeypatch):
    monkeypatch.setenv("COLUMNS", "1000")  # a terminal wide enough that no cell wraps
    result, _ = reduced
    text = format_table(result)
    header = text.splitlines()[0]
    assert all(column in header for column in TABLE_COLUMNS)
    assert all(len(table_cells(row)) == len(TABLE_COLUMNS) for row in result.rows)
    assert result.integrator in text and "runge_kutta5" in text


def test_both_spong_controllers_follow_the_same_path_on_drakes_plant(reduced):
    # On Drake's own plant, from a state off the invariant set, the re-implementation and
    # Drake's controller are the same closed loop (see tests/test_spong.py for the tolerance).
    result, _ = reduced
    mine = result.runs[("drake", "drake test", "spong (re-impl.)")]
    drakes = result.runs[("drake", "drake test", "Drake spong")]
    np.testing.assert_allclose(mine.x, drakes.x, rtol=0, atol=1e-7)


def test_torque_limit_is_respected(reduced):
    result, _ = reduced
    limited = result.runs[("drake", "drake test", "quotient unwrapped |u|≤20")]
    assert np.max(np.abs(limited.u)) <= 20.0


def test_figures(reduced, tmp_path):
    result, _ = reduced
    figures = comparison_figures(result)
    assert set(figures) == {"effort", "trajectories_drake_0", "energy_drake_0"}
    axes = np.array(figures["trajectories_drake_0"].axes).reshape(5, 2)
    assert axes[-1, 0].get_ylabel() == "u [N·m]" and [axis.get_xlabel() for axis in axes[-1]] == ["t [s]"] * 2
    written = write_figures(figures, tmp_path)
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(path.name for path in written)
    assert all(path.read_text().lstrip().startswith("<?xml") for path in written)


def test_trajectories_show_the_whole_run_and_its_first_seconds_with_angles_modulo_2pi(reduced):
    result, _ = reduced
    labels = ["quotient unwrapped", "spong (re-impl.)"]
    figure = trajectory_figure(result, plant="drake", initial_state="drake test", controllers=labels)
    axes = np.array(figure.axes).reshape(5, 2)  # rows x1, x2, x3, x4, u; columns: whole run, zoom
    assert [axis.get_ylabel() for axis in axes[:, 0]] == ["x1 mod 2π [rad]", "x2 mod 2π [rad]", "x3 [rad/s]",
                                                          "x4 [rad/s]", "u [N·m]"]
    assert axes[-1, 0].get_xlim() == (0.0, result.duration)
    assert axes[-1, 1].get_xlim() == trajectory_zoom(result, plant="drake", initial_state="drake test",
                                                     controllers=labels)
    for axis in axes[:2].flat:
        # Section IV's angle panel: the upright band, and every drawn angle wrapped to [−π, π].
        band = [patch.get_extents() for patch in axis.patches]
        assert len(band) == 1
        for line in axis.lines:
            values = np.asarray(line.get_ydata(), dtype=float)
            assert np.all(np.abs(values[np.isfinite(values)]) <= np.pi + 1e-12)
    for row in axes:  # one y-scale per row
        assert row[0].get_ylim() == row[1].get_ylim()


def test_the_zoom_is_section_ivs_window_the_latest_over_the_runs():
    from types import SimpleNamespace

    t = np.linspace(0.0, 30.0, 3001)
    spike = np.where(np.abs(t - 5.0) < 0.01, 1e4, 1.0)  # a spike at 5 s: Section IV's window ends 1 s later
    flat = np.ones_like(t)
    runs = {("p", "s", "a"): SimpleNamespace(t=t, u=flat), ("p", "s", "b"): SimpleNamespace(t=t, u=spike)}
    result = SimpleNamespace(runs=runs)
    assert trajectory_zoom(result, plant="p", initial_state="s", controllers=["a"]) == (0.0, 3.0)
    start, end = trajectory_zoom(result, plant="p", initial_state="s", controllers=["a", "b"])
    assert start == 0.0 and end == pytest.approx(6.0, abs=0.02)
    with pytest.raises(InputError, match="no runs"):
        trajectory_zoom(result, plant="p", initial_state="elsewhere", controllers=["a"])


@pytest.mark.parametrize(
    ("plant_name", "choice", "x0", "can_start", "equilibrium", "invariant"),
    [
        # Exact hanging, elbow at rest: Spong's u is 0 and the point is a closed-loop equilibrium.
        ("drake", ControllerChoice("spong"), PAPER_HANGING, False, True, True),
        ("table1", ControllerChoice("drake_spong"), PAPER_HANGING, False, True, False),
        # Drake's example state: PFL with the plant's own model keeps x2 = x4 = 0 invariant ...
        ("drake", ControllerChoice("spong"), SPONG_EXAMPLE_STATE, False, False, True),
        ("drake", ControllerChoice("drake_spong"), SPONG_EXAMPLE_STATE, False, False, True),
        # ... but not when the design model differs from the plant.
        ("table1", ControllerChoice("drake_spong"), SPONG_EXAMPLE_STATE, True, False, False),
        # The quotient law is not zero at the hanging state (the paper: not an equilibrium).
        ("table1", ControllerChoice("quotient", angles="unwrapped"), PAPER_HANGING, True, False, False),
        ("drake", ControllerChoice("spong"), DRAKE_TEST_STATE, True, False, None),
    ],
)
def test_start_analysis(plant_name, choice, x0, can_start, equilibrium, invariant):
    plant = named_plant(plant_name)
    analysis = analyse_start(make_controller(choice, plant.params), plant.params, x0)
    assert analysis.can_start is can_start
    assert analysis.equilibrium is equilibrium
    assert analysis.elbow_rest_set_invariant is invariant
    if not can_start:
        # Both the hanging equilibrium and the invariant set repel: rounding decides the path.
        assert analysis.transverse_growth_rate > 100.0 and analysis.escape_time < 0.1
        assert "cannot" in analysis.verdict


def test_default_controllers_and_states():
    choices = default_controllers()
    labels = [choice.label for choice in choices]
    assert len(set(labels)) == len(labels) == 7
    states = comparison_initial_states()
    assert len(states) == 5
    np.testing.assert_allclose(states["Drake run_swing_up test"], [0.1 - np.pi, -0.1, 0.0, 0.02], rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "arguments",
    [{"name": "lqr"}, {"name": "quotient"}, {"name": "spong", "angles": "wrapped"},
     {"name": "quotient", "angles": "unwrapped", "torque_limit": -1.0}, {"name": "quotient", "angles": "circle"},
     {"name": "spong", "gains": (10.0, 1.0, 1.0, 1.0)}, {"name": "quotient", "angles": "wrapped", "gains": (1.0, -1.0, 1.0, 1.0)}],
)
def test_bad_controller_choice(arguments):
    with pytest.raises(InputError):
        ControllerChoice(**arguments)


@pytest.mark.parametrize(
    "arguments",
    [{"duration": -1.0}, {"plants": ("moon",)}, {"plants": ()}, {"workers": 0},
     {"initial_states": {"bad": [0.0, 0.0, 0.0]}},
     {"plants": ("drake",), "controllers": (ControllerChoice("quotient", angles="wrapped", torque_limit=20.0),)}],
)
def test_bad_comparison_input(arguments):
    with pytest.raises(InputError):
        run_comparison(**arguments)


def test_unwritable_figure_directory(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match="cannot write to"):
        check_writable_directory(blocker / "figures")


@pytest.mark.slow
def test_workers_give_the_same_rows():
    controllers = (ControllerChoice("spong"), ControllerChoice("drake_spong"))
    options = dict(duration=0.5, plants=("table1",), initial_states={"drake test": DRAKE_TEST_STATE},
                   controllers=controllers)
    serial = run_comparison(**options)
    parallel = run_comparison(workers=2, **options)
    for one, other in zip(serial.rows, parallel.rows):
        assert one.controller == other.controller
        np.testing.assert_array_equal(serial.runs[(one.plant, one.initial_state, one.controller)].x,
                                      parallel.runs[(other.plant, other.initial_state, other.controller)].x)


def test_notes_report_the_spong_pair(reduced):
    result, _ = reduced
    deviation, separation = result.spong_pairs()["drake"]["drake test"]
    assert separation is None and deviation < 1e-7
    assert any("same path" in note for note in comparison_notes(result))


def test_a_run_that_cannot_start_is_noted_with_its_departure():
    result = run_comparison(duration=0.3, plants=("drake",), initial_states={"hanging": PAPER_HANGING},
                            controllers=(ControllerChoice("spong"),))
    (row,) = result.rows
    assert not row.start.can_start and row.start.equilibrium
    # The re-implementation's rounding seed (~1e-16) grows at ~1.5e3 1/s: it leaves within 0.1 s.
    assert row.departure_time is not None and row.departure_time < 0.1
    assert any(note.startswith("spong (re-impl.) from hanging") and "cannot start" in note
               for note in comparison_notes(result))
    assert table_cells(row)[-1] == "cannot start (exact)"


def test_controller_choice_labels_and_families():
    assert ControllerChoice("quotient", angles="unwrapped") == ControllerChoice.quotient("unwrapped")
    assert ControllerChoice.quotient("unwrapped").gains == (10.0, 1.0, 1.0, 1.0)
    assert ControllerChoice.quotient("wrapped", torque_limit=20.0).label == "quotient wrapped |u|≤20"
    assert ControllerChoice.quotient("wrapped", (5.0, 1.0, 1.0, 1.0)).label == "quotient wrapped k = 5, 1, 1, 1"
    assert ControllerChoice.quotient("unwrapped").long_label == "quotient (unwrapped, k = 10, 1, 1, 1)"
    assert [ControllerChoice.spong().label, ControllerChoice.drake_spong().label] == ["spong (re-impl.)", "Drake spong"]
    assert [choice.family for choice in (ControllerChoice.quotient("unwrapped"), ControllerChoice.quotient("wrapped"),
                                         ControllerChoice.spong())] == ["quotient_unwrapped", "quotient_wrapped", "spong"]
    with pytest.raises(InputError):
        ControllerChoice.drake_spong().family


@pytest.mark.parametrize("name", ["quotient", "spong", "drake_spong"])
def test_make_controller_names_the_controller(name):
    choice = ControllerChoice.quotient("unwrapped") if name == "quotient" else ControllerChoice(name)
    assert make_controller(choice, named_plant("table1").params).name == name


def _tuned_parameters(bound: float = 40.0):
    from dataclasses import replace

    from qtoolkit.control.spong import SpongControllerParameters

    return replace(SpongControllerParameters.drake_default(), k_e=2.5, torque_bound=bound)


def test_a_spong_choice_carries_its_parameters_and_torque_bound_into_the_controller():
    parameters = _tuned_parameters()
    tuned = ControllerChoice.spong(parameters=parameters, tuned_for="table1")
    assert tuned == ControllerChoice("spong", spong_parameters=parameters, tuned_for="table1")
    assert tuned.family == "spong" and tuned.label == "spong tuned ±40" and tuned != ControllerChoice.spong()
    assert tuned.long_label == "Spong tuned for table1 (searched gains, ±40 N·m)"
    assert tuned.design_description("table1") == "table1 (incl. damping), tuned gains"
    assert ControllerChoice.spong(parameters=parameters).label == "spong own gains ±40"
    assert ControllerChoice.spong(parameters=parameters, torque_limit=20.0).label == "spong own gains ±40 |u|≤20"
    controller = make_controller(tuned, named_plant("table1").params)
    assert controller.controller_parameters == parameters
    # The law saturates at the carried bound, not at Drake's ±20 N·m.
    assert np.max(np.abs(controller.torque_paper(np.array([[3.0, 1.0, 5.0, -8.0], [0.5, -2.0, 9.0, 9.0]])))) <= 40.0
    assert make_controller(ControllerChoice.spong(), named_plant("table1").params).controller_parameters.torque_bound == 20.0


@pytest.mark.parametrize("arguments", [
    {"name": "quotient", "angles": "unwrapped", "spong_parameters": "tuned"},
    {"name": "drake_spong", "spong_parameters": "tuned"},
    {"name": "spong", "spong_parameters": {"k_e": 1.0}},
    {"name": "spong", "tuned_for": ""},
])
def test_spong_parameters_belong_to_the_spong_choice_only(arguments):
    if arguments.get("spong_parameters") == "tuned":
        arguments = {**arguments, "spong_parameters": _tuned_parameters()}
    with pytest.raises(InputError):
        ControllerChoice(**arguments)


def test_default_controllers_take_the_tuned_spong_after_spong():
    tuned = ControllerChoice.spong(parameters=_tuned_parameters(), tuned_for="table1")
    labels = [choice.label for choice in default_controllers(tuned=tuned)]
    assert len(labels) == 8 and labels[labels.index("spong (re-impl.)") + 1] == tuned.label


def test_an_interrupted_comparison_hands_over_the_finished_runs():
    kept = []

    def interrupt_after_the_first(line: str) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_comparison(duration=0.2, plants=("drake",), initial_states={"drake test": DRAKE_TEST_STATE},
                       controllers=(ControllerChoice.spong(), ControllerChoice.drake_spong()), cross_validate=False,
                       progress=interrupt_after_the_first, on_interrupt=kept.append)
    (partial,) = kept
    assert partial.interrupted and partial.planned_runs == 2 and [row.controller for row in partial.rows] == [
        "spong (re-impl.)"]
    assert "interrupted: 1 of 2 runs" in format_table(partial)


def test_a_run_resting_at_hanging_is_a_spurious_equilibrium():
    # Drake's controller on Drake's own plant cannot leave the exact hanging state (u = 0 there and
    # its rounding seed is smaller than the re-implementation's): over 0.3 s it rests there.
    result = run_comparison(duration=0.3, plants=("drake",), initial_states={"hanging": PAPER_HANGING},
                            controllers=(ControllerChoice.drake_spong(),), cross_validate=False)
    (row,) = result.rows
    assert row.summary.outcome.name == "spurious_equilibrium"
    assert outcome_text(row).startswith("spurious equilibrium at (x1, x2) = (3.14, 0.00) rad")
    assert row.as_dict()["outcome"]["class"] == "spurious_equilibrium"


@pytest.mark.slow
def test_damped_quotient_runs_are_approaching_and_arrive_by_the_estimate():
    # Issue 13: on Drake's damped plant the quotient law is not upright at 30 s, but still moving
    # towards it; the 30-s run's estimated arrival is checked against a 100-s run.
    options = dict(plants=("drake",), initial_states={"drake test": DRAKE_TEST_STATE},
                   controllers=(ControllerChoice.quotient("unwrapped"),), cross_validate=False)
    result = run_comparison(duration=30.0, **options)
    (short,) = result.rows
    outcome = short.summary.outcome
    assert not short.summary.converged and outcome.name == "no_equilibrium" and outcome.approach.decaying
    estimate = outcome.approach.estimated_entry_time
    assert "approaching the upright" in table_cells(short)[TABLE_COLUMNS.index("outcome")]
    (long,) = run_comparison(duration=100.0, **options).rows
    assert long.summary.converged
    arrival = long.summary.time_to_upright
    # The estimate propagates the linearisation at the upright from the final state, neglecting
    # terms of relative size r = ‖x_end‖; that moves the last crossing of the ball by about r/ω,
    # ω the slow mode's angular frequency (the tolerance of tests/test_outcomes.py's case too).
    (run,) = result.runs.values()
    eigenvalues = np.linalg.eigvals(np.asarray(run.extras["upright_jacobian"]))
    slow = eigenvalues[np.argmax(eigenvalues.real)]
    tolerance = np.linalg.norm(wrap_paper_angles(run.x[-1])) / abs(slow.imag)
    assert arrival > 30.0
    assert abs(estimate - arrival) <= tolerance

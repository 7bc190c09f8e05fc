"""Sections computed side by side (qtoolkit.report.schedule): who runs where, and the same report either way.

The sections here are module-level functions, so that the section worker (a spawned process,
which imports this module by name) can run them; each writes the pid of the process that built it
into its text, so a test can see where it ran.
"""

from __future__ import annotations

import datetime
import os
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import pytest  # noqa: E402
from matplotlib.figure import Figure as MplFigure  # noqa: E402
from pypdf import PdfReader  # noqa: E402

from qtoolkit.core.errors import ComputationFailed  # noqa: E402
from qtoolkit.report import registry  # noqa: E402
from qtoolkit.report.blocks import Anchor, Claim, Figure, Heading, SectionOutput, Text  # noqa: E402
from qtoolkit.report.builder import build_report  # noqa: E402
from qtoolkit.report.context import Section  # noqa: E402
from qtoolkit.report.schedule import plan_sections  # noqa: E402

DATE = datetime.date(2026, 1, 1)


def _quiet(_line: str) -> None:
    pass


def _output(key: str, context) -> SectionOutput:
    figure = MplFigure(figsize=(3, 2))
    figure.add_subplot().plot([0, 1, 2], [context.seed, 1, 0])
    context.progress(f"inner line of {key}")
    return SectionOutput(
        blocks=[Heading(f"Section {key}"), Anchor(f"{key}-evidence"), Text(f"built by pid {os.getpid()}"),
                Figure(figure, caption=f"A figure of {key}.")],
        claims=[Claim(f"claim_{key}", f"statement {key}", "holds", f"reason {key}", f"{key}-evidence")],
    )


def build_alpha(context) -> SectionOutput:
    return _output("alpha", context)


def build_beta(context) -> SectionOutput:
    context.cached("beta:pid", os.getpid)
    return _output("beta", context)


def build_gamma(context) -> SectionOutput:
    return _output("gamma", context)


def build_delta(context) -> SectionOutput:
    """Reuses beta's cached result: the pid of the process that computed it (see the shipping test)."""
    output = _output("delta", context)
    computed_by = context.cached("beta:pid", os.getpid)
    output.blocks.append(Text(f"beta's result computed by pid {computed_by}"))
    return output


def build_broken(_context) -> SectionOutput:
    raise ZeroDivisionError("boom in the worker")


ALPHA = Section("alpha", "Alpha", build_alpha, cost=10.0)
BETA = Section("beta", "Beta", build_beta, cost=4.0)
GAMMA = Section("gamma", "Gamma", build_gamma, uses=("beta",), cost=4.0)
DELTA = Section("delta", "Delta", build_delta, uses=("beta",), cost=6.0)


def _pids(path: Path) -> dict[str, int]:
    """{section key: the pid its text names}."""
    text = "\n".join(page.extract_text() for page in PdfReader(str(path)).pages)
    return {key: int(pid) for key, pid in re.findall(r"Section (alpha|beta|gamma)\s+built by pid (\d+)", text)}


# -- the plan ----------------------------------------------------------------------------------------


def test_sections_that_share_results_stay_together_and_the_heaviest_group_runs_here() -> None:
    plan = plan_sections([ALPHA, BETA, GAMMA], workers=2)
    assert [section.key for section in plan.local] == ["alpha"]
    assert [section.key for section in plan.worker] == ["beta", "gamma"]


def test_one_worker_or_a_local_function_keeps_everything_here() -> None:
    assert plan_sections([ALPHA, BETA, GAMMA], workers=1).worker == ()
    local = Section("local", "Local", lambda context: _output("local", context), uses=("alpha",))
    plan = plan_sections([ALPHA, BETA, GAMMA, local], workers=2)
    assert {section.key for section in plan.local} >= {"alpha", "local"}


def test_keep_here_pulls_a_group_into_this_process() -> None:
    plan = plan_sections([ALPHA, BETA, GAMMA], workers=2, keep_here=("gamma",))
    assert {section.key for section in plan.local} >= {"beta", "gamma"}


def test_the_report_s_own_plan_never_computes_a_reused_result_twice() -> None:
    """A worker section uses only worker sections; a section here that uses a worker section runs
    after every section here that does not (so it waits as late as possible)."""
    plan = plan_sections(registry.SECTIONS, workers=2)
    worker = {section.key for section in plan.worker}
    assert worker and plan.local, "the report's sections should fill both processes"
    for section in plan.worker:
        assert set(section.uses) <= worker, section.key
    waits = [bool(set(section.uses) & worker) for section in plan.local]
    assert waits == sorted(waits), [section.key for section in plan.local]
    assert {section.key for section in (*plan.local, *plan.worker)} == {section.key for section in registry.SECTIONS}


def test_the_plan_is_the_shortest_predicted_split() -> None:
    """Of the allowed splits, the plan's predicted build is the shortest (every split tried here)."""
    from itertools import product

    from qtoolkit.report.schedule import predicted_seconds

    sections = [ALPHA, BETA, GAMMA, DELTA]
    plan = plan_sections(sections, workers=2)
    chosen = predicted_seconds(plan.local, plan.worker)
    for lanes in product((False, True), repeat=len(sections)):
        worker = [section for section, moved in zip(sections, lanes) if moved]
        keys = {section.key for section in worker}
        if any(not set(section.uses) <= keys for section in worker):
            continue
        local = [section for section, moved in zip(sections, lanes) if not moved]
        assert chosen <= predicted_seconds(local, worker) + 1e-9, (keys, chosen)


# -- running ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_worker_sections_run_in_another_process_and_the_report_is_the_same(tmp_path: Path) -> None:
    lines: list[str] = []
    side = build_report(tmp_path / "side.pdf", sections=[ALPHA, BETA, GAMMA], progress=lines.append, date=DATE,
                        workers=2)
    alone = build_report(tmp_path / "alone.pdf", sections=[ALPHA, BETA, GAMMA], progress=_quiet, date=DATE,
                         workers=1)
    pids_side, pids_alone = _pids(side.path), _pids(alone.path)
    assert pids_side["alpha"] == os.getpid() and pids_side["beta"] == pids_side["gamma"] != os.getpid()
    assert set(pids_alone.values()) == {os.getpid()}
    assert [claim.id for claim in side.claims] == [claim.id for claim in alone.claims] == [
        "claim_alpha", "claim_beta", "claim_gamma"]  # report order, whatever finished first
    assert side.page_count == alone.page_count
    assert "inner line of beta" in lines  # the worker's progress reaches the caller's sink
    assert list(side.section_seconds)[:3] == ["alpha", "beta", "gamma"]


def test_a_section_here_gets_the_worker_s_cached_result_instead_of_computing_it() -> None:
    """Beta in the worker caches its pid; delta here reuses it: it receives the worker's value
    (computed once, there), after beta has arrived."""
    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.report.context import ReportContext
    from qtoolkit.report.schedule import SectionPlan, run_sections

    context = ReportContext(seed=1, quick=True, params=AcrobotParams.table1(), date=DATE, progress=_quiet)
    order: list[str] = []
    outputs = {}

    def finished(section, output, _seconds) -> None:
        order.append(section.key)
        outputs[section.key] = output

    run_sections(SectionPlan(local=(DELTA,), worker=(BETA,)), context, build_here=lambda section: section.build(context),
                 finished=finished)
    assert order == ["beta", "delta"]
    worker_pid = context.computed("beta:pid")
    assert worker_pid != os.getpid()
    texts = [block.text for block in outputs["delta"].blocks if isinstance(block, Text)]
    assert f"beta's result computed by pid {worker_pid}" in texts


def test_a_failing_worker_section_is_named_nothing_is_written_and_the_worker_is_gone(tmp_path: Path) -> None:
    out = tmp_path / "r.pdf"
    broken = Section("broken", "Broken in the worker", build_broken, cost=1.0)
    with pytest.raises(ComputationFailed, match="'Broken in the worker' failed: ZeroDivisionError: boom in the worker"):
        build_report(out, sections=[ALPHA, broken], progress=_quiet, date=DATE, workers=2)
    assert not out.exists()
    assert _spawned_children() == []


def _spawned_children() -> list[Path]:
    """This process's children started by multiprocessing's spawn, from /proc."""
    return [entry for entry in Path("/proc").iterdir() if entry.name.isdigit()
            and _parent_of(entry) == os.getpid() and "spawn_main" in _command_of(entry)]


def _parent_of(entry: Path) -> int | None:
    try:
        return int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _command_of(entry: Path) -> str:
    try:
        return (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_a_ctrl_c_held_while_the_worker_starts_stops_the_worker(monkeypatch) -> None:
    """A Ctrl-C that arrives while the worker starts is held, then raised as the start ends, before
    run_sections holds the worker: the worker must be stopped there (it ran on, and printed a
    BrokenPipeError traceback once this process stopped reading)."""
    import contextlib

    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.report import schedule
    from qtoolkit.report.context import ReportContext

    @contextlib.contextmanager
    def interrupted_during_the_start():
        yield
        raise KeyboardInterrupt  # what interrupts_held does with a signal it held

    monkeypatch.setattr(schedule, "interrupts_held", interrupted_during_the_start)
    context = ReportContext(seed=1, quick=True, params=AcrobotParams.table1(), date=DATE, progress=_quiet)
    with pytest.raises(KeyboardInterrupt):
        schedule.run_sections(schedule.SectionPlan(local=(ALPHA,), worker=(BETA,)), context,
                              build_here=lambda section: section.build(context), finished=lambda *_: None)
    assert _spawned_children() == []


def test_a_ctrl_c_just_after_the_worker_started_stops_the_worker(monkeypatch) -> None:
    """The same with the Ctrl-C arriving once the start is over, while the result reader is set up
    (the moment a group's Ctrl-C sent as the worker appears can land): left running, the worker
    (which ignores SIGTERM) kept multiprocessing's exit handler waiting for ever."""
    import threading

    from qtoolkit.core.params import AcrobotParams
    from qtoolkit.report import schedule
    from qtoolkit.report.context import ReportContext

    class InterruptedReader(threading.Thread):
        def start(self) -> None:
            raise KeyboardInterrupt  # the signal, raised at the next bytecode after the start

    monkeypatch.setattr(schedule.threading, "Thread", InterruptedReader)
    context = ReportContext(seed=1, quick=True, params=AcrobotParams.table1(), date=DATE, progress=_quiet)
    with pytest.raises(KeyboardInterrupt):
        schedule.run_sections(schedule.SectionPlan(local=(ALPHA,), worker=(BETA,)), context,
                              build_here=lambda section: section.build(context), finished=lambda *_: None)
    assert _spawned_children() == []

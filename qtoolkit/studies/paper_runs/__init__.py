"""Section IV's simulations rerun: three initial states, 30 s, both angle treatments, Table I.

For each (initial state, angle treatment) the closed loop is simulated in Drake
(:func:`qtoolkit.sim.simulation.simulate_closed_loop`), integrated again independently
(:func:`qtoolkit.sim.reference.integrate_reference`) and the two compared. One concept per module:

:mod:`~qtoolkit.studies.paper_runs.runs`
    The runs, each summarised (:func:`qtoolkit.sim.metrics.summarize_run`) and cross-validated.
:mod:`~qtoolkit.studies.paper_runs.crossings`
    Where x1 or x2 passes an odd multiple of π (the ``wrapped`` law jumps there), located
    precisely, with the size of the jump in u.
:mod:`~qtoolkit.studies.paper_runs.observations`
    The three observations of Section IV as computed verdicts, each with its criterion.
:mod:`~qtoolkit.studies.paper_runs.text`
    The runs in words and as table rows.
:mod:`~qtoolkit.studies.paper_runs.figures`
    Figs. 2 and 3's panels plus u(t), per treatment.
"""

__all__: list[str] = []

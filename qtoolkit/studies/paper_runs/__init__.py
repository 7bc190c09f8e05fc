"""Section IV's simulations rerun: three initial states, 30 s, both angle treatments, Table I.

Each run is simulated in Drake, integrated again independently and the two compared. One concept
per module: :mod:`~qtoolkit.studies.paper_runs.runs` (the runs, summarised and cross-validated),
:mod:`~qtoolkit.studies.paper_runs.crossings` (where an angle passes an odd multiple of π, the
``wrapped`` law's jumps), :mod:`~qtoolkit.studies.paper_runs.observations` (Section IV's three
observations as computed verdicts), :mod:`~qtoolkit.studies.paper_runs.text` (the runs in words and
table rows), :mod:`~qtoolkit.studies.paper_runs.figures` (Figs. 2 and 3 redrawn, phase portraits,
the torque-limited runs, the wrapped law's jump, and any one run for ``qtoolkit simulate --plot``)
and :mod:`~qtoolkit.studies.paper_runs.filmstrip` (the arm's poses at chosen times).
"""

__all__: list[str] = []

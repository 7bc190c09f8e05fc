"""Batch closed-loop simulation at scale: many initial states × gain and parameter sets at once.

Layout (imports point down the list, never up):

``codegen``
    numba source generated from the toolkit's sympy expressions — the quotient law
    (:func:`qtoolkit.method.backward.law_expression`, both angle treatments), the Spong law (the
    algorithm of :mod:`qtoolkit.control.spong`) and the plant (:func:`qtoolkit.model.derivation.derive_physical`)
    — assembled with ``kernel_template`` into one module per controller family
    (:data:`qtoolkit.control.registry.KERNEL_FAMILIES`), compiled once and cached in the user's
    cache (never in the repository).
``simulator``
    :class:`BatchProblem` (every per-run input as an array) and :func:`simulate` (fixed-step RK4,
    continuous or zero-order-hold control, torque limit, delay, noise, early stop), with the
    success criterion of :mod:`qtoolkit.sim.metrics`; :func:`choice_problem` builds a problem for a
    :class:`qtoolkit.control.registry.ControllerChoice`.
``distributed``
    :func:`run_batch`: local on all cores by default, or chunked over a Dask cluster
    (``scheduler=ADDRESS``), with the same results whatever the chunking.
``outcomes``
    The five outcome classes of :mod:`qtoolkit.sim.outcomes` for batch runs, which have no log:
    the closed loop's accelerations at the final state from the kernel, the linearised approach to
    the upright of runs still moving, and longer reruns of those runs.
``study``
    What every study shares: the step and horizon, the controllers compared, progress, output files.
``doa``, ``tune``, ``robustness``
    The studies, which compute and return data: domain-of-attraction maps with their step checks
    and spurious equilibria, the gain search and the saturation study, the RealAIGym-style
    robustness table with its margins.
``claims``, ``tables``, ``figures``
    What is made of a finished study: verdicts on the paper's claims, rows of text for the command
    line and the report, matplotlib figures.
"""

__all__: list[str] = []

"""The quotient controller against Drake's energy swing-up (Spong), on the same plants, from the same states.

One concept per module:

:mod:`~qtoolkit.studies.comparison.plan`
    What is compared: the plants, the initial states (the paper's and Drake's own), the
    controllers (:class:`qtoolkit.control.registry.ControllerChoice`), the horizon and the
    integrator.
:mod:`~qtoolkit.studies.comparison.start`
    Whether a controller can leave an initial state at all (an equilibrium of the closed loop,
    an invariant set, a law undefined there), by computation.
:mod:`~qtoolkit.studies.comparison.runner`
    The runs (Drake diagram, summary, ``solve_ivp`` cross-validation) and their result.
:mod:`~qtoolkit.studies.comparison.text`
    The result in words: the text table, the notes, the progress lines.
:mod:`~qtoolkit.studies.comparison.spong_equality`
    The proof that the re-implemented Spong controller equals Drake's on Drake's defaults.
:mod:`~qtoolkit.studies.comparison.figures`
    The study's matplotlib figures.
"""

__all__: list[str] = []

"""The quotient controller against Drake's energy swing-up (Spong), on the same plants, from the same states.

One concept per module, in pipeline order: :mod:`~qtoolkit.studies.comparison.plan` (what is
compared), :mod:`~qtoolkit.studies.comparison.start` (whether a controller can leave an initial
state at all), :mod:`~qtoolkit.studies.comparison.runner` (the runs, cross-validated, and their
result), :mod:`~qtoolkit.studies.comparison.text` (the result in words),
:mod:`~qtoolkit.studies.comparison.spong_equality` (the re-implemented Spong controller equals
Drake's on Drake's defaults), :mod:`~qtoolkit.studies.comparison.tuned_spong` (the Spong controller
tuned for the Table I arm by a seeded batch search) and :mod:`~qtoolkit.studies.comparison.figures`.
"""

__all__: list[str] = []

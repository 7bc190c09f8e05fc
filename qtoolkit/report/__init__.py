"""The PDF validation report (`qtoolkit report`).

:mod:`~qtoolkit.report.builder` runs the sections listed in :mod:`~qtoolkit.report.registry`,
:mod:`~qtoolkit.report.render` typesets their :mod:`~qtoolkit.report.blocks`.
"""

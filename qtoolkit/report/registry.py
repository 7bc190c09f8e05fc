"""The report's sections, in order. Adding a section is one line here plus its module.

Each entry is a :class:`~qtoolkit.report.context.Section`: a key, a title, and a
``build(context) -> SectionOutput`` function (in :mod:`qtoolkit.report.sections`). Sections compute
their own numbers and claims; the summary of claims is assembled from them.
"""

from __future__ import annotations

from qtoolkit.report.context import Section
from qtoolkit.report.sections import (
    comparison,
    conventions,
    crosscheck,
    eigenvalues,
    involutivity,
    paper_claims,
    simulations,
    studies,
    sweep,
    zeta,
)

__all__ = ["SECTIONS"]

#: ``uses`` names the sections whose cached results a section reuses (computed once: see
#: :mod:`qtoolkit.report.schedule`); ``cost`` is a section's share of a full build [s] for splitting
#: the sections between the two processes: warm full build, ``analysis/report_timing.py``, on the
#: 2-core AMD EPYC of 2026-12-25 (speed probe 0.09 s: qtoolkit.core.machine.speed_probe).
SECTIONS: list[Section] = [
    Section("conventions", "Conventions and parameters", conventions.build, cost=0.1),
    Section("crosscheck", "Section II: the model against Pinocchio and Drake", crosscheck.build, cost=2.7),
    Section("paper_claims", "The paper's claims, checked as a derivation file", paper_claims.build, cost=15.6),
    Section("sweep", "Section III: the quotient method, equation by equation", sweep.build, cost=0.5),
    Section("zeta", "ζ: closed form, continuation and the claimed singularity", zeta.build, cost=0.4),
    Section("involutivity", "Involutivity: acrobot, pendubot and cart-pole", involutivity.build,
            uses=("paper_claims",), cost=0.6),
    Section("eigenvalues", "The controller linearised at the upright", eigenvalues.build,
            uses=("paper_claims",), cost=0.2),
    Section("simulations", "Section IV: the paper's simulations, rerun", simulations.build,
            uses=("paper_claims",), cost=5.0),
    Section("comparison", "Comparison with Drake's energy-based swing-up", comparison.build,
            uses=("simulations",), cost=31.1),
    # Batch studies (qtoolkit.studies.batch); a further study is one more line here.
    Section("doa", "Domain of attraction", studies.build_domain_of_attraction, cost=7.4),
    Section("gains", "Gains and torque limits", studies.build_gains, cost=8.5),
    Section("robustness", "Robustness", studies.build_robustness, cost=4.6),
]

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

SECTIONS: list[Section] = [
    Section("conventions", "Conventions and parameters", conventions.build),
    Section("crosscheck", "Section II: the model against Pinocchio and Drake", crosscheck.build),
    Section("paper_claims", "The paper's claims, checked as a derivation file", paper_claims.build),
    Section("sweep", "Section III: the quotient method, equation by equation", sweep.build),
    Section("zeta", "ζ: closed form, continuation and the claimed singularity", zeta.build),
    Section("involutivity", "Involutivity: acrobot, pendubot and cart-pole", involutivity.build),
    Section("eigenvalues", "The controller linearised at the upright", eigenvalues.build),
    Section("simulations", "Section IV: the paper's simulations, rerun", simulations.build),
    Section("comparison", "Comparison with Drake's energy-based swing-up", comparison.build),
    # Batch studies (qtoolkit.studies.batch); a further study is one more line here.
    Section("doa", "Domain of attraction", studies.build_domain_of_attraction),
    Section("gains", "Gains and torque limits", studies.build_gains),
    Section("robustness", "Robustness", studies.build_robustness),
]

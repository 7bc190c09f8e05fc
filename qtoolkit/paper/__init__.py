"""The paper's equations *as printed*, transcribed once and never edited to agree.

"Quotient method for controlling the acrobot" (``shared/paper/quotient-method-acrobot.txt``).
One module per section, and :mod:`qtoolkit.paper.distributions` for the statements about the
distributions Δ_k that Sections II, III-A and V make; every name says what it transcribes. The
toolkit's own derivations live elsewhere (:mod:`qtoolkit.model.derivation`,
:mod:`qtoolkit.method.sweep`) and are compared with these transcriptions, never mixed with them.
"""

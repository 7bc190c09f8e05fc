"""Derivations as input: a user's equations of motion in a TOML file, parsed safely and validated.

The stage just above :mod:`qtoolkit.core`: :mod:`~qtoolkit.derivations.expressions` turns an
expression's text into sympy by a whitelisted walk of its syntax tree (text is data, never code);
:mod:`~qtoolkit.derivations.document` reads and validates a derivation file into a
:class:`~qtoolkit.derivations.document.Derivation`; :mod:`~qtoolkit.derivations.kinds` says what
the three generated robot kinds need; :mod:`~qtoolkit.derivations.claims` reads and validates
a file's ``[controller]`` and ``[[claims]]`` (never importing a ``python`` controller);
:mod:`~qtoolkit.derivations.templates` gives a commented starting file for each kind. The bundled derivations (the quotient paper's Section II as printed, a
textbook pendubot and cart-pole) are package data under ``bundled/``.
"""

"""Exceptions with a meaning for the command line.

:class:`InputError` is bad input from the user (a file, a flag, a parameter): the CLI prints its
message as one line on stderr and exits with code 2. Everything else is either a finding (a
verdict in the output) or a defect of the toolkit.
"""

from __future__ import annotations

__all__ = ["ComputationFailed", "InputError"]


class InputError(ValueError):
    """Bad input named in one line; the CLI exits with code 2."""


class ComputationFailed(RuntimeError):
    """A computation that ran but could not finish (a diverging run, a failing integrator).

    The CLI prints the message and exits with code 1, keeping whatever was computed up to then.
    """

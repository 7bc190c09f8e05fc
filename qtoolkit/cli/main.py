"""The ``qtoolkit`` command line: one subcommand per module in :mod:`qtoolkit.cli.commands`.

Each command module defines ``NAME``, ``HELP``, ``ORDER`` (its place in ``--help``),
``add_arguments(parser)`` and ``run(args) -> int``, and keeps heavy imports (Drake, Pinocchio,
sympy derivations) inside ``run`` so that ``qtoolkit --help`` stays fast. Exit codes: 0 done,
1 the computation found the toolkit itself at fault or could not finish, 2 bad input (one line
on stderr, no traceback), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).

SIGTERM is handled like Ctrl-C: it raises :class:`Terminated` (a KeyboardInterrupt) in the main
thread, so the same clean-up runs (worker processes stopped, temporary files removed, no output
half-written) and the command ends with one line; a clean-up that takes longer than
:data:`TERMINATION_GRACE_SECONDS` is cut short.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import re
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from qtoolkit.cli import commands
from qtoolkit.core import text_table
from qtoolkit.core.processes import forget_handled_interrupt
from qtoolkit.core.errors import ComputationFailed, InputError

__all__ = [
    "EXIT_INTERRUPTED", "EXIT_TERMINATED", "TERMINATION_GRACE_SECONDS", "Terminated", "attach_negative_values",
    "build_parser", "main",
]

#: Exit codes after Ctrl-C and after SIGTERM: 128 + the signal's number, as a shell reports them.
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM
#: After SIGTERM, how long the command's clean-up may take before the process ends at once with
#: exit code 143 [s]. A supervisor (systemd, docker, a batch queue) counts on a prompt exit; the
#: quick report's clean-up takes 1.3 s, and a process pool waiting for its running tasks could
#: otherwise hold the exit for minutes.
TERMINATION_GRACE_SECONDS = 5.0


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C raises KeyboardInterrupt (and caught by the same clean-up)."""


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit code 2), and options are never
    abbreviated (``--sample`` is refused, not taken for ``--samples``)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _command_modules():
    modules = [
        importlib.import_module(f"{commands.__name__}.{info.name}")
        for info in pkgutil.iter_modules(commands.__path__)
        if not info.name.startswith("_")
    ]
    return sorted(modules, key=lambda module: (module.ORDER, module.NAME))


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand registered."""
    from qtoolkit import __version__

    parser = _OneLineParser(
        prog="qtoolkit", description="Check the quotient-method acrobot paper, and derivation files of your own, against Pinocchio, Drake and MuJoCo.",
        epilog=f"Exit codes: 0 done, 1 the toolkit failed, 2 bad input, {EXIT_INTERRUPTED} interrupted (Ctrl-C), "
               f"{EXIT_TERMINATED} terminated (SIGTERM: handled like Ctrl-C; a clean-up longer than "
               f"{TERMINATION_GRACE_SECONDS:g} s is cut short).",
    )
    parser.add_argument("--version", action="version", version=f"qtoolkit {__version__}")
    parser.add_argument("--wide", action="store_true",
                        help="print tables with every cell on one line (default: wrap wide tables to the terminal)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    subparsers.required = True
    for module in _command_modules():
        subparser = subparsers.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(subparser)
        subparser.set_defaults(run=module.run)
    return parser


#: A token that is a value, not an option, although it starts with "-": a negative number, or a
#: list starting with one, including -inf and -nan (which the option's type then refuses by name).
_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def attach_negative_values(argv: Sequence[str]) -> list[str]:
    """Join ``--option -1,2`` into ``--option=-1,2``.

    argparse takes a token starting with "-" for an option unless it is a plain negative number,
    so a state or gain list with a negative first entry (``--x0 -0.5,0,0,0``) would be refused,
    and so would ``--x0 -inf,0,0,0`` ("expected one argument" instead of the value's own error).
    The only positional argument of any qtoolkit command is ``check``'s FILE, a path, which does
    not look like a negative number, and no option is spelt ``-i…`` or ``-n…``; so a
    negative-looking token after an option can only be that option's value.
    """
    tokens = list(argv)
    joined: list[str] = []
    index = 0
    while index < len(tokens):
        token = tokens[index]
        following = tokens[index + 1] if index + 1 < len(tokens) else None
        if token.startswith("--") and "=" not in token and following is not None and _NEGATIVE_VALUE.match(following):
            joined.append(f"{token}={following}")
            index += 2
        else:
            joined.append(token)
            index += 1
    return joined


class _TerminationHandler:
    """The SIGTERM handler while a command runs: raise :class:`Terminated`, and bound the clean-up.

    The first SIGTERM also starts a deadline: if the command has not returned
    :data:`TERMINATION_GRACE_SECONDS` later (a pool waiting for its running tasks, a library
    that swallowed the exception), the process ends at once with the same one line and exit
    code; its children die with it (they were started with a parent-death signal).
    """

    def __init__(self, command: str) -> None:
        self._command = command
        self._deadline: threading.Timer | None = None

    def __call__(self, _signal_number, _frame) -> None:
        if self._deadline is None:
            self._deadline = threading.Timer(TERMINATION_GRACE_SECONDS, self._end_now)
            self._deadline.daemon = True
            self._deadline.start()
        raise Terminated

    def _end_now(self) -> None:
        # os.write, not print: the main thread may hold sys.stderr's lock.
        line = (f"qtoolkit {self._command}: terminated (SIGTERM; its clean-up took longer than "
                f"{TERMINATION_GRACE_SECONDS:g} s)\n")
        try:
            os.write(sys.stderr.fileno(), line.encode())
        finally:
            os._exit(EXIT_TERMINATED)

    def disarm(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()


@contextmanager
def _sigterm_handled(command: str) -> Iterator[_TerminationHandler | None]:
    """SIGTERM raises :class:`Terminated` while the command runs (main thread only; restored after)."""
    if threading.current_thread() is not threading.main_thread():
        yield None
        return
    handler = _TerminationHandler(command)
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield handler
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qtoolkit`` console script and of ``python -m qtoolkit``."""
    parser = build_parser()
    args = parser.parse_args(attach_negative_values(sys.argv[1:] if argv is None else argv))
    text_table.set_wrapping(not args.wide)
    handler = None
    try:
        with _sigterm_handled(args.command) as handler:
            return int(args.run(args))
    except InputError as error:
        print(f"qtoolkit {args.command}: error: {error}", file=sys.stderr)
        return 2
    except ComputationFailed as error:
        print(f"qtoolkit {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except Terminated:
        print(f"qtoolkit {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"qtoolkit {args.command}: interrupted", file=sys.stderr)
        forget_handled_interrupt()  # else a Ctrl-C caught in a module's loading ends the process by SIGINT
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        return 0
    finally:
        if handler is not None:
            handler.disarm()


if __name__ == "__main__":
    sys.exit(main())

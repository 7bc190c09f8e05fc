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
import atexit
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

    def __init__(self, command: str, received: list[int]) -> None:
        self._command = command
        self._received = received
        self._deadline: threading.Timer | None = None

    def __call__(self, signal_number, _frame) -> None:
        self._received.append(signal_number)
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
def _signals_handled(command: str) -> Iterator[list[int]]:
    """While the command runs, SIGTERM raises :class:`Terminated` and both it and Ctrl-C are recorded
    (main thread only; the handlers are restored after). Yields the signals received, in order.

    The record is for an interrupt that a library turns into an error of its own: a compiled
    module that Ctrl-C interrupts while it loads raises ``ImportError: initialization failed``
    (pybind11's modules: pydrake, mujoco). After a signal, that error is the signal's doing."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    termination = _TerminationHandler(command, received)
    previous_terminate = signal.signal(signal.SIGTERM, termination)
    previous_interrupt = signal.getsignal(signal.SIGINT)
    if previous_interrupt is signal.default_int_handler:
        def interrupt(signal_number, frame) -> None:
            received.append(signal_number)
            signal.default_int_handler(signal_number, frame)

        signal.signal(signal.SIGINT, interrupt)
    try:
        yield received
    finally:
        termination.disarm()
        signal.signal(signal.SIGTERM, previous_terminate)
        if previous_interrupt is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_interrupt)


def _ended_by_signal(command: str, terminated: bool) -> int:
    if terminated:
        print(f"qtoolkit {command}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    print(f"qtoolkit {command}: interrupted", file=sys.stderr)
    forget_handled_interrupt()  # else a Ctrl-C caught in a module's loading ends the process by SIGINT
    return EXIT_INTERRUPTED


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qtoolkit`` console script and of ``python -m qtoolkit``."""
    parser = build_parser()
    args = parser.parse_args(attach_negative_values(sys.argv[1:] if argv is None else argv))
    text_table.set_wrapping(not args.wide)
    with _signals_handled(args.command) as received:
        try:
            return int(args.run(args))
        except KeyboardInterrupt as interrupt:  # Terminated too
            return _ended_by_signal(args.command, terminated=isinstance(interrupt, Terminated))
        except Exception as error:
            if received:  # the error is the signal's doing (see _signals_handled)
                return _ended_by_signal(args.command, terminated=received[0] == signal.SIGTERM)
            if isinstance(error, InputError):
                print(f"qtoolkit {args.command}: error: {error}", file=sys.stderr)
                return 2
            if isinstance(error, ComputationFailed):
                print(f"qtoolkit {args.command}: failed: {error}", file=sys.stderr)
                return 1
            if isinstance(error, BrokenPipeError):
                return 0
            raise


def console() -> int:
    """The ``qtoolkit`` console script and ``python -m qtoolkit``: :func:`main`, then the end of the
    process without the interpreter's teardown of its objects.

    Tearing down the modules and the millions of objects a report leaves (sympy's caches, the
    sections' results) takes the interpreter 1.6 s after the quick report is written (measured)
    and has nothing left to do. So the exit does what the interpreter's does first — waits for the
    threads that are not daemons (idle executor workers are told to end), runs the exit handlers
    (multiprocessing's, the batch kernels' temporary folder) — flushes the output streams, and
    ends the process with the command's exit code. Tests call :func:`main` in their own process."""
    code = main()
    shutdown = getattr(threading, "_shutdown", None)  # CPython's own first step of its exit
    if shutdown is None:
        return code
    shutdown()
    atexit._run_exitfuncs()  # noqa: SLF001 - the exit handlers, as the interpreter's exit runs them
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more can reach it
            pass
    _flush_c_streams()
    os._exit(code)


def _flush_c_streams() -> None:
    """Flush the C library's output buffers too (a compiled library's printf to a pipe), which
    ``os._exit`` would otherwise drop."""
    import ctypes

    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing of it was buffered by us
        pass


if __name__ == "__main__":
    sys.exit(console())

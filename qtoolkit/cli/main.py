"""The ``qtoolkit`` command line: one subcommand per module in :mod:`qtoolkit.cli.commands`.

Each command module defines ``NAME``, ``HELP``, ``ORDER`` (its place in ``--help``),
``add_arguments(parser)`` and ``run(args) -> int``, and keeps heavy imports (Drake, Pinocchio,
sympy derivations) inside ``run`` so that ``qtoolkit --help`` stays fast. Exit codes: 0 done,
1 the computation found the toolkit itself at fault or could not finish, 2 bad input (one line
on stderr, no traceback), 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
from collections.abc import Sequence

from qtoolkit.cli import commands
from qtoolkit.core.errors import ComputationFailed, InputError

__all__ = ["attach_negative_values", "build_parser", "main"]


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (and exit code 2)."""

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
        prog="qtoolkit", description="Check the quotient-method acrobot paper, and derivation files of your own, against Pinocchio, Drake and MuJoCo."
    )
    parser.add_argument("--version", action="version", version=f"qtoolkit {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_OneLineParser)
    subparsers.required = True
    for module in _command_modules():
        subparser = subparsers.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(subparser)
        subparser.set_defaults(run=module.run)
    return parser


_NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d)")


def attach_negative_values(argv: Sequence[str]) -> list[str]:
    """Join ``--option -1,2`` into ``--option=-1,2``.

    argparse takes a token starting with "-" for an option unless it is a plain negative number,
    so a state or gain list with a negative first entry (``--x0 -0.5,0,0,0``) would be refused.
    The only positional argument of any qtoolkit command is ``check``'s FILE, a path, which does
    not look like a negative number; so a negative-looking token after an option can only be
    that option's value.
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``qtoolkit`` console script and of ``python -m qtoolkit``."""
    parser = build_parser()
    args = parser.parse_args(attach_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        return int(args.run(args))
    except InputError as error:
        print(f"qtoolkit {args.command}: error: {error}", file=sys.stderr)
        return 2
    except ComputationFailed as error:
        print(f"qtoolkit {args.command}: failed: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"qtoolkit {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())

"""Subcommands of ``qtoolkit``: thin layers that parse, call the library, and print or write.

Every module here defines ``NAME``, ``HELP``, ``ORDER``, ``add_arguments(parser)`` and
``run(args) -> int``; :mod:`qtoolkit.cli.main` discovers them. Shared argument validators live in
:mod:`qtoolkit.cli.commands._arguments`.
"""

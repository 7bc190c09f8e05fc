"""Options shared by ``qtoolkit doa``, ``tune`` and ``robustness`` (argparse types give one-line errors),
the checks every one of them makes before computing (work, memory, the ``--out`` set), and the way
the three commands finish: files, then JSON or tables."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from qtoolkit.cli.commands._arguments import non_negative_int, positive_float, positive_int

__all__ = [
    "add_common", "axes_pair", "budget", "check_out", "finish", "grid_size", "interval", "limits_list", "print_json",
    "runner",
]


def grid_size(text: str) -> tuple[int, int]:
    """``N`` or ``N1,N2``: grid points along each axis; each an integer ≥ 1."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) not in (1, 2):
        raise argparse.ArgumentTypeError(f"grid: expected N or N1,N2, got {text!r}")
    values = []
    for part in parts:
        try:
            values.append(positive_int(part))
        except argparse.ArgumentTypeError as error:
            if part.lstrip("+-").isdigit() and len(part) < 30 and int(part) < 1:
                raise argparse.ArgumentTypeError(
                    f"grid: every size must be at least 1, got {text!r} (a grid of zero size)") from None
            raise argparse.ArgumentTypeError(f"grid: {error} (in {text[:40]!r})") from None
    return (values[0], values[-1])


def interval(text: str) -> tuple[float, float]:
    """``LOW,HIGH``: two finite numbers (emptiness is checked by the library, with the axis named).

    A negative lower end must be attached with ``=`` (``--range-a=-3,3``), or argparse takes it
    for an option.
    """
    parts = [part.strip() for part in text.split(",")]
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"range: expected LOW,HIGH, got {text!r}") from None
    if len(values) != 2 or not all(math.isfinite(value) for value in values):
        raise argparse.ArgumentTypeError(f"range: expected two finite numbers LOW,HIGH, got {text!r}")
    return (values[0], values[1])


def axes_pair(text: str) -> tuple[int, int]:
    """``xi,xj``: two distinct state components."""
    from qtoolkit.studies.batch.doa import STATE_NAMES

    parts = [part.strip().lower() for part in text.split(",")]
    if len(parts) != 2 or any(part not in STATE_NAMES for part in parts) or parts[0] == parts[1]:
        raise argparse.ArgumentTypeError(f"axes: expected two distinct names of x1,x2,x3,x4, got {text!r}")
    return (STATE_NAMES.index(parts[0]), STATE_NAMES.index(parts[1]))


def limits_list(text: str) -> tuple[float, ...]:
    """Comma-separated positive numbers; ``inf`` (or ``none``) for no limit."""
    values = []
    for part in text.split(","):
        part = part.strip().lower()
        try:
            value = math.inf if part in ("inf", "none") else float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"limits: expected numbers or inf, got {part!r}") from None
        if math.isnan(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"limits: every limit must be positive, got {part!r}")
        values.append(value)
    if not values:
        raise argparse.ArgumentTypeError("limits: the list is empty")
    return tuple(values)


def add_common(parser: argparse.ArgumentParser, *, default_seed: int = 0) -> None:
    """--step, --duration, --max-work, --max-memory, --out, --figure-format, --scheduler, --seed, --json,
    --no-progress."""
    from qtoolkit.studies.batch.study import (
        BENCHMARK_STATE_STEPS_PER_SECOND, BYTES_PER_RUN, DEFAULT_DURATION, DEFAULT_STEP, MAX_MEMORY_BYTES,
        MAX_STATE_STEPS,
    )

    parser.add_argument("--step", type=positive_float, default=DEFAULT_STEP, metavar="H",
                        help=f"RK4 step [s] (default {DEFAULT_STEP:g}, justified by the step-halving study)")
    parser.add_argument("--duration", type=positive_float, default=DEFAULT_DURATION, metavar="T",
                        help=f"horizon of every run [s] (default {DEFAULT_DURATION:g})")
    minutes = MAX_STATE_STEPS / BENCHMARK_STATE_STEPS_PER_SECOND / 60
    parser.add_argument("--max-work", type=positive_float, default=MAX_STATE_STEPS, metavar="STATE_STEPS",
                        help=f"refuse, before starting, a study estimated above this many state-steps (runs × "
                             f"duration/step; default {MAX_STATE_STEPS:.0e}, about {minutes:.0f} min on 2 cores); "
                             f"raise it deliberately for a larger study")
    parser.add_argument("--max-memory", type=positive_float, default=MAX_MEMORY_BYTES / 2**30, metavar="GIB",
                        help=f"refuse, before starting, a study estimated above this much memory [GiB] "
                             f"(default {MAX_MEMORY_BYTES / 2**30:g}; {BYTES_PER_RUN} bytes per run held at once)")
    parser.add_argument("--out", metavar="DIR",
                        help="write the data (npz) and the figures to this folder, checked before computing; the "
                             "set replaces the previous one whole or not at all, keeping the files' permissions")
    parser.add_argument("--figure-format", choices=("pdf", "svg", "png"), default="pdf",
                        help="format of the figures written to --out (default pdf)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on an existing Dask cluster (tcp://host:port) instead of locally")
    parser.add_argument("--seed", type=non_negative_int, default=default_seed, metavar="S",
                        help=f"random seed (default {default_seed})")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")


def runner(args: argparse.Namespace):
    """The command's :class:`~qtoolkit.studies.batch.distributed.Runner` (``--scheduler``, ``--no-progress``)."""
    from qtoolkit.studies.batch.distributed import Runner

    return Runner(scheduler=args.scheduler, progress=not args.no_progress)


def budget(args: argparse.Namespace):
    """The :class:`~qtoolkit.studies.batch.study.Budget` of ``--max-work`` and ``--max-memory``."""
    from qtoolkit.studies.batch.study import Budget

    return Budget(state_steps=args.max_work, memory_bytes=args.max_memory * 2**30)


def check_out(args: argparse.Namespace, *, stem: str, figure_names) -> None:
    """Before any computation: ``--out`` (if given) can take ``<stem>.npz`` and every figure (one line if not)."""
    from qtoolkit.studies.batch.study import check_output_set

    if args.out:
        check_output_set(args.out, stem=stem, figure_names=figure_names, figure_format=args.figure_format)


def print_json(data) -> None:
    """One JSON object on stdout, non-finite numbers as null."""
    import json

    from qtoolkit.core.jsonable import json_ready

    print(json.dumps(json_ready(data), indent=2, allow_nan=False, ensure_ascii=False))


def finish(args: argparse.Namespace, *, stem: str, outputs: Callable[[], tuple[dict, dict]], record: dict,
           text: Callable[[], str]) -> int:
    """Write ``--out`` files, then print either ``record`` as JSON (with the files written) or ``text()``.

    ``outputs()`` gives the (arrays, figures) to write; it is called only with ``--out``.
    """
    from qtoolkit.studies.batch.study import memory_guard, write_outputs

    written = []
    if args.out:
        with memory_guard():
            arrays, figures = outputs()
            written = write_outputs(args.out, arrays=arrays, figures=figures, stem=stem,
                                    figure_format=args.figure_format)
    if args.json:
        print_json({**record, "written": [str(path) for path in written]})
        return 0
    print(text())
    for path in written:
        print(f"wrote {path}")
    return 0

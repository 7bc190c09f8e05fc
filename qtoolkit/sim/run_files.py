"""Writing a closed-loop run to a file: ``.npz`` or ``.csv``, atomically, with its metadata."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import atomic_output_path
from qtoolkit.core.jsonable import json_ready
from qtoolkit.sim.simulation import ClosedLoopRun

__all__ = ["CSV_HEADER", "RUN_FILE_SUFFIXES", "check_run_file", "write_run"]

RUN_FILE_SUFFIXES = (".npz", ".csv")
#: The CSV's column header: paper convention, angles unwrapped.
CSV_HEADER = "t [s],x1 [rad],x2 [rad],x3 [rad/s],x4 [rad/s],u [N·m]"


def check_run_file(path: str | Path) -> Path:
    """Validate an output path for :func:`write_run` before anything is computed."""
    path = Path(path)
    if path.suffix.lower() not in RUN_FILE_SUFFIXES:
        raise InputError(f"output file must end in {' or '.join(RUN_FILE_SUFFIXES)}, got {path}")
    if not path.parent.exists():
        raise InputError(f"folder for the output file does not exist: {path.parent}")
    if not path.parent.is_dir():
        raise InputError(f"folder for the output file is not a directory: {path.parent}")
    return path


def write_run(run: ClosedLoopRun, path: str | Path, *, metadata: dict | None = None) -> Path:
    """Write the trajectory atomically: ``.npz`` (t, x, u and a JSON ``metadata``) or ``.csv``.

    The CSV has the header :data:`CSV_HEADER` preceded by ``#`` comment lines with the
    metadata, each value in JSON (:func:`qtoolkit.core.jsonable.json_ready`; other objects as
    their text).
    """
    path = check_run_file(path)
    info = json_ready({
        "convention": "paper x (x1 from the upward vertical), angles not wrapped",
        "controller": run.controller, "plant": run.plant, "integrator": run.integrator,
        "torque_limit": run.torque_limit, "status": run.status, "message": run.message, **(metadata or {}),
    }, other=str)
    with atomic_output_path(path) as temporary:
        if path.suffix.lower() == ".npz":
            np.savez(temporary, t=run.t, x=run.x, u=run.u, metadata=json.dumps(info, allow_nan=False))
        else:
            with open(temporary, "w", encoding="utf-8") as handle:
                for key, value in info.items():
                    handle.write(f"# {key}: {json.dumps(value, allow_nan=False)}\n")
                handle.write(CSV_HEADER + "\n")
                np.savetxt(handle, np.column_stack([run.t, run.x, run.u]), delimiter=",", fmt="%.17g")
    return path

"""Every robot and plant that qtoolkit knows by name, and the plants a simulation runs.

Three kinds of name live here and nowhere else:

* **robots** (:data:`ROBOTS`, ``qtoolkit crosscheck --robot NAME``): planar two-link acrobot URDFs,
  the bundled Table I one (alias ``table1``), Drake's ``Acrobot.urdf`` and example-robot-data's
  double pendulums;
* **plants** (:data:`PLANT_NAMES`, ``qtoolkit simulate --plant NAME``): ``pydrake.examples.AcrobotPlant``
  with Table I or Drake's default parameters, described by a :class:`PlantSpec`, which
  :func:`plant_from_urdf` also builds for a ``MultibodyPlant`` parsed from a URDF;
* **bundled system URDFs** (:data:`BUNDLED_URDF_FILES`, ``qtoolkit involutivity --system NAME``):
  the files in the repository's ``urdf/`` folder, written by :mod:`qtoolkit.robots.urdf_gen`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Literal

from qtoolkit.core.conventions import BUNDLED_URDF_MAP, DRAKE_THETA_MAP, JointAngleMap
from qtoolkit.core.errors import InputError
from qtoolkit.core.params import AcrobotParams
from qtoolkit.robots.drake_adapter import (
    check_multibody_matches_model, drake_acrobot_urdf_path, load_multibody_acrobot,
)
from qtoolkit.robots.pinocchio_acrobot import PinocchioAcrobot

__all__ = [
    "BUNDLED_URDF_FILES", "PLANT_NAMES", "ROBOTS", "NON_ACROBOT_ROBOTS", "ROBOT_ALIASES", "URDF_DIRECTORY", "PlantKind",
    "PlantSpec", "RobotEntry", "bundled_system_of", "bundled_urdf_path", "canonical_robot_name",
    "example_robot_data_urdf_path", "named_plant", "plant_from_params", "plant_from_urdf", "robot_names",
    "robot_urdf_path"
]

# -- bundled system URDFs ----------------------------------------------------------------------------

#: The bundled URDF folder. ``bundled_urdf`` in this package is a symbolic link to the
#: repository's top-level ``urdf/`` (the one source, written by :mod:`qtoolkit.robots.urdf_gen`),
#: so a wheel carries the files themselves; resolved, it is ``urdf/`` in a clone.
URDF_DIRECTORY = (Path(__file__).parent / "bundled_urdf").resolve()

#: Bundled URDF file of each named system (:data:`qtoolkit.model.systems.SYSTEM_NAMES`).
BUNDLED_URDF_FILES = {
    "acrobot": "acrobot_table1.urdf", "pendubot": "pendubot_table1.urdf", "cartpole": "cartpole.urdf",
}


def bundled_urdf_path(name: str) -> Path:
    """Path of a named system's bundled URDF; :class:`InputError` for an unknown name or a missing file."""
    if name not in BUNDLED_URDF_FILES:
        raise InputError(f"unknown system {name!r} (choose from {', '.join(BUNDLED_URDF_FILES)})")
    path = URDF_DIRECTORY / BUNDLED_URDF_FILES[name]
    if not path.is_file():
        raise InputError(f"the bundled URDF {path} is missing; regenerate it with `python -m qtoolkit.robots.urdf_gen`")
    return path


def bundled_system_of(path: str | Path) -> str | None:
    """The system whose bundled URDF ``path`` is, or None."""
    resolved = Path(path).resolve()
    for name, filename in BUNDLED_URDF_FILES.items():
        if resolved == (URDF_DIRECTORY / filename).resolve():
            return name
    return None


# -- robots -----------------------------------------------------------------------------------------

_EXAMPLE_ROBOT_DATA_URDF_DIR = "cmeel.prefix/share/example-robot-data/robots/double_pendulum_description/urdf"


def example_robot_data_urdf_path(filename: str) -> Path:
    """A double-pendulum URDF of the installed ``example-robot-data`` distribution."""
    try:
        distribution = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise InputError("example-robot-data is not installed (pip install example-robot-data)") from None
    path = Path(distribution.locate_file(f"{_EXAMPLE_ROBOT_DATA_URDF_DIR}/{filename}"))
    if not path.is_file():
        raise InputError(f"example-robot-data has no {filename} (looked for {path})")
    return path


@dataclass(frozen=True)
class RobotEntry:
    """A robot that ``--robot NAME`` can name: a description and where its URDF is found."""

    description: str
    locate: Callable[[], Path]


def _example_robot_data_entry(filename: str) -> RobotEntry:
    return RobotEntry(f"example-robot-data {filename}", lambda: example_robot_data_urdf_path(filename))


#: The robots known by name, in the order the CLI lists them. ``table1`` is an alias of ``bundled``.
ROBOTS: dict[str, RobotEntry] = {
    "bundled": RobotEntry("the paper's Table I acrobot, urdf/acrobot_table1.urdf", lambda: bundled_urdf_path("acrobot")),
    "drake_acrobot": RobotEntry("Drake's examples/acrobot/Acrobot.urdf (inside the drake wheel)", drake_acrobot_urdf_path),
    **{name: _example_robot_data_entry(f"{name}.urdf")
       for name in ("double_pendulum", "double_pendulum_continuous", "double_pendulum_simple")},
}
ROBOT_ALIASES = {"table1": "bundled"}
#: Robots that are not acrobots: ``qtoolkit check`` takes them (``any_robot=True``), the paper's
#: commands do not.
NON_ACROBOT_ROBOTS: dict[str, RobotEntry] = {
    "pendubot": RobotEntry("the pendubot with Table I links, urdf/pendubot_table1.urdf", lambda: bundled_urdf_path("pendubot")),
    "cartpole": RobotEntry("the cart-pole, urdf/cartpole.urdf", lambda: bundled_urdf_path("cartpole")),
}


def robot_names(*, any_robot: bool = False) -> tuple[str, ...]:
    """Names accepted by :func:`robot_urdf_path` (aliases included; the non-acrobots with ``any_robot``)."""
    return (*ROBOTS, *ROBOT_ALIASES, *(NON_ACROBOT_ROBOTS if any_robot else ()))


def canonical_robot_name(name: str, *, any_robot: bool = False) -> str:
    """Resolve an alias; :class:`InputError` naming the known robots for an unknown name.

    Without ``any_robot`` only the acrobots of :data:`ROBOTS` are accepted (the paper's
    commands); ``qtoolkit check`` also takes :data:`NON_ACROBOT_ROBOTS`.
    """
    name = ROBOT_ALIASES.get(name, name)
    if name in NON_ACROBOT_ROBOTS and not any_robot:
        raise InputError(f"robot {name!r} is not an acrobot; check a {name} derivation with `qtoolkit check FILE`")
    if name not in ROBOTS and name not in NON_ACROBOT_ROBOTS:
        raise InputError(f"unknown robot {name!r}; known robots: {', '.join(robot_names(any_robot=any_robot))}")
    return name


def robot_urdf_path(name: str, *, any_robot: bool = False) -> Path:
    """The URDF of a named robot (see :data:`ROBOTS`, and :data:`NON_ACROBOT_ROBOTS` with ``any_robot``)."""
    name = canonical_robot_name(name, any_robot=any_robot)
    return (ROBOTS.get(name) or NON_ACROBOT_ROBOTS[name]).locate()


# -- plants ---------------------------------------------------------------------------------------

PlantKind = Literal["acrobot_plant", "multibody"]
#: Names accepted by :func:`named_plant`.
PLANT_NAMES = ("table1", "drake", "drake_undamped")


@dataclass(frozen=True)
class PlantSpec:
    """Which plant a diagram simulates. Build with :func:`plant_from_params`,
    :func:`plant_from_urdf` or :func:`named_plant`.

    Attributes
    ----------
    name : str
        e.g. ``"table1"``, ``"drake"``, ``"drake_undamped"``, ``"urdf:<path>"``.
    kind : {"acrobot_plant", "multibody"}
        ``pydrake.examples.AcrobotPlant`` or a continuous ``MultibodyPlant`` parsed from a URDF.
    params : AcrobotParams
        acrobot_plant: the parameters set in the AcrobotPlant context. multibody: the
        parameters identified from the URDF (:attr:`PinocchioAcrobot.params`), used by the
        independent integration and as the default design model.
    urdf_path : Path or None
        multibody: the URDF parsed into the plant.
    joint_map : JointAngleMap
        the plant's joint angles ↔ the paper's x (:data:`DRAKE_THETA_MAP` for AcrobotPlant).
    """

    name: str
    kind: PlantKind
    params: AcrobotParams
    urdf_path: Path | None
    joint_map: JointAngleMap


def plant_from_params(params: AcrobotParams, *, name: str) -> PlantSpec:
    """``pydrake.examples.AcrobotPlant`` with its numeric parameters set from ``params``."""
    if not isinstance(params, AcrobotParams):
        raise InputError(f"plant parameters must be AcrobotParams, got {type(params).__name__}")
    return PlantSpec(name=name, kind="acrobot_plant", params=params, urdf_path=None, joint_map=DRAKE_THETA_MAP)


def plant_from_urdf(path: str | Path, *, joint_map: JointAngleMap | None = None, name: str | None = None) -> PlantSpec:
    """A continuous ``MultibodyPlant`` parsed from a planar two-link acrobot URDF.

    The parameters are those :class:`qtoolkit.robots.pinocchio_acrobot.PinocchioAcrobot`
    identifies, and the MultibodyPlant is checked to have the paper's dynamics with them
    (:func:`qtoolkit.robots.drake_adapter.check_multibody_matches_model`).

    Parameters
    ----------
    path : str or Path
        The URDF: two one-degree-of-freedom joints, shoulder (the one nearer the world) and
        elbow; exactly one actuator, on the elbow.
    joint_map : JointAngleMap, optional
        The URDF's joint angles ↔ the paper's x. When omitted: :data:`DRAKE_THETA_MAP` for
        Drake's ``Acrobot.urdf``, :data:`BUNDLED_URDF_MAP` for ``urdf/acrobot_table1.urdf``,
        else the map identified from the geometry.
    name : str, optional
        Default ``"urdf:<path>"``.

    Raises
    ------
    InputError
        When the URDF is not a planar two-link acrobot with an actuated elbow, or its plant is
        not of the paper's form under ``joint_map``.
    """
    from qtoolkit.robots.urdf_io import check_urdf_path

    path = check_urdf_path(path)  # says what a non-file is (a directory, a FIFO, a looping link)
    robot = PinocchioAcrobot.from_urdf(path)
    if joint_map is None and path.resolve() == drake_acrobot_urdf_path().resolve():
        joint_map = DRAKE_THETA_MAP
    elif joint_map is None:
        joint_map = BUNDLED_URDF_MAP if bundled_system_of(path) == "acrobot" else robot.angle_map
    multibody = load_multibody_acrobot(path)
    multibody.require_elbow_actuator()
    check_multibody_matches_model(multibody, robot.params, joint_map)
    return PlantSpec(
        name=name or f"urdf:{path}", kind="multibody", params=robot.params, urdf_path=path, joint_map=joint_map
    )


def named_plant(name: str) -> PlantSpec:
    """``"table1"`` (Table I, undamped), ``"drake"`` (Drake's defaults, damping 0.1 N·m·s/rad)
    or ``"drake_undamped"`` (Drake's defaults without damping), each an AcrobotPlant."""
    parameters = {"table1": AcrobotParams.table1, "drake": AcrobotParams.drake_default,
                  "drake_undamped": lambda: AcrobotParams.drake_default().replace(b1=0.0, b2=0.0)}
    if name in parameters:
        return plant_from_params(parameters[name](), name=name)
    raise InputError(f"unknown plant {name!r}; expected one of {', '.join(PLANT_NAMES)} (or a URDF)")

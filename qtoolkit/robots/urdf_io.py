"""Reading URDF files safely, the checks every URDF goes through, and in-memory repairs.

A URDF never needs a document type declaration, so any ``<!DOCTYPE``/``<!ENTITY`` is refused
before a parser could expand it (the "billion laughs" entity bomb). Every URDF that a loader
builds a model from is read here (:func:`read_urdf`, :func:`parse_urdf_text`) and validated
here, the same way for every engine and command (:func:`validate_urdf`: inertias and joint
dynamics); which joints it actuates is read here too
(:func:`transmission_joint_names`). Files on disk are never modified: repairs such as
:func:`with_world_link` return new text.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qtoolkit.core.errors import InputError
from qtoolkit.core.files import check_regular_file, read_regular_file

__all__ = [
    "INERTIA_TRIANGLE_SLACK", "MAX_URDF_BYTES", "ONE_DOF_JOINT_KINDS", "ChainJoint", "UrdfDocument", "check_inertials",
    "check_joint_dynamics", "check_urdf_path", "parse_urdf_text", "read_urdf", "serial_joints", "transmission_joint_names",
    "validate_urdf", "with_world_link"
]

#: Larger files are refused unread (the largest URDF this project loads is a few kB).
MAX_URDF_BYTES = 16 * 1024 * 1024
#: Slack of the inertia checks, relative to the largest principal moment: the rounding of
#: ``eigvalsh`` on a tensor written with ~16 digits, so that a thin rod whose moments satisfy
#: the triangle inequality with equality is not refused.
INERTIA_TRIANGLE_SLACK = 1e-12


class _DeclarationRefused(Exception):
    pass


def _refuse_declarations(text: str) -> None:
    """Parse with expat, refusing DTDs and entity declarations; raise on malformed XML."""
    parser = xml.parsers.expat.ParserCreate()

    def refuse(*_args: object) -> None:
        raise _DeclarationRefused

    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.Parse(text, True)


@dataclass(frozen=True)
class UrdfDocument:
    """A URDF read from disk: its path, its text and its parsed tree (``<robot>`` root)."""

    path: Path
    text: str
    root: ElementTree.Element


def read_urdf(path: str | Path) -> UrdfDocument:
    """Read and parse a URDF, raising :class:`InputError` with one line on any problem.

    The path's type is checked before the file is opened, and it is opened without blocking and
    checked again on the open file (:func:`qtoolkit.core.files.read_regular_file`), so that a FIFO
    (or a file swapped for one in between) is refused instead of waiting forever for a writer.
    """
    path = Path(path)
    data = read_regular_file(path, what="URDF", max_bytes=MAX_URDF_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"URDF file is not UTF-8 text: {path}") from None
    return parse_urdf_text(text, path=path)


def check_urdf_path(path: str | Path) -> Path:
    """``path`` if it names a regular file (through any symbolic links), else a one-line InputError
    that says what it is instead (:func:`qtoolkit.core.files.check_regular_file`). Nothing is opened."""
    return check_regular_file(path, what="URDF")


def parse_urdf_text(text: str, *, path: Path | str = "<string>") -> UrdfDocument:
    """Parse URDF text (see :func:`read_urdf`)."""
    path = Path(path)
    try:
        _refuse_declarations(text)
    except _DeclarationRefused:
        raise InputError(
            f"URDF contains a DOCTYPE or ENTITY declaration (refused, possible entity expansion bomb): {path}"
        ) from None
    except xml.parsers.expat.ExpatError as error:
        raise InputError(f"malformed XML in {path}: {error}") from None
    root = ElementTree.fromstring(text)
    if root.tag != "robot":
        raise InputError(f"not a URDF (root element is <{root.tag}>, expected <robot>): {path}")
    return UrdfDocument(path=path, text=text, root=root)


def with_world_link(document: UrdfDocument) -> str:
    """URDF text in which every link that a joint names exists.

    Drake's URDFs weld their base to an implicit link called ``world``, which Drake's parser
    provides and urdfdom (hence Pinocchio) rejects as undefined. This adds an empty
    ``<link name="world"/>`` in memory when — and only when — a joint refers to it.
    """
    defined = {link.get("name") for link in document.root.findall("link")}
    referenced = {
        element.get("link")
        for joint in document.root.findall("joint")
        for element in (joint.find("parent"), joint.find("child"))
        if element is not None
    }
    if "world" not in referenced or "world" in defined:
        return document.text
    root = ElementTree.fromstring(document.text)
    root.insert(0, ElementTree.Element("link", {"name": "world"}))
    return ElementTree.tostring(root, encoding="unicode")


def transmission_joint_names(document: UrdfDocument) -> list[str]:
    """Names of the joints that the URDF's ``<transmission>`` elements actuate, in file order.

    Drake's format: each ``<transmission>`` (a child of ``<robot>``) names its joint in a
    ``<joint name=...>`` child. A joint named twice is listed once.
    """
    names: list[str] = []
    for transmission in document.root.findall("transmission"):
        for joint in transmission.findall("joint"):
            name = joint.get("name")
            if name and name not in names:
                names.append(name)
    return names


def _float_attribute(element, attribute: str, where: str, default: float) -> float:
    text = element.get(attribute) if element is not None else None
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {attribute}={text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {attribute}={text!r} is not finite")
    return value


def check_inertials(document: UrdfDocument) -> None:
    """Every ``<inertial>``: mass ≥ 0, inertia tensor physically valid (as Drake demands).

    Physically valid: principal moments ≥ 0 that satisfy the triangle inequality
    (each at most the sum of the other two), up to :data:`INERTIA_TRIANGLE_SLACK`.
    """
    for link in document.root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{document.path}: link {link.get('name')!r}"
        mass = _float_attribute(inertial.find("mass"), "value", f"{where} <mass>", default=0.0)
        if mass < 0:
            raise InputError(f"{where} has a negative mass ({mass} kg)")
        inertia = inertial.find("inertia")
        names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        values = {name: _float_attribute(inertia, name, f"{where} <inertia>", default=0.0) for name in names}
        for name in ("ixx", "iyy", "izz"):
            if values[name] < 0:
                raise InputError(f"{where} has a negative moment of inertia {name} = {values[name]} kg·m²")
        principal = np.linalg.eigvalsh(np.array([
            [values["ixx"], values["ixy"], values["ixz"]],
            [values["ixy"], values["iyy"], values["iyz"]],
            [values["ixz"], values["iyz"], values["izz"]],
        ]))
        slack = INERTIA_TRIANGLE_SLACK * max(float(np.max(np.abs(principal))), np.finfo(float).tiny)
        if principal[0] < -slack or principal[2] > principal[0] + principal[1] + slack:
            raise InputError(
                f"{where} has a physically invalid inertia (principal moments "
                f"{', '.join(f'{p:.6g}' for p in principal)} kg·m² must be ≥ 0 and satisfy the "
                "triangle inequality)"
            )


def check_joint_dynamics(document: UrdfDocument) -> None:
    """Every ``<dynamics>``: ``damping`` and ``friction`` finite and ≥ 0 (negative damping
    injects energy: it is not a robot, and Drake refuses it too)."""
    for joint in document.root.findall("joint"):
        dynamics = joint.find("dynamics")
        if dynamics is None:
            continue
        where = f"{document.path}: joint {joint.get('name')!r} <dynamics>"
        for attribute in ("damping", "friction"):
            value = _float_attribute(dynamics, attribute, where, default=0.0)
            if value < 0:
                raise InputError(f"{where} has a negative {attribute} ({value:g})")


def validate_urdf(document: UrdfDocument) -> None:
    """The checks every URDF passes before any engine builds a model from it: inertias
    (:func:`check_inertials`) and joint dynamics (:func:`check_joint_dynamics`)."""
    check_inertials(document)
    check_joint_dynamics(document)


#: URDF joint types with one degree of freedom, and what kind of coordinate each has.
ONE_DOF_JOINT_KINDS = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic"}


@dataclass(frozen=True)
class ChainJoint:
    """One joint of a serial chain: its URDF name, ``revolute`` (angle, rad) or ``prismatic``
    (displacement, m), and the links it connects."""

    name: str
    kind: str
    parent: str
    child: str


def _link_of(joint: ElementTree.Element, end: str, where: str) -> str:
    element = joint.find(end)
    if element is None or element.get("link") is None:
        raise InputError(f"{where}: joint {joint.get('name')!r} has no <{end} link=...>")
    return element.get("link")


def serial_joints(document: UrdfDocument) -> tuple[ChainJoint, ...]:
    """The URDF's one-degree-of-freedom joints in order from the base; InputError unless a serial chain.

    Every engine adapter that evaluates a chain joint by joint (:mod:`qtoolkit.robots.joint_space`,
    :mod:`qtoolkit.robots.mujoco_adapter`) takes its joint order from here.

    Fixed joints may hang links anywhere; the 1-DoF joints must all lie on one path from the root
    link (a link that no joint has as child; an implicit ``world`` link counts).
    """
    where = str(document.path)
    parent_joint_of_link: dict[str, ElementTree.Element] = {}
    links = {link.get("name") for link in document.root.findall("link")}
    movable: list[ElementTree.Element] = []
    for joint in document.root.findall("joint"):
        name, joint_type = joint.get("name"), joint.get("type")
        if joint_type not in (*ONE_DOF_JOINT_KINDS, "fixed"):
            raise InputError(
                f"{where}: joint {name!r} is {joint_type!r}; qtoolkit takes only revolute, continuous, "
                "prismatic and fixed joints"
            )
        if joint.find("mimic") is not None:
            raise InputError(f"{where}: joint {name!r} mimics another joint; qtoolkit takes independent joints")
        child = _link_of(joint, "child", where)
        links.add(_link_of(joint, "parent", where))
        if child in parent_joint_of_link:
            raise InputError(f"{where}: link {child!r} is the child of two joints")
        parent_joint_of_link[child] = joint
        if joint_type != "fixed":
            movable.append(joint)
    roots = sorted(link for link in links if link not in parent_joint_of_link)
    if len(roots) != 1:
        raise InputError(f"{where}: {len(roots)} root links ({', '.join(map(repr, roots))}); a serial chain has one")
    if not movable:
        raise InputError(f"{where}: no revolute, continuous or prismatic joint")

    def movable_ancestors(joint: ElementTree.Element) -> set[str]:
        ancestors: set[str] = set()
        link = joint.find("parent").get("link")
        for _ in range(len(parent_joint_of_link) + 1):
            above = parent_joint_of_link.get(link)
            if above is None:
                return ancestors
            if above.get("type") != "fixed":
                ancestors.add(above.get("name"))
            link = above.find("parent").get("link")
        raise InputError(f"{where}: the joints form a loop through link {link!r}")

    ancestors = {joint.get("name"): movable_ancestors(joint) for joint in movable}
    ordered = sorted(movable, key=lambda joint: len(ancestors[joint.get("name")]))
    for depth, joint in enumerate(ordered):
        if ancestors[joint.get("name")] != {above.get("name") for above in ordered[:depth]}:
            raise InputError(
                f"{where}: joint {joint.get('name')!r} is on another branch than joint "
                f"{ordered[depth - 1].get('name')!r}; qtoolkit takes a serial chain"
            )
    return tuple(
        ChainJoint(joint.get("name"), ONE_DOF_JOINT_KINDS[joint.get("type")], joint.find("parent").get("link"),
                   joint.find("child").get("link"))
        for joint in ordered
    )

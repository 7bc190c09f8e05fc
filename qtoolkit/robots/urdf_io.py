"""Reading URDF files safely, and the small in-memory repairs that loaders need.

A URDF never needs a document type declaration, so any ``<!DOCTYPE``/``<!ENTITY`` is refused
before a parser could expand it (the "billion laughs" entity bomb). Files on disk are never
modified: repairs such as :func:`with_world_link` return new text.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
import xml.parsers.expat
from dataclasses import dataclass
from pathlib import Path

from qtoolkit.core.errors import InputError

#: Larger files are refused unread (the largest URDF this project loads is a few kB).
MAX_URDF_BYTES = 16 * 1024 * 1024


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
    """Read and parse a URDF, raising :class:`InputError` with one line on any problem."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"URDF file not found: {path}")
    if not path.is_file():
        raise InputError(f"URDF path is not a file: {path}")
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise InputError(f"URDF file too large ({size} bytes > {MAX_URDF_BYTES}): {path}")
        data = path.read_bytes()
    except PermissionError:
        raise InputError(f"URDF file is not readable (permission denied): {path}") from None
    except OSError as error:
        raise InputError(f"URDF file could not be read: {path}: {error.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"URDF file is not UTF-8 text: {path}") from None
    return parse_urdf_text(text, path=path)


def parse_urdf_text(text: str, *, path: Path | str = "<string>") -> UrdfDocument:
    """Parse URDF text (see :func:`read_urdf`)."""
    path = Path(path)
    try:
        _refuse_declarations(text)
    except _DeclarationRefused:
        raise InputError(
            f"URDF contains a DOCTYPE or ENTITY declaration (refused, possible entity "
            f"expansion bomb): {path}"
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

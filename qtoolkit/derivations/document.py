r"""The derivation file: a user's hand-derived equations of motion, read and validated.

One TOML file per derivation (the README documents the format with a worked example)::

    [derivation]        title (required), source, notes
    [robot]             exactly one of: urdf = "path relative to this file" | named = "…" | kind = "…"
    [parameters]        name = value [SI], every free symbol that is not a coordinate, rate or input
    [parameter_signs]   optional: name = "positive" (the default) | "nonnegative" | "real"
    [coordinates]       q = [...], v = [...], u = "…", optional joints = [...] (joint i in terms of q)
    [definitions]       name = "expression", in order; each may use the names declared before it
    [model]             any of M (n×n), bias, gravity, accelerations (n), f, g (2n),
                        kinetic_energy, potential_energy (scalars):  M q̈ + bias + gravity = B u

``[controller]`` and ``[[claims]]`` are accepted and kept in :attr:`Derivation.raw` for later
stages. Expressions are parsed by :func:`qtoolkit.derivations.expressions.parse_expression`: text
is data, never code. Every problem is an :class:`~qtoolkit.core.errors.InputError` of one line,
``"<file name>: <key>: <problem>"`` (``pendubot.toml: model.M[1][2]: 'os' is not a declared
name``), so that the command line can print it and exit with code 2.

Symbols: coordinates, rates, the input and definitions are ``real``; parameters are
``positive`` unless ``[parameter_signs]`` says otherwise (a kind's damping b1, b2 is
``nonnegative`` by default). Definitions stay symbols in every expression;
:meth:`Derivation.expanded` substitutes them.
"""

from __future__ import annotations

import keyword
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import sympy as sp

from qtoolkit.core.errors import InputError
from qtoolkit.core.numerics import decimal_rational
from qtoolkit.derivations.expressions import RESERVED_NAMES, ParsedExpression, parse_expression
from qtoolkit.derivations.kinds import KIND_NAMES, KINDS, missing_parameters

__all__ = [
    "BUNDLED_DERIVATIONS", "BUNDLED_DIRECTORY", "GROUPS", "MAX_FILE_BYTES", "PARAMETER_SIGNS",
    "Derivation", "Entry", "RobotSource", "bundled_derivation_path", "derivation_from_text",
    "describe_length", "load_bundled_derivation", "load_derivation", "toml_type_name"
]

#: Largest derivation file read [bytes]: a two-link derivation is a few kB; the bound keeps a
#: wrong file (a log, a binary) from being read whole.
MAX_FILE_BYTES = 1 << 20

#: The [model] groups, in the order :attr:`Derivation.groups` keeps them, with their shape:
#: "matrix" n×n, "vector" n, "state" 2n (ẋ = f + g u with x = (q, v)), "scalar".
GROUPS: dict[str, str] = {
    "M": "matrix", "bias": "vector", "gravity": "vector", "accelerations": "vector",
    "f": "state", "g": "state", "kinetic_energy": "scalar", "potential_energy": "scalar",
}

#: [parameter_signs] values → the sympy assumption each gives the parameter's symbol.
PARAMETER_SIGNS: dict[str, str] = {"positive": "positive", "nonnegative": "nonnegative", "real": "real"}

#: The tables a file may have, and the keys each of the fixed ones may hold.
_TABLE_KEYS: dict[str, tuple[str, ...] | None] = {
    "derivation": ("title", "source", "notes"), "robot": ("urdf", "named", "kind"),
    "parameters": None, "parameter_signs": None, "coordinates": ("q", "v", "u", "joints"),
    "definitions": None, "model": tuple(GROUPS),
}
#: Tables a later issue reads; accepted as they are and left in :attr:`Derivation.raw`.
_LATER_TABLES = ("controller", "claims")

#: A declared name: an ASCII identifier (Python would also take letters it normalises).
_IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_]*"

#: The bundled derivations: name → file in :data:`BUNDLED_DIRECTORY` (package data).
BUNDLED_DERIVATIONS: dict[str, str] = {
    "quotient_paper_section2": "quotient_paper_section2.toml",
    "pendubot_textbook": "pendubot_textbook.toml",
    "cartpole_textbook": "cartpole_textbook.toml",
}
BUNDLED_DIRECTORY = Path(__file__).resolve().parent / "bundled"


@dataclass(frozen=True)
class RobotSource:
    """Where the robot comes from: ``[robot]``'s one key.

    ``kind`` is ``"urdf"`` (``value`` as written, ``path`` the resolved absolute file, which
    exists), ``"named"`` (a robot qtoolkit knows; resolved by :mod:`qtoolkit.robots`) or
    ``"kind"`` (generated from [parameters]; see :mod:`qtoolkit.derivations.kinds`).
    """

    kind: Literal["urdf", "named", "kind"]
    value: str
    path: Path | None = None


@dataclass(frozen=True)
class Entry:
    """One entry of a [model] group: ``M[1][2]`` is group "M", index (0, 1) (0-based)."""

    group: str
    index: tuple[int, ...]
    name: str
    expression: ParsedExpression


@dataclass(frozen=True)
class Derivation:
    """A validated derivation file.

    Attributes
    ----------
    path : Path or None
        The file (None for text given directly).
    label : str
        How messages name the file (its name).
    title, source, notes : str
        From [derivation].
    robot : RobotSource
    parameters : dict of str to float
        [parameters] in file order [SI].
    parameter_symbols : dict of str to sympy.Symbol
    parameter_signs : dict of str to str
        Every parameter's sign ("positive", "nonnegative" or "real").
    q, v : tuple of sympy.Symbol
        Coordinates and rates, in the model's row order.
    u : sympy.Symbol
        The input.
    joints : tuple of ParsedExpression or None
        Each robot joint coordinate as an affine expression of q, when given.
    definitions : dict of str to ParsedExpression
        In file order; each one's symbol is ``definition_symbols[name]``.
    definition_symbols : dict of str to sympy.Symbol
    groups : dict of str to tuple of Entry
        The [model] groups given, in the order of :data:`GROUPS`.
    raw : dict
        The parsed TOML, for tables later stages read ([controller], [[claims]]).
    """

    path: Path | None
    label: str
    title: str
    source: str
    notes: str
    robot: RobotSource
    parameters: dict[str, float]
    parameter_symbols: dict[str, sp.Symbol]
    parameter_signs: dict[str, str]
    q: tuple[sp.Symbol, ...]
    v: tuple[sp.Symbol, ...]
    u: sp.Symbol
    joints: tuple[ParsedExpression, ...] | None
    definitions: dict[str, ParsedExpression]
    definition_symbols: dict[str, sp.Symbol]
    groups: dict[str, tuple[Entry, ...]]
    raw: dict[str, Any] = field(repr=False, compare=False)
    #: Each definition with the earlier ones substituted: over parameters, q, v, u only.
    expanded_definitions: dict[str, sp.Expr] = field(init=False, repr=False, compare=False)
    #: Each definition's transitive dependencies on other definitions, in file order.
    definition_dependencies: dict[str, tuple[str, ...]] = field(init=False, repr=False, compare=False)
    _substitution: dict[sp.Symbol, sp.Expr] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        expanded: dict[str, sp.Expr] = {}
        substitution: dict[sp.Symbol, sp.Expr] = {}
        dependencies: dict[str, tuple[str, ...]] = {}
        order = list(self.definitions)
        for name, parsed in self.definitions.items():
            expanded[name] = parsed.expr.xreplace(substitution)
            substitution[self.definition_symbols[name]] = expanded[name]
            # What the expression depends on (a name sympy cancelled, as in c2 - c2, is not used);
            # the earlier definitions' own lists are already transitive.
            used = {other for other in dependencies if self.definition_symbols[other] in parsed.expr.free_symbols}
            for other in list(used):
                used.update(dependencies[other])
            dependencies[name] = tuple(sorted(used, key=order.index))
        object.__setattr__(self, "expanded_definitions", expanded)
        object.__setattr__(self, "definition_dependencies", dependencies)
        object.__setattr__(self, "_substitution", substitution)

    @property
    def n(self) -> int:
        """Degrees of freedom: the number of coordinates q."""
        return len(self.q)

    @property
    def state(self) -> tuple[sp.Symbol, ...]:
        """x = (q, v), the state of f and g."""
        return (*self.q, *self.v)

    @property
    def entries(self) -> tuple[Entry, ...]:
        """Every entry of every given group, in group order."""
        return tuple(entry for entries in self.groups.values() for entry in entries)

    def where(self, key: str) -> str:
        """``"<file name>: <key>"``, the prefix of a message about ``key``."""
        return f"{self.label}: {key}"

    def symbol(self, name: str) -> sp.Symbol:
        """The symbol of a declared name (parameter, coordinate, rate, input or definition)."""
        names = {**self.parameter_symbols, **{str(s): s for s in (*self.q, *self.v, self.u)}, **self.definition_symbols}
        if name not in names:
            raise InputError(f"{self.label}: {name!r} is not a declared name")
        return names[name]

    def expanded(self, expr: sp.Basic) -> sp.Basic:
        """``expr`` with every definition substituted, recursively: over parameters, q, v and u only."""
        return expr.xreplace(self._substitution)

    def dependencies(self, expr: sp.Basic) -> tuple[str, ...]:
        """The definitions ``expr`` uses, directly or through other definitions, in file order."""
        direct = {name for name, symbol in self.definition_symbols.items() if symbol in expr.free_symbols}
        used = set(direct)
        for name in direct:
            used.update(self.definition_dependencies[name])
        return tuple(name for name in self.definitions if name in used)

    def parameter_rationals(self) -> dict[sp.Symbol, sp.Rational]:
        """Each parameter's symbol → its value as the exact rational of its shortest decimal
        (0.083 → 83/1000), the value the file's text states."""
        return {self.parameter_symbols[name]: decimal_rational(value) for name, value in self.parameters.items()}

    def joint_map(self) -> tuple[sp.Matrix, sp.Matrix] | None:
        """(A, o) with robot joint coordinates = A q + o, from ``joints`` (None when not given)."""
        if self.joints is None:
            return None
        return _affine_map(tuple(parsed.expr for parsed in self.joints), self.q)


def _affine_map(expressions: tuple[sp.Expr, ...], q: tuple[sp.Symbol, ...]) -> tuple[sp.Matrix, sp.Matrix]:
    jacobian = sp.Matrix([[sp.diff(expr, coordinate) for coordinate in q] for expr in expressions])
    offset = sp.Matrix([expr.xreplace({coordinate: 0 for coordinate in q}) for expr in expressions])
    return jacobian, offset


# -- reading ---------------------------------------------------------------------------------------


class _Reader:
    """One pass over one parsed TOML document; every ``fail`` names the file and the key."""

    def __init__(self, raw: dict[str, Any], label: str, directory: Path) -> None:
        self.raw = raw
        self.label = label
        self.directory = directory
        self.declared: dict[str, str] = {}  # name → what declares it, for duplicate messages
        self.symbols: dict[str, sp.Symbol] = {}

    def fail(self, key: str, problem: str) -> InputError:
        return InputError(f"{self.label}: {key}: {problem}")

    def where(self, key: str) -> str:
        return f"{self.label}: {key}"

    # -- structure -------------------------------------------------------------------------

    def table(self, name: str, *, required: bool) -> dict[str, Any]:
        if name not in self.raw:
            if required:
                raise InputError(f"{self.label}: [{name}]: the table is missing")
            return {}
        table = self.raw[name]
        if not isinstance(table, dict):
            raise self.fail(name, f"must be a table [{name}], got {toml_type_name(table)}")
        allowed = _TABLE_KEYS[name]
        if allowed is not None:
            for key in table:
                if key not in allowed:
                    raise self.fail(f"{name}.{key}", f"unknown key (allowed in [{name}]: {', '.join(allowed)})")
        return table

    def check_top_level(self) -> None:
        for key in self.raw:
            if key not in _TABLE_KEYS and key not in _LATER_TABLES:
                known = ", ".join((*_TABLE_KEYS, *_LATER_TABLES))
                raise self.fail(key, f"unknown table or key (a derivation file has {known})")

    def text(self, table: dict[str, Any], table_name: str, key: str, *, required: bool) -> str:
        if key not in table:
            if required:
                raise self.fail(f"{table_name}.{key}", "is required")
            return ""
        value = table[key]
        if not isinstance(value, str):
            raise self.fail(f"{table_name}.{key}", f"must be a string, got {toml_type_name(value)}")
        if required and not value.strip():
            raise self.fail(f"{table_name}.{key}", "must not be empty")
        return value

    # -- names -----------------------------------------------------------------------------

    def declare(self, name: object, key: str, what: str, **assumptions: bool) -> sp.Symbol:
        if not isinstance(name, str):
            raise self.fail(key, f"a name must be a string, got {toml_type_name(name)}")
        if re.fullmatch(_IDENTIFIER, name) is None or keyword.iskeyword(name):
            raise self.fail(key, f"{name[:40]!r} is not a valid name (letters, digits and _, not starting "
                                 "with a digit, not a Python keyword)")
        if name in RESERVED_NAMES:
            raise self.fail(key, f"{name!r} is reserved (a function or a constant of the expressions)")
        if name in self.declared:
            raise self.fail(key, f"{name!r} is already declared as {self.declared[name]}")
        self.declared[name] = what
        self.symbols[name] = sp.Symbol(name, **assumptions)
        return self.symbols[name]

    def parse(self, value: object, key: str) -> ParsedExpression:
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise self.fail(key, f"must be an expression (a string), got {toml_type_name(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        text = value if isinstance(value, str) else repr(value)  # a TOML number: its shortest decimal
        return parse_expression(text, self.symbols, where=self.where(key))

    # -- tables ----------------------------------------------------------------------------

    def robot(self) -> RobotSource:
        table = self.table("robot", required=True)
        given = [key for key in ("urdf", "named", "kind") if key in table]
        if len(given) != 1:
            raise self.fail("robot", "give exactly one of urdf, named, kind"
                                     + (f" (got {', '.join(given)})" if given else ""))
        kind = given[0]
        value = self.text(table, "robot", kind, required=True)
        if kind == "kind" and value not in KINDS:
            raise self.fail("robot.kind", f"{value!r} is not a kind (choose from {', '.join(KIND_NAMES)})")
        if kind != "urdf":
            return RobotSource(kind=kind, value=value)
        path = self.directory / value
        if not os.path.lexists(path):
            raise self.fail("robot.urdf", f"no such file {value!r} (looked for {path.resolve()})")
        # Anything else that is not a regular file (a folder, a FIFO, a looping link) is named as
        # such by the URDF reader (qtoolkit.robots.urdf_io.check_urdf_path) before it opens it.
        path = path.resolve() if path.exists() else path
        return RobotSource(kind="urdf", value=value, path=path)

    def parameters(self, robot: RobotSource) -> tuple[dict[str, float], dict[str, sp.Symbol], dict[str, str]]:
        values_table = self.table("parameters", required=False)
        signs_table = self.table("parameter_signs", required=False)
        for name, sign in signs_table.items():
            if name not in values_table:
                raise self.fail(f"parameter_signs.{name}", f"{name!r} is not a parameter of [parameters]")
            if not isinstance(sign, str) or sign not in PARAMETER_SIGNS:
                raise self.fail(f"parameter_signs.{name}", f"must be one of {', '.join(map(repr, PARAMETER_SIGNS))}, "
                                                           f"got {sign!r}")
        default_nonnegative = KINDS[robot.value].nonnegative if robot.kind == "kind" else ()
        values: dict[str, float] = {}
        symbols: dict[str, sp.Symbol] = {}
        signs: dict[str, str] = {}
        for name, value in values_table.items():
            key = f"parameters.{name}"
            sign = signs_table.get(name, "nonnegative" if name in default_nonnegative else "positive")
            symbols[name] = self.declare(name, key, "a parameter", **{PARAMETER_SIGNS[sign]: True})
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.fail(key, f"must be a number, got {toml_type_name(value)}")
            if not math.isfinite(value):
                raise self.fail(key, f"must be finite, got {value!r}")
            if (sign == "positive" and value <= 0) or (sign == "nonnegative" and value < 0):
                hint = "" if name in signs_table else " (declare it in [parameter_signs] if it may be otherwise)"
                raise self.fail(key, f"must be {sign}, got {value!r}{hint}")
            values[name], signs[name] = float(value), sign
        if robot.kind == "kind" and (missing := missing_parameters(robot.value, values)):
            raise self.fail("parameters", f"robot kind {robot.value!r} needs {', '.join(missing)} "
                                          f"(it generates the robot from them)")
        return values, symbols, signs

    def coordinate_names(self, table: dict[str, Any], key: str) -> list[object]:
        if key not in table:
            raise self.fail(f"coordinates.{key}", "is required")
        names = table[key]
        if not isinstance(names, list) or not names:
            raise self.fail(f"coordinates.{key}", f"must be a non-empty list of names, got {toml_type_name(names)}")
        return names

    def coordinates(self) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...], sp.Symbol, dict[str, Any]]:
        table = self.table("coordinates", required=True)
        q_names = self.coordinate_names(table, "q")
        v_names = self.coordinate_names(table, "v")
        if len(v_names) != len(q_names):
            raise self.fail("coordinates.v", f"has {len(v_names)} rates for {len(q_names)} coordinates q")
        q = tuple(self.declare(name, f"coordinates.q[{i}]", "a coordinate", real=True)
                  for i, name in enumerate(q_names, start=1))
        v = tuple(self.declare(name, f"coordinates.v[{i}]", "a rate", real=True)
                  for i, name in enumerate(v_names, start=1))
        if "u" not in table:
            raise self.fail("coordinates.u", "is required")
        if not isinstance(table["u"], str):
            raise self.fail("coordinates.u", f"must be one name (a string), got {toml_type_name(table['u'])}")
        u = self.declare(table["u"], "coordinates.u", "the input", real=True)
        return q, v, u, table

    def joints(self, table: dict[str, Any], q: tuple[sp.Symbol, ...]) -> tuple[ParsedExpression, ...] | None:
        if "joints" not in table:
            return None
        given = table["joints"]
        if not isinstance(given, list) or len(given) != len(q):
            raise self.fail("coordinates.joints", f"must be a list of {len(q)} expressions of q (one per robot "
                                                  f"joint), got {describe_length(given)}")
        q_names = tuple(map(str, q))
        parsed = []
        for i, value in enumerate(given, start=1):
            key = f"coordinates.joints[{i}]"
            expression = self.parse(value, key)
            others = [name for name in expression.names if name not in q_names]
            if others:
                raise self.fail(key, f"may use only the coordinates q ({', '.join(q_names)}), not {others[0]!r}")
            parsed.append(expression)
        jacobian, offset = _affine_map(tuple(p.expr for p in parsed), q)
        for i, (row, constant) in enumerate(zip(jacobian.tolist(), offset), start=1):
            if any(entry.free_symbols for entry in row) or not all(entry.is_real for entry in (*row, constant)):
                raise self.fail(f"coordinates.joints[{i}]", "must be affine in q (a constant combination of q plus "
                                                            "a constant offset, such as 'q1 - pi')")
        if jacobian.det() == 0:
            raise self.fail("coordinates.joints", f"the map from q to the joints is not invertible "
                                                  f"(its Jacobian {jacobian.tolist()} is singular)")
        return tuple(parsed)

    def definitions(self) -> tuple[dict[str, ParsedExpression], dict[str, sp.Symbol]]:
        table = self.table("definitions", required=False)
        symbols = {name: self.declare(name, f"definitions.{name}", "a definition", real=True) for name in table}
        parsed = {name: self.parse(value, f"definitions.{name}") for name, value in table.items()}
        order = list(table)
        references = {name: [other for other in parsed[name].names if other in parsed] for name in order}
        for position, name in enumerate(order):
            for other in references[name]:
                if order.index(other) < position:
                    continue
                cycle = _cycle_through(name, other, references)
                if cycle is not None:
                    raise self.fail(f"definitions.{name}", "circular definition " + " -> ".join(cycle))
                raise self.fail(f"definitions.{name}", f"uses {other!r}, which is defined later (a forward "
                                                       f"reference: define {other!r} before {name!r})")
        return parsed, symbols

    def model(self, n: int) -> dict[str, tuple[Entry, ...]]:
        table = self.table("model", required=True)
        if not table:
            raise self.fail("model", f"give at least one group ({', '.join(GROUPS)})")
        return {group: self.group(group, table[group], n) for group in GROUPS if group in table}

    def group(self, group: str, value: object, n: int) -> tuple[Entry, ...]:
        shape = GROUPS[group]
        key = f"model.{group}"
        if shape == "scalar":
            if isinstance(value, list):
                raise self.fail(key, "must be one expression (a string), not a list")
            return (Entry(group, (), group, self.parse(value, key)),)
        if shape == "matrix":
            if not (isinstance(value, list) and len(value) == n and all(isinstance(row, list) and len(row) == n
                                                                        for row in value)):
                raise self.fail(key, f"must be a {n}x{n} matrix (a list of {n} rows of {n} expressions), "
                                     f"got {_describe_matrix(value)}")
            return tuple(Entry(group, (i, j), f"M[{i + 1}][{j + 1}]", self.parse(entry, f"{key}[{i + 1}][{j + 1}]"))
                         for i, row in enumerate(value) for j, entry in enumerate(row))
        length = n if shape == "vector" else 2 * n
        if not isinstance(value, list) or len(value) != length:
            why = "x = (q, v) has" if shape == "state" else "there are"
            raise self.fail(key, f"must be a list of {length} expressions ({why} {length} entries), "
                                 f"got {describe_length(value)}")
        return tuple(Entry(group, (i,), f"{group}[{i + 1}]", self.parse(entry, f"{key}[{i + 1}]"))
                     for i, entry in enumerate(value))


def _cycle_through(start: str, first: str, references: Mapping[str, list[str]]) -> list[str] | None:
    """The path start -> first -> … -> start, if ``first`` leads back to ``start``."""
    stack, seen = [(first, [start, first])], {first}
    while stack:
        name, path = stack.pop()
        if name == start:
            return path
        for other in references[name]:
            if other == start:
                return [*path, start]
            if other not in seen:
                seen.add(other)
                stack.append((other, [*path, other]))
    return None


def toml_type_name(value: object) -> str:
    """How a message names the TOML type of ``value`` ("a string", "a table", …)."""
    names = {str: "a string", int: "an integer", float: "a number", bool: "a boolean", list: "a list",
             dict: "a table"}
    return names.get(type(value), type(value).__name__)


def describe_length(value: object) -> str:
    """"a list of 3", or the type of a value that is not a list."""
    return f"a list of {len(value)}" if isinstance(value, list) else toml_type_name(value)


def _describe_matrix(value: object) -> str:
    if not isinstance(value, list):
        return toml_type_name(value)
    lengths = [len(row) if isinstance(row, list) else toml_type_name(row) for row in value]
    return f"{len(value)} row(s) of {', '.join(map(str, lengths))}"


def derivation_from_text(text: str, *, path: str | Path | None = None) -> Derivation:
    """Read a derivation from TOML text; ``path`` names it in messages and anchors a relative URDF.

    Raises
    ------
    qtoolkit.core.errors.InputError
        One line ``"<file name>: <key>: <problem>"`` for a TOML syntax error (with its line), a
        missing or unknown table or key, an invalid or duplicate name, a parameter that is not a
        finite number of its sign, a matrix or vector of the wrong shape, an expression outside
        the whitelist, a forward or circular definition, or a non-affine or singular joint map.
    """
    file = Path(path) if path is not None else None
    label = file.name if file is not None else "<text>"
    if len(text.encode("utf-8", errors="surrogatepass")) > MAX_FILE_BYTES:
        raise InputError(f"{label}: the file is larger than {MAX_FILE_BYTES} bytes")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"{label}: TOML syntax error: {' '.join(str(error).split())}") from None
    except RecursionError:
        raise InputError(f"{label}: TOML syntax error: arrays or tables nested too deeply to read") from None
    reader = _Reader(raw, label, file.resolve().parent if file is not None else Path.cwd())
    reader.check_top_level()
    heading = reader.table("derivation", required=True)
    title = reader.text(heading, "derivation", "title", required=True)
    source = reader.text(heading, "derivation", "source", required=False)
    notes = reader.text(heading, "derivation", "notes", required=False)
    robot = reader.robot()
    parameters, parameter_symbols, signs = reader.parameters(robot)
    q, v, u, coordinates_table = reader.coordinates()
    joints = reader.joints(coordinates_table, q)
    definitions, definition_symbols = reader.definitions()
    groups = reader.model(len(q))
    return Derivation(
        path=file.resolve() if file is not None else None, label=label, title=title, source=source, notes=notes,
        robot=robot, parameters=parameters, parameter_symbols=parameter_symbols, parameter_signs=signs,
        q=q, v=v, u=u, joints=joints, definitions=definitions, definition_symbols=definition_symbols,
        groups=groups, raw=raw,
    )


def load_derivation(path: str | Path) -> Derivation:
    """Read and validate the derivation file ``path`` (see :func:`derivation_from_text`)."""
    from qtoolkit.core.files import check_regular_file

    file = Path(path)
    check_regular_file(file, what="derivation")  # a folder, a FIFO (never opened), a looping link: named
    try:
        descriptor = os.open(file, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(descriptor, "rb") as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise InputError(f"{file}: cannot read the derivation file ({error.strerror or error})") from None
    if len(data) > MAX_FILE_BYTES:
        raise InputError(f"{file.name}: the file is larger than {MAX_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InputError(f"{file.name}: not UTF-8 text (byte {error.start})") from None
    return derivation_from_text(text, path=file)


def bundled_derivation_path(name: str) -> Path:
    """The file of a bundled derivation (:data:`BUNDLED_DERIVATIONS`)."""
    if name not in BUNDLED_DERIVATIONS:
        raise InputError(f"unknown bundled derivation {name!r} (choose from {', '.join(BUNDLED_DERIVATIONS)})")
    return BUNDLED_DIRECTORY / BUNDLED_DERIVATIONS[name]


def load_bundled_derivation(name: str) -> Derivation:
    """A bundled derivation, loaded."""
    return load_derivation(bundled_derivation_path(name))

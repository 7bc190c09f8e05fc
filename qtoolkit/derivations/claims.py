r"""A derivation file's controller and claims: ``[controller]``, ``[controller.gains]`` and ``[[claims]]``, validated.

The loader (:mod:`qtoolkit.derivations.document`) keeps these tables in :attr:`Derivation.raw`;
:func:`controller_of` and :func:`claims_of` read and validate them against the derivation's
declared names and its dimension n (states are x = (q, v), 2n numbers, in the derivation's
own coordinates)::

    [controller]        exactly one of
                          u       = "expression"      over q, v, parameters, definitions and gains
                          builtin = "quotient"        (option angles = "unwrapped" | "wrapped")
                                  | "spong"
                          python  = "module:function" a callable u(q, v, params) -> float
    [controller.gains]  name = number, in order: real symbols for the expression (for quotient:
                        k1 … k4, positive, all four or none for the paper's k = (10, 1, 1, 1);
                        for spong: none; for python: passed on)

    [[claims]]          kind = one of CLAIM_KINDS, optional id, and the kind's fields

Nothing here runs or imports anything the file names: the expression goes through the same
whitelisted parser as the equations (:func:`qtoolkit.derivations.expressions.parse_expression`),
and ``python`` is only checked to *look like* ``module:function`` (dotted identifiers) — it is
trusted code, imported by a later stage only when the user passed the file on the command line.

The claim kinds and their fields are :data:`CLAIM_KINDS` (one schema; :func:`claim_kinds_table`
writes it as a table for the README). Every problem is an
:class:`~qtoolkit.core.errors.InputError` of one line ``"<file name>: <key>: <problem>"`` with
the document module's keys, 1-based like ``model.M[1][2]``: ``claims[2].state[3]``,
``controller.u``, ``controller.gains.k1``.
"""

from __future__ import annotations

import keyword
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import sympy as sp

from qtoolkit.core.errors import InputError
from qtoolkit.derivations.document import Derivation, describe_length, toml_type_name
from qtoolkit.derivations.expressions import RESERVED_NAMES, ParsedExpression, parse_expression
from qtoolkit.derivations.kinds import KINDS

__all__ = [
    "BUILTIN_CONTROLLERS", "CLAIM_KINDS", "CONTROLLER_FORMS", "DEFAULT_EIGENVALUE_TOLERANCE",
    "DEFAULT_REACH_TOLERANCE", "MAX_CLAIMS", "MAX_RUN_DURATION", "MAX_STATEMENT_CHARS", "BuiltinController", "Claim", "ClaimField",
    "ClaimKind", "ControllerForm", "ControllerSpec", "claim_kinds_table", "claims_of", "controller_of"
]

ControllerForm = Literal["expression", "builtin", "python"]
#: The [controller] key of each form, in the order messages list them.
CONTROLLER_FORMS: dict[str, ControllerForm] = {"u": "expression", "builtin": "builtin", "python": "python"}

#: Largest distance between a claimed and a computed closed-loop eigenvalue, matched one to one,
#: when a claim gives no ``tolerance`` [1/s]: claims are typed in decimals (a gain or a pole
#: written to 7 significant digits moves a simple eigenvalue by about 1e-7 of its size), and a
#: design error a reader would notice moves them by far more than 1e-6.
DEFAULT_EIGENVALUE_TOLERANCE = 1e-6
#: Radius of the ball around ``to`` that a ``reaches`` run must be in, when the claim gives no
#: ``tolerance``: Euclidean over the 2n components of x = (q, v), angles modulo 2π [SI units of
#: each component]. The same 0.1 as the paper's runs (qtoolkit.sim.metrics.UPRIGHT_BALL): small
#: against a swing (angles of order π, rates of order 10 rad/s).
DEFAULT_REACH_TOLERANCE = 0.1
#: Longest ``within`` and ``duration`` of a ``reaches`` claim [s]: the paper's runs last 10–30 s;
#: a run of more than 1000 s of simulated time is almost surely a unit slip (ms for s) and would
#: tie the check (and a domain-of-attraction grid of such runs) up for hours.
MAX_RUN_DURATION = 1000.0
#: Most claims a file may carry: every ``reaches`` claim is a simulation (and a grid of them with
#: ``--doa``), so a file from someone else must not be able to ask for unbounded work.
MAX_CLAIMS = 100
#: Longest ``statement`` of a claim [characters]: a sentence or a short quote with where it is.
MAX_STATEMENT_CHARS = 300

#: A declared name (as :mod:`qtoolkit.derivations.document` accepts them) and a claim id.
_IDENTIFIER = r"[A-Za-z_][A-Za-z0-9_]*"
_CLAIM_ID = r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}"
_PYTHON_TARGET = rf"{_IDENTIFIER}(?:\.{_IDENTIFIER})*:{_IDENTIFIER}(?:\.{_IDENTIFIER})*"
_FORM_KEYS = tuple(CONTROLLER_FORMS)


# -- the controller ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class BuiltinController:
    """A controller qtoolkit has, as ``[controller] builtin = "<name>"`` names it.

    ``options``: option → its allowed values, the first the default. ``gains``: the gain names
    it takes (all or none; none means ``default_gains``, filled by the control stage), each
    positive. Both are for two-link arms actuated at the elbow (acrobots).
    """

    name: str
    description: str
    options: dict[str, tuple[str, ...]]
    gains: tuple[str, ...]
    default_gains: str


#: The builtin controllers, by name.
BUILTIN_CONTROLLERS: dict[str, BuiltinController] = {
    "quotient": BuiltinController(
        name="quotient", description="the quotient-method law (qtoolkit.control.quotient), designed on the plant's c1…c5",
        options={"angles": ("unwrapped", "wrapped")}, gains=("k1", "k2", "k3", "k4"),
        default_gains="the paper's k = (10, 1, 1, 1)",
    ),
    "spong": BuiltinController(
        name="spong", description="energy swing-up with LQR balancing (qtoolkit.control.spong), Drake's gains",
        options={}, gains=(), default_gains="Drake's",
    ),
}


@dataclass(frozen=True)
class ControllerSpec:
    """A validated ``[controller]``.

    Attributes
    ----------
    form : {"expression", "builtin", "python"}
    expression : ParsedExpression or None
        ``u = "…"`` (form ``"expression"``), over the derivation's symbols and ``gain_symbols``;
        it may use definitions (not substituted; see :meth:`Derivation.expanded`), never the input.
    builtin : str or None
        A key of :data:`BUILTIN_CONTROLLERS` (form ``"builtin"``).
    options : dict of str to object
        The builtin's options, every one present (defaults filled in); empty for the other forms.
    python : str or None
        ``"module:function"`` as written (form ``"python"``). Not imported here.
    gains : dict of str to float
        ``[controller.gains]`` in file order, finite.
    gain_symbols : dict of str to sympy.Symbol
        A real symbol per gain.
    """

    form: ControllerForm
    expression: ParsedExpression | None
    builtin: str | None
    options: dict[str, object]
    python: str | None
    gains: dict[str, float]
    gain_symbols: dict[str, sp.Symbol]

    @property
    def gain_values(self) -> dict[sp.Symbol, float]:
        """Each gain's symbol → its value, for substituting into :attr:`expression`."""
        return {self.gain_symbols[name]: value for name, value in self.gains.items()}


def controller_of(derivation: Derivation) -> ControllerSpec | None:
    """The derivation's ``[controller]``, validated; None when the file has none.

    Raises
    ------
    qtoolkit.core.errors.InputError
        One line for: not a table, an unknown key, none or two of ``u``/``builtin``/``python``,
        an expression outside the whitelist or using an undeclared name or the input (directly or
        through a definition), a gain the expression does not use, an unknown builtin or option
        value, a builtin on a robot it is not for, a malformed ``python`` target, and gains that
        are not a table of finite numbers under valid names clashing with no declared name.
    """
    if "controller" not in derivation.raw:
        return None
    return _ControllerReader(derivation).read()


def _declared_names(derivation: Derivation) -> dict[str, str]:
    """Every declared name → what declares it, for clash messages."""
    declared = {name: "a parameter" for name in derivation.parameters}
    declared.update({str(symbol): "a coordinate" for symbol in derivation.q})
    declared.update({str(symbol): "a rate" for symbol in derivation.v})
    declared[str(derivation.u)] = "the input"
    declared.update({name: "a definition" for name in derivation.definitions})
    return declared


class _ControllerReader:
    def __init__(self, derivation: Derivation) -> None:
        self.derivation = derivation
        self.label = derivation.label

    def fail(self, key: str, problem: str) -> InputError:
        return InputError(f"{self.label}: {key}: {problem}")

    def read(self) -> ControllerSpec:
        table = self.derivation.raw["controller"]
        if not isinstance(table, dict):
            raise self.fail("controller", f"must be a table [controller], got {toml_type_name(table)}")
        options = tuple(dict.fromkeys(option for builtin in BUILTIN_CONTROLLERS.values() for option in builtin.options))
        allowed = (*_FORM_KEYS, "gains", *options)
        for key in table:
            if key not in allowed:
                raise self.fail(f"controller.{key}", f"unknown key (allowed in [controller]: {', '.join(allowed)})")
        given = [key for key in _FORM_KEYS if key in table]
        if len(given) != 1:
            got = f" (got {', '.join(given)})" if given else ""
            raise self.fail("controller", f"give exactly one of {', '.join(_FORM_KEYS)}{got}")
        form = CONTROLLER_FORMS[given[0]]
        gains, gain_symbols = self.gains(table.get("gains", {}))
        expression = builtin = python = None
        chosen: dict[str, object] = {}
        if form == "builtin":
            builtin, chosen = self.builtin(table, gains)
        else:
            for option in options:
                if option in table:
                    raise self.fail(f"controller.{option}", "is an option of builtin controllers "
                                                            f"({', '.join(BUILTIN_CONTROLLERS)}), not of {given[0]} = …")
        if form == "expression":
            expression = self.expression(table["u"], gain_symbols)
        elif form == "python":
            python = self.python(table["python"])
        return ControllerSpec(form=form, expression=expression, builtin=builtin, options=chosen, python=python,
                              gains=gains, gain_symbols=gain_symbols)

    def gains(self, table: object) -> tuple[dict[str, float], dict[str, sp.Symbol]]:
        if not isinstance(table, dict):
            raise self.fail("controller.gains", f"must be a table [controller.gains] of name = number, "
                                                f"got {toml_type_name(table)}")
        declared = _declared_names(self.derivation)
        gains: dict[str, float] = {}
        for name, value in table.items():
            key = f"controller.gains.{name}"
            if re.fullmatch(_IDENTIFIER, name) is None or keyword.iskeyword(name):
                raise self.fail(key, f"{name[:40]!r} is not a valid name (letters, digits and _, not starting "
                                     "with a digit, not a Python keyword)")
            if name in RESERVED_NAMES:
                raise self.fail(key, f"{name!r} is reserved (a function or a constant of the expressions)")
            if name in declared:
                raise self.fail(key, f"{name!r} is already declared as {declared[name]}")
            gains[name] = _number(value, key, self.label)
        return gains, {name: sp.Symbol(name, real=True) for name in gains}

    def builtin(self, table: dict[str, Any], gains: dict[str, float]) -> tuple[str, dict[str, object]]:
        name = table["builtin"]
        if not isinstance(name, str) or name not in BUILTIN_CONTROLLERS:
            shown = repr(name[:40]) if isinstance(name, str) else toml_type_name(name)
            raise self.fail("controller.builtin", f"{shown} is not a builtin controller (choose from "
                                                  f"{', '.join(BUILTIN_CONTROLLERS)})")
        spec = BUILTIN_CONTROLLERS[name]
        self.require_acrobot(spec)
        chosen: dict[str, object] = {}
        for option, values in spec.options.items():
            value = table.get(option, values[0])
            if not isinstance(value, str) or value not in values:
                raise self.fail(f"controller.{option}", f"must be one of {', '.join(map(repr, values))}, got {value!r}")
            chosen[option] = value
        for option in table:
            if option not in (*_FORM_KEYS, "gains") and option not in spec.options:
                raise self.fail(f"controller.{option}", f"is not an option of the {name} controller "
                                                        f"({', '.join(spec.options) or 'it has none'})")
        if not spec.gains and gains:
            raise self.fail("controller.gains", f"the {name} controller takes no gains (it uses {spec.default_gains})")
        for gain, value in gains.items():
            if gain not in spec.gains:
                raise self.fail(f"controller.gains.{gain}", f"the {name} controller's gains are {', '.join(spec.gains)}")
            if value <= 0.0:
                raise self.fail(f"controller.gains.{gain}", f"must be positive for the {name} law, got {value!r}")
        missing = [gain for gain in spec.gains if gain not in gains]
        if gains and missing:
            raise self.fail("controller.gains", f"the {name} controller takes {', '.join(spec.gains)}: all of them, "
                                                f"or none for {spec.default_gains}; missing {', '.join(missing)}")
        return name, chosen

    def require_acrobot(self, spec: BuiltinController) -> None:
        """Refuse a builtin (an acrobot law) where the file says the robot is something else."""
        robot = self.derivation.robot
        known = KINDS.get(robot.value) if robot.kind in ("kind", "named") else None
        if self.derivation.n != 2 or (known is not None and known.actuated_joint != "elbow"):
            what = f"the robot is {robot.value!r}" if known is not None else f"the derivation has n = {self.derivation.n}"
            raise self.fail("controller.builtin", f"{spec.name!r} is a controller for the acrobot (a two-link arm "
                                                  f"actuated at the elbow); {what}")

    def expression(self, value: object, gain_symbols: dict[str, sp.Symbol]) -> ParsedExpression:
        key = "controller.u"
        if isinstance(value, bool) or not isinstance(value, (str, int, float)):
            raise self.fail(key, f"must be an expression (a string), got {toml_type_name(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        derivation = self.derivation
        symbols = {**derivation.parameter_symbols, **{str(s): s for s in (*derivation.q, *derivation.v, derivation.u)},
                   **derivation.definition_symbols, **gain_symbols}
        text = value if isinstance(value, str) else repr(value)  # a TOML number: its shortest decimal
        parsed = parse_expression(text, symbols, where=derivation.where(key))
        input_name = str(derivation.u)
        if input_name in parsed.names:
            raise self.fail(key, f"uses the input {input_name!r} itself (the law gives it, from q, v, parameters "
                                 "and gains)")
        for name in derivation.dependencies(parsed.expr):
            if derivation.u in derivation.expanded_definitions[name].free_symbols:
                raise self.fail(key, f"uses the definition {name!r}, which depends on the input {input_name!r}")
        for name in gain_symbols:
            if name not in parsed.names:
                raise self.fail(f"controller.gains.{name}", "is not used by controller.u (a misspelt gain?)")
        return parsed

    def python(self, value: object) -> str:
        key = "controller.python"
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string 'module:function', got {toml_type_name(value)}")
        parts = re.split(r"[.:]", value)
        if re.fullmatch(_PYTHON_TARGET, value) is None or any(keyword.iskeyword(part) for part in parts):
            raise self.fail(key, f"must be 'module:function' (dotted Python names, e.g. 'mylaws.pendubot:torque'), "
                                 f"got {value[:60]!r}")
        return value


# -- the claims ----------------------------------------------------------------------------------------


FieldType = Literal["state", "number", "positive", "boolean", "order", "eigenvalues"]


@dataclass(frozen=True)
class ClaimField:
    """One field of a claim kind.

    ``type``: ``"state"`` 2n finite numbers (a list); ``"number"`` finite; ``"positive"`` finite
    and > 0; ``"boolean"``; ``"order"`` an integer 0 … 2n − 1; ``"eigenvalues"`` 2n entries,
    each a number or an ``[re, im]`` pair, closed under conjugation. ``default`` is used when an
    optional field is absent (None: the claim says nothing about it); ``default_from`` names
    another field whose value is the default.
    """

    name: str
    type: FieldType
    description: str
    required: bool = True
    default: object = None
    default_from: str | None = None


@dataclass(frozen=True)
class ClaimKind:
    """One kind of claim: what it states, whether it needs a ``[controller]``, its fields."""

    name: str
    states: str
    needs_controller: bool
    fields: tuple[ClaimField, ...]

    def field(self, name: str) -> ClaimField:
        return next(field for field in self.fields if field.name == name)


def _optional(name: str, type: FieldType, description: str, default: object = None, **more: Any) -> ClaimField:
    return ClaimField(name, type, description, required=False, default=default, **more)


#: The claim kinds and their fields (besides ``kind`` and the optional ``id``).
CLAIM_KINDS: dict[str, ClaimKind] = {
    "equilibrium": ClaimKind(
        "equilibrium", "the open loop with u held constant has an equilibrium at `state`", needs_controller=False,
        fields=(
            ClaimField("state", "state", "x = (q, v), 2n numbers"),
            _optional("u", "number", "the constant input [N·m or N]", 0.0),
            _optional("stable", "boolean", "claimed linear stability of the open loop there (absent: not claimed)"),
        ),
    ),
    "eigenvalues": ClaimKind(
        "eigenvalues", "the closed loop linearised at `at` has the eigenvalues `values` (with multiplicity)",
        needs_controller=True,
        fields=(
            ClaimField("at", "state", "x = (q, v) of the linearisation, 2n numbers"),
            ClaimField("values", "eigenvalues", "2n eigenvalues [1/s]: a number, or [re, im] for a complex one; "
                                                "complex ones with their conjugates; in any order"),
            _optional("tolerance", "positive", "largest distance between a claimed and a computed eigenvalue, "
                                               "matched one to one [1/s]", DEFAULT_EIGENVALUE_TOLERANCE),
        ),
    ),
    "involutive": ClaimKind(
        "involutive", "Δ_order = span{g, ad_f g, …, ad_f^order g} is involutive (holds = true) or not (false)",
        needs_controller=False,
        fields=(
            ClaimField("order", "order", "k of Δ_k, an integer 0 … 2n − 1"),
            ClaimField("holds", "boolean", "true: involutive; false: not involutive"),
        ),
    ),
    "feedback_linearizable": ClaimKind(
        "feedback_linearizable", "ẋ = f + g u is (holds = true) or is not (false) exactly feedback linearizable "
                                 "(rank Δ_{2n−1} = 2n and Δ_{2n−2} involutive)",
        needs_controller=False,
        fields=(ClaimField("holds", "boolean", "true: feedback linearizable; false: not"),),
    ),
    "reaches": ClaimKind(
        "reaches", "the closed loop from `from` is within `tolerance` of `to` (angles modulo 2π) at every "
                   "time from `within` to `duration`", needs_controller=True,
        fields=(
            ClaimField("from", "state", "initial x = (q, v), 2n numbers"),
            ClaimField("to", "state", "target x = (q, v), 2n numbers"),
            ClaimField("within", "positive", f"time by which it is there [s], at most {MAX_RUN_DURATION:g}"),
            _optional("torque_limit", "positive", "u saturated at ±torque_limit [N·m or N] (absent: no limit)"),
            _optional("duration", "positive", f"length of the run [s], at least `within`, at most "
                                              f"{MAX_RUN_DURATION:g}", default_from="within"),
            _optional("tolerance", "positive", "radius of the ball around `to`, Euclidean over x with angles "
                                               "modulo 2π", DEFAULT_REACH_TOLERANCE),
        ),
    ),
}


@dataclass(frozen=True)
class Claim:
    """One validated ``[[claims]]`` entry.

    Attributes
    ----------
    id : str
        As given, or ``claim-<position>`` (1-based); unique in the file.
    kind : str
        A key of :data:`CLAIM_KINDS`.
    index : int
        Its 0-based position among the file's claims.
    fields : dict of str to object
        Every field of the kind (optional ones absent from the file at their default, possibly
        None): numbers as float, states as tuples of 2n floats, eigenvalues as a tuple of
        complex, booleans as bool, the order as int.
    statement : str
        The optional ``statement``: the claim in its author's words and where it is made (for
        reports); empty when not given.
    """

    id: str
    kind: str
    index: int
    fields: dict[str, object]
    statement: str = ""

    def key(self, field: str | None = None) -> str:
        """The claim's key in messages, ``claims[3]`` or ``claims[3].state`` (pass to :meth:`Derivation.where`)."""
        return f"claims[{self.index + 1}]" + (f".{field}" if field else "")

    @property
    def spec(self) -> ClaimKind:
        return CLAIM_KINDS[self.kind]


def claims_of(derivation: Derivation) -> tuple[Claim, ...]:
    """The derivation's ``[[claims]]``, validated, in file order (empty when it has none).

    Raises
    ------
    qtoolkit.core.errors.InputError
        One line for: ``claims`` not an array of tables, more than :data:`MAX_CLAIMS`, a missing
        or unknown kind, an unknown or missing field, a bad or duplicate id, a state or
        eigenvalue list of the wrong length, a value that is not a finite number (booleans are
        not numbers), a number that must be positive or an integer and is not, eigenvalues not
        closed under conjugation, a ``duration`` shorter than ``within`` or a run longer than
        :data:`MAX_RUN_DURATION`, and an ``eigenvalues`` or ``reaches`` claim in a file without a
        ``[controller]``. The controller itself is validated by :func:`controller_of`.
    """
    if "claims" not in derivation.raw:
        return ()
    entries = derivation.raw["claims"]
    label = derivation.label
    if not isinstance(entries, list):
        raise InputError(f"{label}: claims: must be an array of tables [[claims]], got {toml_type_name(entries)}")
    if len(entries) > MAX_CLAIMS:
        raise InputError(f"{label}: claims: {len(entries)} claims, more than the {MAX_CLAIMS} allowed")
    ids: dict[str, int] = {}
    claims = []
    for index, entry in enumerate(entries):
        claim = _ClaimReader(derivation, index).read(entry)
        if claim.id in ids:
            default = "" if isinstance(entry.get("id"), str) else " (its default id; give it an id)"
            raise InputError(f"{label}: {claim.key('id')}: {claim.id!r} is already the id of "
                             f"claims[{ids[claim.id] + 1}]{default}")
        ids[claim.id] = index
        claims.append(claim)
    return tuple(claims)


class _ClaimReader:
    def __init__(self, derivation: Derivation, index: int) -> None:
        self.derivation = derivation
        self.index = index
        self.label = derivation.label
        self.prefix = f"claims[{index + 1}]"

    def fail(self, field: str | None, problem: str) -> InputError:
        key = self.prefix + (f".{field}" if field else "")
        return InputError(f"{self.label}: {key}: {problem}")

    def read(self, entry: object) -> Claim:
        if not isinstance(entry, dict):
            raise self.fail(None, f"must be a table ([[claims]]), got {toml_type_name(entry)}")
        if "kind" not in entry:
            raise self.fail("kind", f"is required (one of {', '.join(CLAIM_KINDS)})")
        kind_name = entry["kind"]
        if not isinstance(kind_name, str) or kind_name not in CLAIM_KINDS:
            shown = repr(kind_name[:40]) if isinstance(kind_name, str) else toml_type_name(kind_name)
            raise self.fail("kind", f"{shown} is not a claim kind (choose from {', '.join(CLAIM_KINDS)})")
        kind = CLAIM_KINDS[kind_name]
        names = ("kind", "id", "statement", *(field.name for field in kind.fields))
        for name in entry:
            if name not in names:
                raise self.fail(name, f"unknown field ({_a(kind_name)} claim has {', '.join(names)})")
        if kind.needs_controller and "controller" not in self.derivation.raw:
            raise self.fail(None, f"{_a(kind_name)} claim is about the closed loop: the file needs a [controller]")
        values: dict[str, object] = {}
        for field in kind.fields:
            if field.name in entry:
                values[field.name] = self.value(field, entry[field.name])
            elif field.required:
                raise self.fail(field.name, f"is required ({_a(kind_name)} claim needs "
                                            f"{', '.join(f.name for f in kind.fields if f.required)})")
            else:
                values[field.name] = values[field.default_from] if field.default_from else field.default
        if kind_name == "reaches":
            self.check_run(values)
        return Claim(id=self.identifier(entry), kind=kind_name, index=self.index, fields=values,
                     statement=self.statement(entry))

    def statement(self, entry: Mapping[str, object]) -> str:
        value = entry.get("statement", "")
        if not isinstance(value, str):
            raise self.fail("statement", f"must be a string, got {toml_type_name(value)}")
        if len(value) > MAX_STATEMENT_CHARS:
            raise self.fail("statement", f"is {len(value)} characters, more than the {MAX_STATEMENT_CHARS} allowed")
        if any(ord(character) < 32 for character in value):
            raise self.fail("statement", "must be one line of text (no control characters)")
        return value.strip()

    def identifier(self, entry: Mapping[str, object]) -> str:
        if "id" not in entry:
            return f"claim-{self.index + 1}"
        value = entry["id"]
        if not isinstance(value, str):
            raise self.fail("id", f"must be a string, got {toml_type_name(value)}")
        if re.fullmatch(_CLAIM_ID, value) is None:
            raise self.fail("id", f"{value[:40]!r} is not a valid id (1 to 64 letters, digits and _ . -, "
                                  "starting with a letter or digit)")
        return value

    def value(self, field: ClaimField, value: object) -> object:
        key = f"{self.prefix}.{field.name}"
        size = 2 * self.derivation.n
        if field.type == "state":
            return self.state(value, field.name)
        if field.type == "number":
            return _number(value, key, self.label)
        if field.type == "positive":
            number = _number(value, key, self.label)
            if number <= 0.0:
                raise self.fail(field.name, f"must be positive, got {number!r}")
            return number
        if field.type == "boolean":
            if not isinstance(value, bool):
                raise self.fail(field.name, f"must be true or false, got {toml_type_name(value)}")
            return value
        if field.type == "order":
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.fail(field.name, f"must be an integer, got {toml_type_name(value)}")
            if not 0 <= value <= size - 1:
                raise self.fail(field.name, f"must be between 0 and {size - 1} (Δ_0 … Δ_{size - 1} of a system "
                                            f"with {size} states), got {value}")
            return value
        return self.eigenvalues(value, field.name)

    def state(self, value: object, name: str) -> tuple[float, ...]:
        size = 2 * self.derivation.n
        if not isinstance(value, list) or len(value) != size:
            state_names = ", ".join(map(str, self.derivation.state))
            raise self.fail(name, f"must be a list of {size} numbers, x = ({state_names}), got "
                                  f"{describe_length(value)}")
        return tuple(_number(entry, f"{self.prefix}.{name}[{i}]", self.label) for i, entry in enumerate(value, start=1))

    def eigenvalues(self, value: object, name: str) -> tuple[complex, ...]:
        size = 2 * self.derivation.n
        if not isinstance(value, list) or len(value) != size:
            raise self.fail(name, f"must be a list of {size} eigenvalues (a number, or [re, im] for a complex "
                                  f"one), got {describe_length(value)}")
        values = []
        for i, entry in enumerate(value, start=1):
            key = f"{self.prefix}.{name}[{i}]"
            if isinstance(entry, list):
                if len(entry) != 2:
                    raise self.fail(f"{name}[{i}]", f"a complex eigenvalue is [re, im], got {describe_length(entry)}")
                values.append(complex(_number(entry[0], f"{key}[1]", self.label), _number(entry[1], f"{key}[2]", self.label)))
            else:
                values.append(complex(_number(entry, key, self.label)))
        unpaired = list(values)
        for number in values:
            if number in unpaired:
                unpaired.remove(number)
                if number.imag != 0.0:
                    if number.conjugate() not in unpaired:
                        raise self.fail(name, f"{_complex_text(number)} has no conjugate {_complex_text(number.conjugate())} "
                                              "(a real closed loop's complex eigenvalues come in conjugate pairs)")
                    unpaired.remove(number.conjugate())
        return tuple(values)

    def check_run(self, values: dict[str, object]) -> None:
        for name in ("within", "duration"):
            if values[name] > MAX_RUN_DURATION:
                raise self.fail(name, f"{values[name]!r} s is longer than the {MAX_RUN_DURATION:g} s allowed")
        if values["duration"] < values["within"]:
            raise self.fail("duration", f"{values['duration']!r} s is shorter than within = {values['within']!r} s "
                                        "(the run must last until the time it claims)")


def claim_kinds_table() -> str:
    """:data:`CLAIM_KINDS` as a Markdown table (kind, field, required or default, meaning), for the README."""
    lines = ["| kind | field | required / default | meaning |", "|---|---|---|---|"]
    for kind in CLAIM_KINDS.values():
        lines.append(f"| `{kind.name}` | | {'needs a [controller]' if kind.needs_controller else ''} | {kind.states} |")
        for field in kind.fields:
            if field.required:
                need = "required"
            elif field.default_from:
                need = f"default `{field.default_from}`"
            else:
                need = "optional" if field.default is None else f"default {field.default!r}"
            lines.append(f"| | `{field.name}` | {need} | {field.description} |")
    return "\n".join(lines)


# -- values ------------------------------------------------------------------------------------------


def _number(value: object, key: str, label: str) -> float:
    """A finite TOML number as float; a boolean is not a number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{label}: {key}: must be a number, got {toml_type_name(value)}")
    if not math.isfinite(value):
        raise InputError(f"{label}: {key}: must be finite, got {value!r}")
    return float(value)


def _a(kind: str) -> str:
    """``"an 'eigenvalues'"``, ``"a 'reaches'"``: the kind with its article."""
    return f"{'an' if kind[0] in 'aeiou' else 'a'} {kind!r}"


def _complex_text(number: complex) -> str:
    return f"[{number.real!r}, {number.imag!r}]"



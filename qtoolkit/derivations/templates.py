"""Commented starting files for ``qtoolkit check --template acrobot|pendubot|cartpole``.

Each template is a valid derivation file that loads as it is: a header of comments (the
format, and the kind's joint conventions taken from :data:`qtoolkit.derivations.kinds.KINDS`,
so that they are stated in one place) followed by the kind's body, package data under
``templates/<kind>.toml``. The body's equations are *correct* for the generated robot (the
tests check them against :mod:`qtoolkit.model.systems`) and show every [model] group, so a user
replaces them with their own and sees at once what each group means.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from qtoolkit.core.errors import InputError
from qtoolkit.derivations.expressions import FUNCTIONS
from qtoolkit.derivations.kinds import KIND_NAMES, KINDS

__all__ = ["TEMPLATE_DIRECTORY", "template_path", "template_text"]

#: The folder of the template bodies (package data, shipped in the wheel).
TEMPLATE_DIRECTORY = Path(__file__).resolve().parent / "templates"

#: Width [characters] the header's comments are wrapped to.
_WIDTH = 96

_FORMAT = """\
The format, every table and key:
  [derivation]       title (required); source (paper, section, page); notes
  [robot]            exactly one of: urdf = "file.urdf" (relative to this file) | named = "..." |
                     kind = "acrobot" | "pendubot" | "cartpole" (generated from [parameters])
  [parameters]       every free symbol that is not a coordinate, rate or input = its value, SI
                     units; each must be positive unless [parameter_signs] says otherwise
  [parameter_signs]  optional: name = "positive" | "nonnegative" | "real"
  [coordinates]      q = [...] (in the model's row order, base joint first), v = [...] (their
                     rates), u = "..." (the input); optional joints = [...]: each robot joint
                     coordinate as an affine expression of q (when absent, qtoolkit identifies
                     the map and reports it)
  [definitions]      name = "expression", in order; each may use the parameters, q, v, u and
                     the definitions above it
  [model]            any of: M (n x n), bias, gravity, accelerations (n each), f, g (2n each:
                     dx/dt = f(x) + g(x) u with x = (q, v)), kinetic_energy, potential_energy;
                     M(q) q'' + bias(q, v) + gravity(q) = B u, bias = Coriolis, centrifugal and
                     damping terms, gravity = dV/dq
Expressions: numbers, the declared names, pi, E, + - * / ** and
  {functions}.
They are parsed, never run: a file cannot execute code."""


def _comment_lines(text: str, *, wrap: bool) -> list[str]:
    """``text`` as TOML comment lines; paragraphs wrapped to :data:`_WIDTH` when ``wrap``."""
    if not wrap:
        return [("# " + line).rstrip() for line in text.splitlines()]
    return ["# " + line for line in textwrap.wrap(text, _WIDTH - 2)] or ["#"]


def template_path(kind: str) -> Path:
    """The body file of a kind's template."""
    if kind not in KINDS:
        raise InputError(f"unknown template {kind!r} (choose from {', '.join(KIND_NAMES)})")
    return TEMPLATE_DIRECTORY / f"{kind}.toml"


def template_text(kind: str) -> str:
    """A commented starting derivation file for ``kind`` (acrobot, pendubot or cartpole)."""
    body = template_path(kind).read_text(encoding="utf-8")  # refuses an unknown kind
    spec = KINDS[kind]
    joints = ", ".join(f"{name} ({joint_kind})" for name, joint_kind in zip(spec.joint_names, spec.joint_kinds))
    paragraphs = (
        (f"A derivation file for `qtoolkit check`: a starting point for a {kind}. The equations below "
         f"are correct for the {kind} that qtoolkit generates; replace them with your own, declare every "
         f"name they use, and run `qtoolkit check THIS_FILE.toml`."),
        (f"The generated robot's joints: {joints}; actuated: {spec.actuated_joint}. Conventions: "
         f"{spec.convention}."),
    )
    lines: list[str] = []
    for paragraph in paragraphs:
        lines += [*_comment_lines(paragraph, wrap=True), "#"]
    lines += _comment_lines(_FORMAT.format(functions=" ".join(FUNCTIONS)), wrap=False)
    return "\n".join(lines) + "\n\n" + body

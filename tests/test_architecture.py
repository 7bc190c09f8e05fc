"""The architecture the tree shows: pipeline stages, imports pointing one way, no cycles, small modules.

Every import of a qtoolkit module is read from the source (module level and inside functions
alike, so a function-level import cannot hide a cycle). A stage may import from its own stage
and the stages below it, never from a stage above.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "qtoolkit"

#: The pipeline, bottom first (the README's "Layout" section is the same list).
STAGES = ("core", "derivations", "paper", "model", "robots", "method", "lie", "control", "sim", "checks", "studies", "report", "cli")

#: A library module longer than this is doing more than one thing (blank lines and docstrings count).
MAX_MODULE_LINES = 1000


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name: str) -> str:
    """The longest prefix of ``name`` that is a qtoolkit module (``from a.b import c`` may name a function c)."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _imports(module: str) -> set[str]:
    tree = ast.parse(MODULES[module].read_text())
    package = module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        found |= {_resolve(name) for name in names if name == "qtoolkit" or name.startswith("qtoolkit.")}
    found.discard(module)
    return found


@cache
def _graph() -> dict[str, set[str]]:
    """Every module's qtoolkit imports: built on first use, not at collection (every test process
    of a parallel run collects this file; one runs it)."""
    return {module: _imports(module) for module in MODULES}


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else None


def test_the_top_level_holds_only_the_package_entry_points() -> None:
    files = sorted(path.name for path in PACKAGE.iterdir() if path.is_file() and path.suffix == ".py")
    assert files == ["__init__.py", "__main__.py"]
    packages = {path.name for path in PACKAGE.iterdir() if (path / "__init__.py").exists()}
    assert packages == set(STAGES)


@pytest.mark.parametrize("module", sorted(module for module in MODULES if _stage(module)))
def test_imports_point_down_the_pipeline(module: str) -> None:
    rank = STAGES.index(_stage(module))
    upward = sorted(target for target in _graph()[module]
                    if _stage(target) is not None and STAGES.index(_stage(target)) > rank)
    assert not upward, f"{module} imports from a later stage: {upward}"


def test_the_package_root_is_imported_only_for_its_version() -> None:
    for module, path in MODULES.items():
        if "qtoolkit" not in _graph()[module]:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == "qtoolkit":
                assert [alias.name for alias in node.names] == ["__version__"], module


def test_no_import_cycles() -> None:
    # Depth-first search for a back edge; report the first cycle found.
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        stack.append(module)
        for target in sorted(_graph()[module]):
            if state.get(target) == 1:
                return stack[stack.index(target):] + [target]
            if target not in state and (cycle := visit(target)):
                return cycle
        stack.pop()
        state[module] = 2
        return None

    for module in sorted(_graph()):
        if module not in state and (cycle := visit(module)):
            pytest.fail(" -> ".join(cycle))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_the_size_limit(module: str) -> None:
    lines = len(MODULES[module].read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{module}: {lines} lines"

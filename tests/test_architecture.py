"""The house rules of docs/architecture.md, held by reading the source: which package may
import which, no import circles between modules, no file I/O in models/, and rooms of a
readable size."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "models": "packtherm.models",
    "drivers": "packtherm.drivers",
    "service": "packtherm.service",
}
# may import (besides itself and packtherm.deploy, the bundled data)
ALLOWED = {"models": set(), "drivers": {"models"}, "service": {"drivers", "models"}}
MAX_LINES = 450


def _modules() -> dict[str, Path]:
    out = {}
    for folder, package in PACKAGES.items():
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([package, *parts])] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The packtherm modules `name` imports (TYPE_CHECKING imports too: a circle is one)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")
                parent = parent[: len(parent) - (node.level - 1)]
                base = ".".join([*parent, base]) if base else ".".join(parent)
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in found if m in MODULES}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _package(module: str) -> str:
    return module.split(".")[1]


@pytest.mark.parametrize("folder", list(PACKAGES))
def test_dependencies_point_one_way(folder):
    wrong = sorted(
        f"{name} imports {dep}"
        for name, deps in GRAPH.items()
        if _package(name) == folder
        for dep in deps
        if _package(dep) not in {folder, *ALLOWED[folder]}
    )
    assert not wrong, wrong


def test_no_module_imports_itself_around_a_circle():
    """Depth-first search for a cycle in the module graph (a package's __init__ is one of
    its modules; importing a package from inside it is not a circle)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in GRAPH[node]:
            if dep == node or node.startswith(dep + "."):  # its own package's __init__
                continue
            if state.get(dep) == 1:
                return [*stack[stack.index(dep) :], dep]
            if dep not in state and (cycle := visit(dep)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for name in GRAPH:
        if name not in state:
            cycle = visit(name)
            assert cycle is None, " -> ".join(cycle)


def _file_io(node: ast.Call) -> str | None:
    """The file-I/O call `node` makes, if any: open(), a Path's read/write, numpy's file
    functions, and json/yaml/pickle/csv on files (json.loads of a string is not I/O)."""
    f = node.func
    if isinstance(f, ast.Name):
        return f.id if f.id == "open" else None
    if not isinstance(f, ast.Attribute):
        return None
    owner = getattr(f.value, "id", "")
    if f.attr in {"read_text", "write_text", "read_bytes", "write_bytes"}:
        return f.attr
    numpy_io = {"load", "save", "savez", "savez_compressed", "loadtxt", "savetxt", "genfromtxt"}
    if owner in {"np", "numpy"} and f.attr in numpy_io:
        return f"{owner}.{f.attr}"
    if owner in {"yaml", "pickle", "csv"} or (owner == "json" and f.attr in {"load", "dump"}):
        return f"{owner}.{f.attr}"
    return None


def test_models_do_no_file_io():
    """Formats are read and written at the edge (drivers/): models/ takes arrays,
    dataclasses and parsed documents."""
    found = []
    for name, path in MODULES.items():
        if _package(name) != "models":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and (call := _file_io(node)):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {call}()")
    assert not found, found


def test_every_room_is_of_a_readable_size_or_says_why():
    """A file over MAX_LINES says at its top why it is one file ("one file because ...")."""
    long = []
    for path in MODULES.values():
        text = path.read_text()
        if text.count("\n") > MAX_LINES and "one file because" not in text[:2000]:
            long.append(f"{path.relative_to(ROOT)} ({text.count(chr(10))} lines)")
    assert not long, long

"""The house rules on dependencies, read from the source: no import cycles, and no stage imports the CLI.

Every ``import``/``from ... import`` of a ``telearm`` module counts, at module level or inside a function
(a lazy import hides a cycle from Python, not from a reader).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(name: str, modules: set[str]) -> str | None:
    """The telearm module (or package) that ``name`` refers to, trying ``a.b.c`` then ``a.b``."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def import_graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in SRC.rglob("*.py")}
    modules = set(files)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in files.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets = [f"{base}.{a.name}" for a in node.names] + [base]
            for t in targets:
                r = _resolve(t, modules)
                if r is not None and r != mod and t.startswith("telearm"):
                    graph[mod].add(r)
    # a package's __init__ importing its own submodules is not a dependency of those submodules on it
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _without_package_inits(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Edges from a package to its own submodules are how a package exposes them, not a cycle risk."""
    return {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in graph.items()}


def test_there_are_no_import_cycles() -> None:
    cycles = _cycles(_without_package_inits(import_graph()))
    assert cycles == [], f"import cycles: {cycles}"


def test_no_stage_imports_the_cli() -> None:
    offenders = sorted(
        f"{m} -> {d}"
        for m, deps in import_graph().items()
        if not m.startswith("telearm.cli")
        for d in deps
        if d == "telearm.cli" or d.startswith("telearm.cli.")
    )
    assert offenders == []


def test_the_walker_sees_a_cycle(tmp_path: Path) -> None:
    """The check itself: a made-up pair of modules importing each other is reported."""
    graph = {"telearm.a": {"telearm.b"}, "telearm.b": {"telearm.a"}, "telearm.c": {"telearm.a"}}
    assert _cycles(graph) == [["telearm.a", "telearm.b"]]


@pytest.mark.parametrize("leaf", ["telearm.servo_command", "telearm.errors", "telearm.angles"])
def test_value_types_are_leaves(leaf: str) -> None:
    graph = import_graph()
    assert graph[leaf] <= {"telearm.errors"}, graph[leaf]

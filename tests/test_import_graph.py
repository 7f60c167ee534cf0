"""The package's import graph has no cycle, and the layers import only downward.

Why: a cycle held together by imports inside functions (as ``collect`` and ``parallel`` once
were) works until someone moves an import; the graph is read from the source (every import,
at module level or inside a function), so the test fails the moment a cycle is written.
"""

from __future__ import annotations

import ast
from pathlib import Path

import mctsep

PACKAGE = Path(mctsep.__file__).parent


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # ``from pkg import sub`` imports the submodule pkg.sub where there is one
                targets = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                           else node.module for a in node.names]
            for target in targets:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_package_has_no_import_cycle() -> None:
    graph = import_graph()
    assert len(graph) > 50 and graph["mctsep.pipeline"]  # the walk did find the package
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_layers_import_only_downward() -> None:
    """core imports no other layer; envs only core; search never an environment or a model."""
    graph = import_graph()
    for module, targets in graph.items():
        if module.startswith("mctsep.core"):
            assert all(t.startswith("mctsep.core") for t in targets), (module, targets)
        if module.startswith("mctsep.envs"):
            assert all(t.startswith(("mctsep.core", "mctsep.envs")) for t in targets), (
                module, targets)
        if module.startswith("mctsep.search"):
            bad = {t for t in targets if t.startswith(("mctsep.envs.alfworld", "mctsep.policy."
                                                       "backends", "mctsep.train"))}
            assert not bad, (module, bad)

"""The package's shape: no import cycle, no module over 600 lines, the loop kept short.

The import graph is read from the source (every ``import`` and ``from ... import``, also
those inside functions: a deferred import still ties the two modules together), so the
test needs no import of the package and names the modules of any cycle it finds.
"""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import vsc_force
from vsc_force.scenarios import simulation

ROOT = Path(vsc_force.__file__).parent
REPO = ROOT.parent
MAX_LINES = 600
MAX_LOOP_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports (a package's name is its __init__)."""
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node)
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules
                           else base for alias in node.names]
            for target in targets:
                while target and target not in modules:  # a name inside a module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_deferred_and_relative_imports():
    graph = import_graph()
    assert "vsc_force.control.law" in graph["vsc_force.control.baselines"]  # from . import
    assert "vsc_force.plant.backends" in graph["vsc_force.plant.front"]
    assert "vsc_force.scenarios.simulation" in graph["vsc_force.scenarios.experiment"] or \
        any("vsc_force.scenarios" in w for w in graph["vsc_force.scenarios.experiment"])


def test_no_import_cycle():
    graph = import_graph()
    assert cycles(graph) == [], "import cycles (each a group of modules importing each other)"


def test_the_old_cycles_would_be_found():
    """The two cycles this test was written against, as edges: each closes a cycle."""
    graph = import_graph()
    for a, b in (("vsc_force.control.baselines", "vsc_force.control.osc_force"),
                 ("vsc_force.control.damping", "vsc_force.control.sampling_checks")):
        assert b not in graph[a] or a not in graph[b]
        both = {**graph, a: graph[a] | {b}, b: graph[b] | {a}}
        assert any({a, b} <= set(c) for c in cycles(both))


def test_no_module_over_600_lines():
    long = {str(path.relative_to(REPO)): n for path in ROOT.rglob("*.py")
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def test_simulate_is_a_short_loop():
    lines = inspect.getsource(simulation.simulate).splitlines()
    assert len(lines) < MAX_LOOP_LINES
    body = inspect.getsource(simulation.simulate)
    assert "except TypeError" not in body  # fast paths are chosen before the loop


def test_requirements_are_stated_not_cited():
    """Docs, code, tests and benchmarks say what is required, not which ticket asked."""
    pattern = re.compile(r"issue [0-9]")
    hits = []
    for top in ("README.md", "docs", "vsc_force", "tests", "benchmarks", "tools"):
        base = REPO / top
        files = [base] if base.is_file() else sorted(p for p in base.rglob("*") if p.is_file())
        for path in files:
            if path.suffix not in (".py", ".md", ".toml", ".txt", ".csv", ".html", ""):
                continue
            try:
                text = path.read_text()
            except (UnicodeDecodeError, OSError):
                continue
            hits += [f"{path.relative_to(REPO)}:{i}" for i, line in
                     enumerate(text.splitlines(), 1) if pattern.search(line)]
    assert hits == []

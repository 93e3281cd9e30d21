"""The package's layers: every import points down (cli, interop -> experiments/apps -> learn -> control -> task ->
sim), nothing imports interop (an outer adapter, like the CLI), and no module imports itself back through others.
Also the size rules: modules under ~400 lines, functions under ~60."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

PACKAGE = ROOT / "swarm_sim"
BASE = {"core", "config"}  # used by every layer
RANK = {"sim": 1, "task": 2, "control": 3, "learn": 4, "experiments": 5, "apps": 5, "cli": 6, "interop": 6}
MAX_MODULE_LINES, MAX_FUNCTION_LINES = 400, 60


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports(path: Path) -> set[str]:
    """Every swarm_sim module `path` imports, at the top or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("swarm_sim"):
            found |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("swarm_sim")}
    return {m for m in found if m in MODULES} | {m.rsplit(".", 1)[0] for m in found if m not in MODULES and "." in m}


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def test_every_import_points_down():
    upward = []
    for name, path in MODULES.items():
        mine = layer(name)
        for other in imports(path):
            theirs = layer(other)
            if theirs in ("", *BASE) or theirs == mine:
                continue
            if mine in BASE or mine == "" or RANK[theirs] >= RANK.get(mine, 0):
                upward.append(f"{name} imports {other}")
    assert not upward, upward


def test_nothing_imports_interop():
    """swarm_sim.interop wraps the package for outside libraries; no command or algorithm may depend on it (nor on
    pettingzoo, which only it imports)."""
    users = [n for n, path in MODULES.items() if layer(n) != "interop" and any(layer(m) == "interop" for m in imports(path))]
    assert users == []
    outside = [name for name, path in MODULES.items() if layer(name) != "interop" and third_party(path) & INTEROP_ONLY]
    assert outside == []


INTEROP_ONLY = {"pettingzoo", "gymnasium"}
"""The `interop` extra's packages: only swarm_sim.interop may import them."""


def third_party(path: Path) -> set[str]:
    """The top-level names of every package `path` imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
    return found


def test_no_import_cycles():
    graph = {name: {m for m in imports(path) if m != name and m in MODULES} for name, path in MODULES.items()}
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack + [node, nxt]
            if nxt not in state and (cycle := visit(nxt, stack + [node])):
                return cycle
        state[node] = 2
        return None

    for name in sorted(graph):
        if name not in state:
            assert (cycle := visit(name, [])) is None, " -> ".join(cycle)


def test_modules_and_functions_stay_small():
    big = []
    for name, path in MODULES.items():
        source = path.read_text()
        if len(source.splitlines()) > MAX_MODULE_LINES:
            big.append(f"{name}: {len(source.splitlines())} lines")
        for node in ast.walk(ast.parse(source)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if (lines := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES:
                big.append(f"{name}.{node.name}: {lines} lines")
    assert not big, big


def test_every_module_says_what_it_owns():
    assert [name for name, path in MODULES.items() if not ast.get_docstring(ast.parse(path.read_text()))] == []

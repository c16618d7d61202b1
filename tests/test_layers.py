"""The layering of docs/design.md, checked on every module's syntax tree (function-level imports too).

    team_runtime.apps            the applications (CLI, launcher, demo, experiments, tools)
    field_server | robot_agent   the two sides, never importing each other
    team_runtime                 the foundation (messages, codec, keys, bus, node, lockstep,
                                 specs, geometry, config reading)

A module may import its own layer and the layers below it; no import cycles between files.
"""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGES = ("team_runtime", "field_server", "robot_agent")

#: layer -> the layers it may import
ALLOWED = {
    "foundation": {"foundation"},
    "field_server": {"foundation", "field_server"},
    "robot_agent": {"foundation", "robot_agent"},
    "apps": {"foundation", "field_server", "robot_agent", "apps"},
}


def layer_of(module: str) -> str:
    if module == "team_runtime.apps" or module.startswith("team_runtime.apps."):
        return "apps"
    top = module.split(".")[0]
    return "foundation" if top == "team_runtime" else top


def project_modules(root: Path = ROOT) -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """(imported project module, line) for every import statement in ``path``, at any depth."""
    found: list[tuple[str, int]] = []
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".") if is_pkg else module.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.append((name, node.lineno))
    return found


def graph() -> tuple[dict[str, Path], dict[str, list[tuple[str, int]]]]:
    modules = project_modules()
    return modules, {m: imports_of(m, p, modules) for m, p in modules.items()}


def layering_violations() -> list[str]:
    modules, edges = graph()
    bad = []
    for mod, targets in edges.items():
        for target, line in targets:
            if layer_of(target) not in ALLOWED[layer_of(mod)]:
                where = modules[mod].relative_to(ROOT)
                bad.append(f"{where}:{line}: {mod} ({layer_of(mod)}) imports {target} ({layer_of(target)})")
    return sorted(set(bad))


def cycles() -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    _, edges = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w, _ in edges[v]:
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

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_every_import_respects_the_layers():
    bad = layering_violations()
    assert not bad, "imports against the layering:\n" + "\n".join(bad)


def test_no_import_cycles():
    assert cycles() == []


def test_the_check_sees_function_level_imports(tmp_path):
    # the check can fail: an import hidden in a function body is found, with its line
    pkg = tmp_path / "robot_agent"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "sneaky.py").write_text("def f():\n    from field_server import sim\n    return sim\n")
    (tmp_path / "field_server").mkdir()
    (tmp_path / "field_server" / "__init__.py").write_text("")
    (tmp_path / "field_server" / "sim.py").write_text("")
    modules = project_modules(tmp_path)
    found = imports_of("robot_agent.sneaky", modules["robot_agent.sneaky"], modules)
    assert ("field_server.sim", 2) in found
    assert layer_of("field_server.sim") not in ALLOWED[layer_of("robot_agent.sneaky")]


def test_every_module_has_a_layer():
    modules = project_modules()
    assert {"team_runtime.messages", "team_runtime.apps.cli", "field_server.sim", "robot_agent.brain"} <= set(modules)
    assert {layer_of(m) for m in modules} == set(ALLOWED)

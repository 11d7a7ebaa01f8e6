"""The package's shape: the library never calls the CLI, and no two modules import each other."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _modules() -> dict[str, Path]:
    out = {}
    for f in (SRC / "panomap").rglob("*.py"):
        parts = f.relative_to(SRC).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _imports(path: Path, mods: dict[str, Path], top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name in mods}
        elif isinstance(node, ast.ImportFrom) and node.module in mods:
            subs = {f"{node.module}.{a.name}" for a in node.names} & mods.keys()
            found |= subs or {node.module}  # `from pkg import sub` depends on pkg.sub
    return found


def test_no_library_module_imports_the_commands():
    mods = _modules()
    for name, path in mods.items():
        if name.startswith("panomap.commands") or name == "panomap.cli":
            continue
        bad = {m for m in _imports(path, mods, False) if m.startswith("panomap.commands")}
        assert not bad, f"{name} imports {bad}"


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _imports(p, mods, True) - {m} for m, p in mods.items()}
    done: set[str] = set()

    def visit(m: str, stack: list[str]) -> None:
        if m in stack:
            raise AssertionError("import cycle: " + " -> ".join([*stack[stack.index(m):], m]))
        if m in done:
            return
        for dep in sorted(graph[m]):
            visit(dep, [*stack, m])
        done.add(m)

    for m in sorted(graph):
        visit(m, [])

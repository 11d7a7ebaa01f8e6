"""The package's shape: the library never calls the CLI, no two modules import each other, and
no two subpackages do either, counting the imports inside functions."""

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


def _find_cycle(graph: dict[str, set[str]]) -> None:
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


def test_no_import_cycles():
    mods = _modules()
    _find_cycle({m: _imports(p, mods, True) - {m} for m, p in mods.items()})


def _package(module: str) -> str:
    """``panomap.scene.trainer`` -> ``scene``; a top-level module is its own (``demo``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def test_no_import_cycles_between_subpackages_even_inside_functions():
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for m, p in mods.items():
        deps = {_package(d) for d in _imports(p, mods, False)} - {_package(m), "panomap"}
        graph.setdefault(_package(m), set()).update(deps)
    assert {"scene", "tiles", "run", "odometry", "viz", "instance"} <= set(graph)
    assert "scene" in graph["tiles"] and "odometry" in graph["run"]  # the walk sees the edges
    _find_cycle(graph)



# The subpackages from the top down, as README.md's "Architecture" lists them; a module imports
# only its own layer or those below it.
LAYERS = (
    ("cli", "commands"),
    ("bench", "demo", "legacy"),
    ("run",),
    ("viz",),
    ("instance", "baseline"),
    ("tiles", "eval", "sim"),
    ("scene", "mesh", "odometry", "dynamic"),
    ("config",),
    ("io", "device", "runlock"),
    ("errors", "version"),
)


def test_imports_run_downward_only():
    mods = _modules()
    rank = {name: i for i, layer in enumerate(LAYERS) for name in layer}
    assert set(rank) >= {_package(m) for m in mods} - {"panomap"}, "a subpackage needs a layer"
    upward = []
    for m, p in mods.items():
        if m == "panomap":
            continue
        # The root package (``panomap.__version__``, the lazy ``panomap.Run``) is loaded before
        # any of its modules anyway, so importing it depends on nothing above.
        for dep in _imports(p, mods, False) - {"panomap"}:
            if rank[_package(dep)] < rank[_package(m)]:
                upward.append(f"{m} imports {dep}")
    assert not upward, upward

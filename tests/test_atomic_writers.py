"""The one atomic writer (``panomap.io.atomic``): folders and same-name temps, a writer that
fails half-way leaves nothing under the real name, and recordings go through it."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from panomap.io.atomic import atomic_write
from panomap.io.bag_writer import Stamped, write_recording


def test_same_name_folder_is_moved_whole(tmp_path):
    target = tmp_path / "bag"

    def write(tmp):
        assert tmp.name == "bag" and tmp.parent.name.startswith(".bag.")  # the writer sees its name
        tmp.mkdir()
        (tmp / "bag.db3").write_bytes(b"x" * 10)

    atomic_write(target, write, same_name=True)
    assert (target / "bag.db3").read_bytes() == b"x" * 10
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


@pytest.mark.parametrize("same_name", [False, True])
def test_failing_writer_leaves_no_file_and_no_temp(tmp_path, same_name):
    def write(tmp):
        tmp.mkdir()
        (tmp / "part").write_bytes(b"half")
        raise RuntimeError("writer died")

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "out", write, same_name=same_name)
    assert list(tmp_path.iterdir()) == []


def _scans(fail_at: int | None = None):
    rng = np.random.default_rng(0)
    for i in range(3):
        if i == fail_at:
            raise RuntimeError("source died")
        pts = rng.normal(size=(50, 3)).astype(np.float32)
        yield Stamped(pts, np.zeros(50, np.float32), np.eye(4), 10.0 + i)


@pytest.mark.parametrize("name", ["rec", "rec.bag", "rec.mcap"])
def test_interrupted_recording_leaves_nothing(tmp_path, name):
    with pytest.raises(RuntimeError, match="source died"):
        write_recording(tmp_path / name, _scans(fail_at=2))
    assert list(tmp_path.iterdir()) == []  # no partial recording, no temp
    out = write_recording(tmp_path / name, _scans())
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    from panomap.io import open_dataset

    assert len(open_dataset(out)) == 3


# ---- no direct writer outside the atomic one -------------------------------------------------
# A call that writes a file is allowed only when its target is the temp path that atomic_write
# hands its callback (named ``tmp`` by convention everywhere in src/), or when it is listed here
# with the reason it is safe. A new direct writer to a final path fails this test.

SRC = Path(__file__).resolve().parents[1] / "src" / "panomap"
# Method names that write the path given as their first argument.
WRITERS = {"savefig", "tofile", "write_triangle_mesh", "write_point_cloud", "export", "to_csv",
           "imwrite", "imsave", "save_file", "record"}
MODULE_SAVES = {"np", "numpy", "torch"}  # np.save / np.savez / torch.save(obj, path)
ALLOWED = {  # (file under src/panomap, innermost function, the write): why it is safe
    # called only as atomic_write(path, lambda tmp: _write_ply(tmp, ...)) / _write_pcd(tmp, ...)
    ("io/folder.py", "_write_ply", "PlyData(...).write"),
    ("io/folder.py", "_write_pcd", "write_point_cloud"),
    # write_recording opens its RecordingWriter on atomic_write's temp (same_name=True)
    ("io/bag_writer.py", "__init__", "open(..., 'wb')"),
    # np.save into the handle that _save_npy opened on the temp (no .npy appended)
    ("sim/gt_points.py", "_save_npy", "np.save"),
    # into an in-memory buffer; the PNG file itself goes through atomic_write
    ("viz/render.py", "save_png", "savefig"),
    # scratch body files (assembled into the final file by the atomic assemble_ply, then
    # deleted): created with O_EXCL | O_NOFOLLOW after unlinking any leftover, so a planted link
    # is replaced, never followed (test_security_tmp_links)
    ("io/atomic.py", "open_new", "os.open(..., O_CREAT/O_WRONLY)"),
    # the run lock: a file held open under flock whose content (a PID) is rewritten in place;
    # it is state of a live process, not an output, and a reader tolerates it empty
    ("runlock.py", "_open_lock", "os.open(..., O_CREAT/O_WRONLY)"),
}


def _is_tmp(node: ast.AST | None) -> bool:
    """``tmp``, ``str(tmp)``, ``f"{tmp}"``, ``tmp.with_suffix(...)``: the atomic temp path."""
    if node is None:
        return False
    return any(isinstance(n, ast.Name) and n.id == "tmp" for n in ast.walk(node))


def _write_target(call: ast.Call) -> tuple[str, ast.AST | None] | None:
    """(what, target) for a call that writes a file, else None."""
    f = call.func
    first = call.args[0] if call.args else None
    if isinstance(f, ast.Name) and f.id == "open":
        mode = call.args[1] if len(call.args) > 1 else next(
            (k.value for k in call.keywords if k.arg == "mode"), None)
        if isinstance(mode, ast.Constant) and isinstance(mode.value, str) and \
                set(mode.value) & set("wax+"):
            return f"open(..., {mode.value!r})", first
        return None
    if not isinstance(f, ast.Attribute):
        return None
    recv = f.value.id if isinstance(f.value, ast.Name) else None
    if recv == "os" and f.attr == "open" and len(call.args) > 1 and any(
            isinstance(n, ast.Attribute) and n.attr in ("O_CREAT", "O_WRONLY", "O_RDWR")
            for n in ast.walk(call.args[1])):
        return "os.open(..., O_CREAT/O_WRONLY)", first
    if f.attr == "open" and first is not None and isinstance(first, ast.Constant) and \
            isinstance(first.value, str) and set(first.value) & set("wax+"):
        return f"Path.open({first.value!r})", f.value  # the path is the receiver
    if f.attr in ("save", "savez", "savez_compressed") and recv in MODULE_SAVES:
        target = call.args[1] if recv == "torch" and len(call.args) > 1 else first
        return f"{recv}.{f.attr}", target
    if f.attr == "write" and isinstance(f.value, ast.Call) and \
            getattr(f.value.func, "id", "") == "PlyData":
        return "PlyData(...).write", first
    if f.attr == "dump" and recv == "json":
        return "json.dump", call.args[1] if len(call.args) > 1 else None
    if f.attr in ("write_text", "write_bytes"):
        return f.attr, f.value  # the path is the receiver
    if f.attr in WRITERS and call.args:
        # savefig(tmp), export(tmp), record(packets, str(tmp)): the temp among the arguments;
        # a call without arguments (our own objects' save()/export()) names no path here
        tmp_arg = next((a for a in call.args if _is_tmp(a)), first)
        return f.attr, tmp_arg
    return None


class _Scan(ast.NodeVisitor):
    """Each write call with its innermost enclosing function's name."""

    def __init__(self, rel: str) -> None:
        self.rel, self.stack, self.found = rel, ["<module>"], []

    def visit_FunctionDef(self, node) -> None:
        self.stack.append(node.name)
        self.generic_visit(node)
        self.stack.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Call(self, node: ast.Call) -> None:
        hit = _write_target(node)
        if hit is not None and not _is_tmp(hit[1]) and \
                (self.rel, self.stack[-1], hit[0]) not in ALLOWED:
            self.found.append(f"{self.rel}:{node.lineno} {self.stack[-1]}: {hit[0]}")
        self.generic_visit(node)


def direct_writers(root: Path = SRC) -> list[str]:
    found = []
    for path in sorted(root.rglob("*.py")):
        scan = _Scan(str(path.relative_to(root)))
        scan.visit(ast.parse(path.read_text(), str(path)))
        found += scan.found
    return found


def test_every_file_is_written_through_the_atomic_writer():
    assert direct_writers() == []


def test_the_writer_scan_catches_a_direct_write(tmp_path):
    # The scan must not pass vacuously: a module with the usual direct writes is caught, and
    # the same writes into the atomic writer's temp are not.
    (tmp_path / "bad.py").write_text(
        "import json, torch, numpy as np\n"
        "def f(path, fig, arr, doc, mesh):\n"
        "    path.write_text('x')\n"
        "    fig.savefig(path / 'a.png')\n"
        "    np.save(path / 'a.npy', arr)\n"
        "    torch.save(arr, path / 'a.pt')\n"
        "    with open(path / 'b.json', 'w') as fh:\n"
        "        json.dump(doc, fh)\n"
        "    with (path / 'c').open('wb') as fh:\n"
        "        fh.write(b'x')\n"
        "    mesh.export(path / 'm.ply')\n"
        "    os.open(path / 'd', os.O_WRONLY | os.O_CREAT)\n"
        "def ok(path, arr, fig):\n"
        "    atomic_write(path, lambda tmp: np.save(tmp, arr))\n"
        "    atomic_write(path, lambda tmp: fig.savefig(tmp, format='png'))\n"
        "    with open(path, 'rb') as fh:\n"
        "        fh.read()\n")
    found = direct_writers(tmp_path)
    assert all(" f: " in f for f in found), found
    assert sorted(f.split(": ", 1)[1] for f in found) == sorted(
        ["write_text", "savefig", "np.save", "torch.save", "open(..., 'w')", "json.dump",
         "Path.open('wb')", "export", "os.open(..., O_CREAT/O_WRONLY)"])


def test_bench_tables_only_on_a_fresh_folder_writes_its_figures(tmp_path):
    # Regression: with nothing finished, the log axes had no positive value and savefig raised
    # (a traceback from `bench paper --tables-only`); the figures now go through atomic_write.
    from panomap.bench.paper import run_paper_bench

    run_paper_bench(tmp_path / "b", quick=True, tables_only=True, progress=False)
    names = sorted(p.name for p in (tmp_path / "b").iterdir())
    assert names == ["bench.json", "table1.png", "table2.png", "table3.png", "table4.png",
                     "tables.csv", "tables.md"]
    assert (tmp_path / "b" / "table1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

"""Property tests of the files that later stages and other people read back from a run folder:
the scene and panoptic mesh PLYs (as `eval` and the viewer read them), the tile index
``tiles.json`` of a tiled run, and ``run.json`` (its structure, not only its bytes). Each input
must read or give one PanomapError sentence naming the file (exit 2 from the CLI)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from fuzz_helpers import FUZZ, JSON, copied_run, mutate, reads_or_names
from hypothesis import given
from hypothesis import strategies as st

from panomap.config import EvalConfig
from panomap.errors import PanomapError

# ---- meshes ------------------------------------------------------------------------------------

CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
CUBE_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
HEADER_EDITS = ["element vertex 8", "element vertex 99999999999", "element vertex -1",
                "element face 12", "element face 4000000000", "element face 0",
                "format ascii 1.0", "format binary_big_endian 1.0", "property uchar red",
                "property double x", "property list uint int vertex_indices",
                "property list uchar uint vertex_indices", "element vertex 9"]


def _valid_mesh(path: Path, kind: str) -> bytes:
    from panomap.instance.panoptic import PanopticMesh, write_panoptic_ply
    from panomap.mesh.ply import write_semantic_ply

    sem = np.arange(8) % 3
    if kind == "scene":
        write_semantic_ply(path, CUBE_V, CUBE_F, np.full((8, 3), 128, np.uint8), sem)
    else:
        write_panoptic_ply(path, PanopticMesh(CUBE_V.astype(np.float64), CUBE_F,
                                              np.arange(12) % 4, np.r_[np.zeros(6), [5] * 6]
                                              .astype(np.int64)))
    return path.read_bytes()


def _mutated_mesh(data, path: Path, kind: str) -> None:
    raw = _valid_mesh(path, kind)
    how = data.draw(st.sampled_from(["bytes", "header", "both"]))
    if how in ("header", "both"):  # one header line replaced: counts, types, formats
        head, sep, body = raw.partition(b"end_header\n")
        lines = head.decode("ascii").splitlines()
        i = data.draw(st.integers(0, len(lines) - 1))
        lines[i] = data.draw(st.sampled_from(HEADER_EDITS) | st.text(max_size=20))
        raw = "\n".join(lines).encode("utf-8", "replace") + b"\n" + sep + body
    if how in ("bytes", "both"):
        raw = mutate(raw, data.draw)
    path.write_bytes(raw)


def _evaluate_mesh(path: Path) -> dict:
    """What `panomap eval` does with the mesh: read it, then both reconstruction protocols."""
    from panomap.eval.evaluate import evaluate_map
    from panomap.mesh.ply import read_semantic_ply

    mesh = read_semantic_ply(path)
    gt = np.random.default_rng(0).uniform(0, 1, (300, 3))
    cfg = EvalConfig(num_sample_points=300, miou_max_points=100)
    return evaluate_map(mesh["vertices"], mesh["faces"], gt, np.zeros(300, np.int64), None,
                        cfg, {}, "none")


@pytest.fixture(scope="module")
def viewer_run_dir(tmp_path_factory) -> Path:
    """A run folder holding only its config (what the viewer needs besides the meshes)."""
    from panomap.config import load_config
    from panomap.run import Run

    run = Run.create(tmp_path_factory.mktemp("fuzz_view") / "run", load_config("cpu"),
                     latest=False)
    return run.root


@FUZZ
@given(st.data())
def test_scene_mesh_as_eval_and_the_viewer_read_it(viewer_run_dir, data):
    from panomap.run.view import run_scene

    with copied_run(viewer_run_dir) as run:
        path = run / "mesh" / "scene.ply"
        path.parent.mkdir()
        _mutated_mesh(data, path, "scene")
        out = reads_or_names(lambda: _evaluate_mesh(path), path)
        if out is not None and out["paper"] is not None:
            assert 0.0 <= out["paper"]["fscore"] <= 1.0
        reads_or_names(lambda: run_scene(run, replay=False), path)


@FUZZ
@given(st.data())
def test_panoptic_mesh_as_the_viewer_reads_it(viewer_run_dir, data):
    from panomap.run.view import run_scene

    with copied_run(viewer_run_dir) as run:
        (run / "mesh").mkdir()
        _valid_mesh(run / "mesh" / "scene.ply", "scene")
        (run / "instances").mkdir()
        (run / "instances" / "instances.json").write_text(json.dumps(
            {"prior": "p", "cars": [{"instance_id": 5, "num_points": 100, "fit_loss": 0.01}]}))
        path = run / "mesh" / "panoptic.ply"
        _mutated_mesh(data, path, "panoptic")
        reads_or_names(lambda: run_scene(run, replay=False), path)


# ---- tiles.json --------------------------------------------------------------------------------

TILE_PATHS = ["tiles/x0_y0", "tiles/x1_y0", "../../x0_y0", "/etc", "tiles/../..", "link/x0_y0",
              "", ".", "tiles/x0_y0/../../.."]
TILE_IDS = ["x0_y0", "x1_y0", "x-1_y0", "x_y", "xa_yb", "x0", "", "x99999999999999999999_y0",
            "../x0_y0"]


@pytest.fixture(scope="module")
def tiled_run(street_run, tmp_path_factory) -> Path:
    """A tiled run folder with one trained tile (a real scene model) and one pending tile."""
    from panomap.tiles.index import TileEntry, TileIndex, write_index

    root = tmp_path_factory.mktemp("fuzz_tiles") / "run"
    src = street_run / "scene_model.safetensors"
    (root / "tiles" / "x0_y0").mkdir(parents=True)
    shutil.copy(src, root / "tiles" / "x0_y0" / "scene_model.safetensors")
    index = TileIndex(
        grid={"size_m": 40.0, "overlap_m": 4.0, "origin_m": [0.0, -20.0]},
        data={"root": str(root / "no_data"), "sequence": "00", "dataloader": "kitti"},
        storage="tiles",
        tiles={"x0_y0": TileEntry(core_min_m=(0, -20), core_max_m=(40, 20), box_min_m=(-4, -24, -3),
                                  box_max_m=(44, 24, 10), z_range_m=(-3, 10), points=1000,
                                  core_points=900, keyframes=[0, 2], trained_keyframes=2,
                                  dir="tiles/x0_y0"),
               "x1_y0": TileEntry(core_min_m=(40, -20), core_max_m=(80, 20), z_range_m=(-3, 10),
                                  keyframes=[4], dir="tiles/x1_y0")})
    write_index(root, index)
    return root


def _retree_json(doc, draw):
    """Replace one node of a JSON document with arbitrary JSON or a path/id from the lists."""
    node, keys = doc, []
    while isinstance(node, dict | list) and node and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(node) if isinstance(node, dict) else
                                   range(len(node))))
        keys.append(key)
        node = node[key]
    value = draw(JSON | st.sampled_from(TILE_PATHS + TILE_IDS) | st.sampled_from(
        [float("nan"), float("inf"), -1, 0, 10**20, [], {}, [1e308, -1e308]]))
    if not keys:
        return value
    target = doc
    for key in keys[:-1]:
        target = target[key]
    if isinstance(target, dict) and draw(st.booleans()):  # rename the key instead
        target[draw(st.sampled_from(TILE_IDS + ["dir", "bogus"]))] = target.pop(keys[-1])
    else:
        target[keys[-1]] = value
    return doc


@FUZZ
@given(st.data())
def test_tile_index(tiled_run, data):
    from panomap.scene import SceneMap
    from panomap.tiles.index import read_index

    with copied_run(tiled_run) as run:
        (run / "link").symlink_to(run.parent)  # a link out of the run folder
        path = run / "tiles.json"
        raw = path.read_bytes()
        if data.draw(st.booleans()):
            raw = json.dumps(_retree_json(json.loads(raw), data.draw)).encode()
        if data.draw(st.booleans()):
            raw = mutate(raw, data.draw)
        path.write_bytes(raw)
        index = reads_or_names(lambda: read_index(run), path)
        if index is not None:
            for tid in index.tiles:  # every tile folder stays where the index's storage says
                tile = index.tile_dir(run, tid).resolve()
                assert tile.parent == (run / index.storage).resolve(), (tid, tile)
            pending = index.pending(1)
            assert all(t in index.tiles for t in pending)
        # Loading, then a query (tiles load lazily, so a bad tile folder shows up there).
        sdf = reads_or_names(lambda: SceneMap.load(run).sdf(np.array([[1.0, 0.0, 0.5]])), path)
        assert sdf is None or sdf.shape == (1,)


# ---- run.json ----------------------------------------------------------------------------------

@FUZZ
@given(st.data())
def test_run_json_structure(viewer_run_dir, tiny_city, data):
    from panomap.run import Run
    from panomap.run.folder import _READER_OPTIONS

    doc = {"data": str(tiny_city), "sequence": "00", "dataloader": "kitti"}
    for key in data.draw(st.lists(st.sampled_from(["data", "sequence", "dataloader", "options",
                                                   "extra"]), max_size=3)):
        doc[key] = data.draw(JSON | st.sampled_from(
            ["", "..", "/etc", "../../..", "\x00", "kitti", "folder", "rosbag", "bogus", "99",
             str(tiny_city / "sequences"), {k: "x" for k in _READER_OPTIONS},
             {"__import__": "os"}]))
    with copied_run(viewer_run_dir) as run:
        path = run / "run.json"
        path.write_text(json.dumps(doc))
        dataset = reads_or_dataset(lambda: Run.open(run).dataset(), path, doc)
        if dataset is not None:
            assert len(dataset) >= 1


def reads_or_dataset(read, path: Path, doc: dict):
    """``reads_or_names`` for run.json, whose error may name the dataset it points at instead."""
    try:
        return reads_or_names(read, path)
    except AssertionError as err:
        if "does not name" not in str(err):
            raise
        named = [str(v) for v in doc.values() if isinstance(v, str) and v]
        try:
            read()
        except PanomapError as e:
            assert any(n in str(e) for n in named), f"names neither run.json nor its data: {e}"
            assert "\n" not in str(e).strip()
        return None

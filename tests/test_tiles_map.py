"""A two-tile map of the tiny city: the index, a seamless field across the border, `mesh` and
`eval` unchanged, and scans that arrive later updating their tiles."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import BORDER_TILES, cli, tiled_config

from panomap.scene import MapQuery
from panomap.tiles.index import read_index
from panomap.tiles.load import load_map


@pytest.fixture(scope="module")
def two_tiles(tiny_city, tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("two_tiles")
    run = tmp / "run"
    cli("map", tiny_city, "--config", tiled_config(tmp / "fast.yaml"), "--tiles", "40",
        "--out", run, "-q")
    return run


def test_the_index_describes_two_trained_tiles(two_tiles):
    index = read_index(two_tiles)
    live = {t: e for t, e in index.tiles.items() if e.trained_keyframes}
    assert set(live) == set(BORDER_TILES)
    for tid, e in live.items():
        assert e.done and e.keyframes == [0, 3, 6, 9]
        assert (index.tile_dir(two_tiles, tid) / "scene_model.safetensors").is_file()
        assert e.box_max_m[0] - e.box_min_m[0] == 40 + 2 * 10  # core + overlap on both sides
    assert index.tiles["x0_y0"].core_min_m == (0.0, -20.0)
    assert index.grid == {"size_m": 40.0, "overlap_m": 10.0, "origin_m": [0.0, -20.0]}
    summary = json.loads((two_tiles / "map_summary.json").read_text())
    assert summary["tiles"] == 2 and summary["tiles_trained"] == 2


def _steps_along_lines(field, blend_m: float):
    """Largest SDF step between samples 5 cm apart along x-lines that cross the border x = 0:
    inside the blend band |x| < blend_m, and in the tile interiors beyond it."""
    h = 0.05
    x = np.arange(-20.0, 20.0 + h / 2, h)
    mid = (x[1:] + x[:-1]) / 2
    band, interior = [], []
    for y in (-15.0, -5.0, 0.0, 4.0, 7.0, 10.0, 15.0):
        for z in (-0.5, 0.5, 1.5, 3.0):
            p = np.stack([x, np.full_like(x, y), np.full_like(x, z)], 1)
            d = np.abs(np.diff(field(p)))
            band.append(d[np.abs(mid) < blend_m].max())
            interior.append(d[np.abs(mid) >= blend_m].max())
    return max(band), max(interior)


def test_the_sdf_is_continuous_across_the_tile_border(two_tiles):
    m = load_map(two_tiles)
    assert isinstance(m, MapQuery)
    a, b = (m.tile(t) for t in BORDER_TILES)
    band, interior = _steps_along_lines(m.sdf, m.grid.blend_m)
    assert band <= interior, (band, interior)

    def hard_switch(p):  # each point from the tile whose core holds it: what blending avoids
        return np.where(p[:, 0] < 0, a.sdf(p), b.sdf(p))

    seam, _ = _steps_along_lines(hard_switch, m.grid.blend_m)
    assert seam > interior  # the two tiles do disagree at the border: the test can fail


def test_queries_deep_in_a_tile_are_that_tiles_own(two_tiles):
    m = load_map(two_tiles)
    assert isinstance(m, MapQuery)
    p = np.array([[-15.0, 5.0, 0.5], [-12.0, -8.0, 1.0]])
    tile = m.tile("x-1_y0")
    assert np.allclose(m.sdf(p), tile.sdf(p), atol=1e-6)
    assert np.allclose(m.semantic_probs(p), tile.semantic_probs(p), atol=1e-5)
    probs = m.semantic_probs(np.array([[0.5, 5.0, 0.5], [-2.0, 0.0, 0.0]]))
    assert np.allclose(probs.sum(axis=1), 1.0, atol=1e-5)
    xyz, _ = m.map_points()
    assert len(xyz) == sum(  # the overlaps' points are each tile's own once, not twice
        int(np.all((t.map_points()[0][:, :2] >= lo) & (t.map_points()[0][:, :2] < hi),
                   axis=1).sum())
        for t, (lo, hi) in ((m.tile(tid), m.grid.core(*m._ij[tid])) for tid in BORDER_TILES))


def test_mesh_and_eval_work_on_a_tiled_run_unchanged(two_tiles, tiny_city):
    cli("mesh", two_tiles)
    cli("eval", two_tiles, "--gt", tiny_city / "ground_truth")
    metrics = json.loads((two_tiles / "metrics.json").read_text())
    assert metrics["paper"]["fscore"] > 0.5  # a real surface from the blended field
    m = load_map(two_tiles)
    assert isinstance(m, MapQuery)
    mem = metrics["memory"]
    assert mem["tiles"] == 2 and mem["model_bytes"] == m.model_bytes
    assert m.model_bytes == 2 * m.tile("x0_y0").model_bytes and mem["map_points"] > 0


def test_scans_arriving_later_update_their_tiles(tiny_city, tmp_path):
    cfg = tiled_config(tmp_path / "fast.yaml", train={"final_iterations": 20})
    run = tmp_path / "run"
    cli("map", tiny_city, "--config", cfg, "--tiles", "40", "--out", run, "--max-scans", "4",
        "-q")
    first = read_index(run)
    assert [first.tiles[t].keyframes for t in BORDER_TILES] == [[0, 3], [0, 3]]
    cli("map", tiny_city, "--out", run, "--resume", "--max-scans", "10", "-q")
    index = read_index(run)
    s = json.loads((run / "map_summary.json").read_text())
    assert s["keyframes_new"] == 2 and s["tiles_trained"] == 2
    for tid in BORDER_TILES:
        assert index.tiles[tid].keyframes == [0, 3, 6, 9] and index.tiles[tid].done
        # The update continued the tile's model from keyframe 2, it did not start again.
        assert s["per_tile"][tid]["resumed_at_keyframe"] == 2
        assert s["per_tile"][tid]["keyframes_seen"] == 4
    assert index.tiles["x0_y0"].box_min_m == first.tiles["x0_y0"].box_min_m  # same model box
    # Nothing new arrived: a second resume trains nothing.
    cli("map", tiny_city, "--out", run, "--resume", "-q")
    s = json.loads((run / "map_summary.json").read_text())
    assert s["tiles_trained"] == 0 and s["keyframes_new"] == 0

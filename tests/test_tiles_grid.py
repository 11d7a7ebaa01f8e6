"""The tile grid: routing, boxes and partition-of-unity weights (pure numpy, no training)."""

from __future__ import annotations

import numpy as np

from panomap.tiles.grid import TileGrid, parse_tile_id, tile_id
from panomap.tiles.survey import scan_tiles


def test_weights_of_a_full_grid_sum_to_one_and_vanish_past_the_blend_band():
    g = TileGrid(size_m=40.0, overlap_m=10.0, origin_m=(5.0, -3.0))
    xy = np.random.default_rng(0).uniform(-100, 100, (20_000, 2))
    w = np.stack([g.weight(xy, i, j) for i in range(-4, 4) for j in range(-4, 4)])
    assert np.allclose(w.sum(axis=0), 1.0)
    # Tile (0, 0) has full weight deep inside its core and none beyond half the overlap.
    lo, hi = g.core(0, 0)
    assert np.allclose(g.weight(np.array([[lo[0] + 20, lo[1] + 20]]), 0, 0), 1.0)
    assert g.weight(np.array([[hi[0] + 5.01, lo[1] + 20]]), 0, 0)[0] == 0.0
    assert 0.0 < g.weight(np.array([[hi[0] + 4.9, lo[1] + 20]]), 0, 0)[0] < 0.01


def test_weights_are_smooth_across_a_border():
    g = TileGrid(size_m=40.0, overlap_m=10.0)
    x = np.linspace(30, 50, 20_001)
    xy = np.stack([x, np.full_like(x, 20.0)], 1)
    w = g.weight(xy, 0, 0)
    step = np.abs(np.diff(w)).max()
    # The smoothstep's steepest slope is 1.5 / (2 b) per metre, b = 5 m.
    assert step <= 1.5 / 10 * (x[1] - x[0]) * 1.001
    assert w[0] == 1.0 and w[-1] == 0.0


def test_points_touch_the_tiles_whose_grown_core_holds_them():
    g = TileGrid(size_m=40.0, overlap_m=10.0)
    pts = np.array([[20.0, 20.0], [38.0, 20.0], [38.0, 38.0], [-1.0, 20.0]])
    codes = g.tiles_touching(pts, 10.0)
    got = [sorted(tile_id(*map(int, g.decode(c))) for c in row if c >= 0) for row in codes]
    assert got[0] == ["x0_y0"]
    assert got[1] == ["x0_y0", "x1_y0"]
    assert got[2] == ["x0_y0", "x0_y1", "x1_y0", "x1_y1"]
    assert got[3] == ["x-1_y0", "x0_y0"]
    assert parse_tile_id("x-1_y12") == (-1, 12)


def test_a_scan_trains_only_the_tiles_with_enough_returns():
    g = TileGrid(size_m=40.0, overlap_m=10.0)
    rng = np.random.default_rng(1)
    core = np.c_[rng.uniform(11, 29, (500, 2)), rng.uniform(0, 3, 500)]  # only x0_y0 box
    edge = np.c_[rng.uniform(41, 49, (50, 1)), rng.uniform(11, 29, (50, 1)), np.zeros(50)]
    found = scan_tiles(np.vstack([core, edge]), g, min_points=100)
    assert set(found) == {"x0_y0"}  # x1_y0 got 50 returns, fewer than 100
    n_box, n_core, z0, z1 = found["x0_y0"]
    assert n_box == 550 and n_core == 500 and 0 <= z0 < z1 <= 3

"""The ground of one rectangle of the city as a labelled mesh: road, lane markings, parking,
sidewalks with vertical curbs, and rippled terrain.

The rectangle is cut on a non-uniform grid whose lines include every zone and marking edge, so
that labels change exactly at curbs and lines. Each cell owns its four corners (heights come from
continuous functions, so equal-zone neighbours meet without cracks) and a vertical wall is added
wherever two neighbouring cells stand at different heights: that is the curb.
"""

from __future__ import annotations

import numpy as np

from panomap.sim.geometry import LabelledMesh
from panomap.sim.roads import (
    BLOCK,
    CURB_M,
    DASH_M,
    DASH_PERIOD_M,
    EDGE_LINE,
    LANE_W,
    MARK_HALF_W,
    PARK_OUTER,
    ROAD,
    WALK,
    WALK_OUTER,
    RoadNetwork,
)

LABEL_OF_ZONE = np.array([40, 44, 48, 72], np.uint16)
LANE_MARKING = 60
_EDGES = (LANE_W, PARK_OUTER, WALK_OUTER, MARK_HALF_W, *EDGE_LINE)


def _breaks(lo: float, hi: float, roads: np.ndarray, cell: float) -> np.ndarray:
    cuts = [lo, hi]
    for r in roads:
        cuts += [r + s * e for e in _EDGES for s in (-1.0, 1.0)]
    k0, k1 = np.floor(lo / DASH_PERIOD_M), np.ceil(hi / DASH_PERIOD_M)
    dashes = np.arange(k0, k1 + 1) * DASH_PERIOD_M
    cuts += list(dashes) + list(dashes + DASH_M)
    cuts = np.unique(np.clip(cuts, lo, hi))
    out = [cuts[:1]]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b - a < 1e-4:
            continue
        n = int(np.ceil((b - a) / cell - 1e-9))
        out.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(out)


def _markings(off: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Cells on a centre dash or an edge line of the road that ``off`` is measured across."""
    d = np.abs(off)
    dash = np.mod(along, DASH_PERIOD_M) < DASH_M
    return ((d < MARK_HALF_W) & dash) | ((d > EDGE_LINE[0]) & (d < EDGE_LINE[1]))


def cell_labels(net: RoadNetwork, xc: np.ndarray, yc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raw label and zone of every cell of the grid of centres ``xc`` x ``yc`` (nx, ny)."""
    ox, oy = net.offset_x(xc)[:, None], net.offset_y(yc)[None, :]
    zx, zy = net.zone_of(ox), net.zone_of(oy)
    zone = net.combined_zone(zx, zy)
    label = LABEL_OF_ZONE[zone]
    mark = ((zx == ROAD) & (zy == BLOCK) & _markings(ox, yc[None, :])) | (
        (zy == ROAD) & (zx == BLOCK) & _markings(oy, xc[:, None]))
    return np.where(mark, LANE_MARKING, label).astype(np.uint16), zone


def ground_mesh(net: RoadNetwork, x0: float, x1: float, y0: float, y1: float, cell: float
                ) -> LabelledMesh:
    xs = _breaks(x0, x1, net.x_roads, cell)
    ys = _breaks(y0, y1, net.y_roads, cell)
    label, zone = cell_labels(net, 0.5 * (xs[:-1] + xs[1:]), 0.5 * (ys[:-1] + ys[1:]))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    h = net.road_height(gx, gy)
    ripple = net.terrain_ripple(gx, gy)
    raise_ = np.where(zone >= WALK, CURB_M, 0.0)
    rough = (zone == BLOCK).astype(float)

    # Corner heights of every cell, in the order (0,0), (1,0), (1,1), (0,1).
    di, dj = np.array([0, 1, 1, 0]), np.array([0, 0, 1, 1])
    nx, ny = label.shape
    ii = np.arange(nx)[:, None, None] + di
    jj = np.arange(ny)[None, :, None] + dj
    z = h[ii, jj] + raise_[..., None] + rough[..., None] * ripple[ii, jj]
    verts = np.stack([np.broadcast_to(xs[ii], z.shape), np.broadcast_to(ys[jj], z.shape), z], -1)
    q = np.arange(nx * ny)[:, None] * 4
    faces = np.concatenate([q + [0, 1, 2], q + [0, 2, 3]])
    flat = LabelledMesh(verts.reshape(-1, 3), faces.astype(np.int32),
                        np.tile(label.reshape(-1), 2), np.zeros(2 * nx * ny, np.uint16))
    walls = [_walls(z, xs, ys, label, axis) for axis in (0, 1)]
    return LabelledMesh.concat([flat, *walls])


def _walls(z: np.ndarray, xs: np.ndarray, ys: np.ndarray, label: np.ndarray, axis: int
           ) -> LabelledMesh:
    """Vertical quads between neighbours along ``axis`` whose shared edge heights differ."""
    if axis == 0:  # cell (i, j) against (i+1, j): shared edge = corners 1,2 of A and 0,3 of B
        za, zb = z[:-1, :, [1, 2]], z[1:, :, [0, 3]]
        la, lb = label[:-1], label[1:]
        i, j = np.nonzero(np.abs(za - zb).max(-1) > 1e-6)
        p0 = np.stack([xs[i + 1], ys[j]], 1)
        p1 = np.stack([xs[i + 1], ys[j + 1]], 1)
    else:  # cell (i, j) against (i, j+1): corners 3,2 of A and 0,1 of B
        za, zb = z[:, :-1, [3, 2]], z[:, 1:, [0, 1]]
        la, lb = label[:, :-1], label[:, 1:]
        i, j = np.nonzero(np.abs(za - zb).max(-1) > 1e-6)
        p0 = np.stack([xs[i], ys[j + 1]], 1)
        p1 = np.stack([xs[i + 1], ys[j + 1]], 1)
    if len(i) == 0:
        return LabelledMesh.empty()
    a, b = za[i, j], zb[i, j]
    verts = np.stack([np.c_[p0, a[:, 0]], np.c_[p1, a[:, 1]], np.c_[p1, b[:, 1]],
                      np.c_[p0, b[:, 0]]], 1).reshape(-1, 3)
    q = np.arange(len(i))[:, None] * 4
    faces = np.concatenate([q + [0, 1, 2], q + [0, 2, 3]])
    higher = np.where(a.sum(1) >= b.sum(1), la[i, j], lb[i, j])
    return LabelledMesh(verts, faces.astype(np.int32), np.tile(higher, 2),
                        np.zeros(2 * len(i), np.uint16))

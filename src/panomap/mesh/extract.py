"""Marching cubes over the paper's grid, dense or coarse-to-fine, in bounded-memory tiles.

The grid is cut into x/y tiles that share one node row, so memory depends on the tile size and
not on the scene or the resolution. In a tile, coarse-to-fine evaluates the field on a lattice
``coarse_factor`` times coarser than the target, then halves the step level by level, keeping only
cells that can hold the zero level: a sign change across the cell's corners, or all corners
within ``safety`` x the cell diagonal and the cell centre within ``safety`` x half the diagonal
of zero (a surface point inside the cell is no farther than that from them, so a 1-Lipschitz SDF
cannot exceed these values there). At the finest level only sign changes remain, which is
exactly the set of cells that marching cubes turns into triangles. Their corner values are the
same numbers dense querying gives, so both modes give the same surface; coarse-to-fine just never
queries the empty space.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from panomap.device import compute_threads
from panomap.mesh.grid import Grid

SdfFn = Callable[[np.ndarray], np.ndarray]

_CORNERS = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


@dataclass
class MeshResult:
    vertices: np.ndarray  # (V, 3) float64 world metres
    faces: np.ndarray  # (F, 3) int64
    num_queries: int
    seconds: float


class _Field:
    """Chunked, counted queries of ``sdf_fn``."""

    def __init__(self, sdf_fn: SdfFn, chunk: int) -> None:
        self.sdf_fn, self.chunk, self.count = sdf_fn, int(chunk), 0

    def __call__(self, xyz: np.ndarray) -> np.ndarray:
        out = np.empty(len(xyz), dtype=np.float32)
        for s in range(0, len(xyz), self.chunk):
            part = np.asarray(self.sdf_fn(xyz[s:s + self.chunk]), dtype=np.float32).reshape(-1)
            out[s:s + self.chunk] = part
        self.count += len(xyz)
        return out


class _Tile:
    """One x/y tile: a node volume at full resolution in which unqueried nodes are NaN."""

    def __init__(self, grid: Grid, start: np.ndarray, cells: np.ndarray, pad_to: int) -> None:
        self.grid, self.start, self.cells = grid, start, cells  # cells: real cells per axis
        padded = -(-cells // pad_to) * pad_to
        self.values = np.full(tuple(padded + 1), np.nan, dtype=np.float32)
        # Nodes are addressed by flat index into the C-ordered volume: one take instead of
        # three-array fancy indexing, which was the mesher's largest Python-side cost.
        self.flat = self.values.reshape(-1)
        self.node_strides = np.array(self.values.strides, dtype=np.int64) // 4
        self.corner_offsets = _CORNERS @ self.node_strides  # (8,) for a cell of one node

    def fill(self, field: _Field, ijk: np.ndarray) -> None:
        """Query the nodes ``ijk`` (local indices) that are not known yet."""
        flat = ijk @ self.node_strides
        todo = np.isnan(self.flat[flat])
        if np.any(todo):
            g = ijk[todo] + self.start
            self.flat[flat[todo]] = field(self.grid.nodes(*g.T))

    def corner_values(self, cells: np.ndarray, step: int) -> np.ndarray:
        """(C, 8) values at the corners of cells (origins in nodes, size ``step`` nodes)."""
        base = cells @ self.node_strides
        return self.flat[base[:, None] + step * self.corner_offsets[None]]


def _active(vals: np.ndarray, centre: np.ndarray | None, diag_m: float, safety: float
            ) -> np.ndarray:
    """Cells that may hold the zero level: a sign change, or (for a metric SDF) every corner
    within the diagonal and the centre within half of it of the surface."""
    crossing = (vals.min(axis=1) <= 0) & (vals.max(axis=1) >= 0)
    if centre is None:
        return crossing
    near = (np.abs(vals).max(axis=1) <= safety * diag_m) & (np.abs(centre) <= safety * diag_m / 2)
    return crossing | near


def _unique_nodes(nodes: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Distinct rows of ``nodes``; a boolean volume is much faster than np.unique(axis=0)."""
    seen = np.zeros(shape, dtype=bool)
    seen[nodes[:, 0], nodes[:, 1], nodes[:, 2]] = True
    return np.stack(np.unravel_index(np.flatnonzero(seen), shape), axis=1)


def _lattice(n: np.ndarray, step: int) -> np.ndarray:
    """All cell origins (or nodes) 0, step, ... < n along each axis, as (K, 3)."""
    axes = [np.arange(0, int(m), step) for m in n]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _cell_centres(tile: _Tile, cells: np.ndarray, step: int) -> np.ndarray:
    return tile.grid.nodes(*(cells + tile.start + step / 2).T)


def _near_map(tile: _Tile, cells: np.ndarray, step: int, mask, near: np.ndarray | None = None):
    """Cells (of ``step`` nodes) whose centre is near the map, and a map point for each.

    A cell of size ``step`` gets the slack of ``step`` fine half-diagonals: a fine cell inside
    lies within (step - 1) of them from this centre and is kept within one of slack, so the cell
    is kept whenever any of its fine cells would be. ``near`` holds, per cell, a map point found
    for its parent (-1 or None: none). Its distance bounds the cell's own distance to the map
    from above, so where it is already short enough the k-d tree is skipped; only the rest is
    looked up. Returns the kept cells and their points.
    """
    if near is None:
        near = np.full(len(cells), -1)
    if mask is None or len(cells) == 0:
        return cells, near
    slack = step * tile.grid.step_m * np.sqrt(3) / 2
    centres = _cell_centres(tile, cells, step)
    if not hasattr(mask, "tree"):  # any other mask callable: look every cell up
        keep = mask(centres, slack)
        return cells[keep], near[keep]
    r = mask.distance_m + slack
    pts = mask.tree.data
    bound = np.where(near >= 0, np.linalg.norm(centres - pts[np.maximum(near, 0)], axis=1),
                     np.inf)
    todo = ~(bound + 1e-6 < r)
    near = near.copy()
    if np.any(todo):
        d, i = mask.tree.query(centres[todo], k=1, distance_upper_bound=r,
                               workers=compute_threads())
        near[todo] = np.where(np.isfinite(d), i, -1)  # MapMask's test: a point within r
    keep = ~todo | (near >= 0)
    return cells[keep], near[keep]


def _fine_cells(tile: _Tile, field: _Field, coarse_factor: int, safety: float,
                mask=None) -> np.ndarray:
    """Origins of the full-resolution cells that may hold the surface (coarse-to-fine)."""
    step = coarse_factor
    cells, near = _lattice(np.array(tile.values.shape) - 1, step), None
    while True:
        cells, near = _near_map(tile, cells, step, mask, near)
        if len(cells) == 0:
            return cells
        corners = (cells[:, None, :] + step * _CORNERS[None]).reshape(-1, 3)
        centres = cells + step // 2 if step > 1 else None
        todo = corners if centres is None else np.vstack([corners, centres])
        tile.fill(field, _unique_nodes(todo, tile.values.shape))
        centre_vals = None if centres is None else tile.values[tuple(centres.T)]
        keep = _active(tile.corner_values(cells, step), centre_vals,
                       tile.grid.step_m * step * np.sqrt(3), safety)
        cells, near = cells[keep], near[keep]
        if step == 1 or len(cells) == 0:
            return cells
        step //= 2
        cells = (cells[:, None, :] + step * _CORNERS[None]).reshape(-1, 3)
        near = np.repeat(near, 8)


def _tile_mesh(tile: _Tile, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes on the tile's real cells listed in ``cells`` (local vertex indices)."""
    from skimage.measure import marching_cubes

    n = tile.cells
    cells = cells[np.all(cells < n, axis=1)]
    if len(cells) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    vol = tile.values[: n[0] + 1, : n[1] + 1, : n[2] + 1]
    # skimage tests a cell's mask at its far corner (i+1, j+1, k+1); checked in test_mesh_extract.
    mask = np.zeros(vol.shape, dtype=bool)
    mask[cells[:, 0] + 1, cells[:, 1] + 1, cells[:, 2] + 1] = True
    vol = np.where(np.isnan(vol), np.float32(1e3), vol)
    corners = tile.corner_values(cells, 1)
    if not np.any((corners.min(axis=1) < 0) & (corners.max(axis=1) >= 0)):
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    verts, faces, _, _ = marching_cubes(vol, level=0.0, mask=mask, allow_degenerate=False)
    return verts, faces


def _maybe_shared(verts: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Vertices that may have an exact copy: on the tile's x/y border (the neighbour tile has
    one) or on a node (a node whose value is exactly 0 is a vertex of every edge it ends)."""
    off = np.abs(verts - np.round(verts)) < 1e-3  # float32 vertices: a margin, not equality
    border = np.any(off[:, :2] & ((verts[:, :2] < 0.5) | (verts[:, :2] > cells[:2] - 0.5)), axis=1)
    return border | np.all(off, axis=1)


def weld(vertices: np.ndarray, faces: np.ndarray, shared: np.ndarray | None = None
         ) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices shared by neighbouring tiles and drop the triangles that collapse: the
    welded (vertices, faces). Plain arrays, not a trimesh.Trimesh: importing trimesh cost
    `mesh` about a second of CPU for a container (benchmarks/speed.py times `mesh`).

    A vertex on a tile border is computed from the same two node values in both tiles, so the
    copies agree to rounding (compared at 1e-8 m, as trimesh does) and only the ``shared`` ones
    (default: all) need comparing. Nodes
    whose value is exactly 0 give zero-area triangles that only collapse once the copies of
    their vertex are merged, so such faces are removed after welding.
    """
    idx = np.arange(len(vertices)) if shared is None else np.flatnonzero(shared)
    remap = np.arange(len(vertices))
    if len(idx):
        # Rows as 24-byte keys: np.unique on one void column is ~3x faster than axis=0
        # (benchmarks/speed.py times `mesh`); + 0.0 turns -0.0 into 0.0, which bytes would not
        # equate.
        rows = np.ascontiguousarray(np.round(vertices[idx], 8) + 0.0, dtype=np.float64)
        _, first, inverse = np.unique(rows.view(np.dtype((np.void, 24))).reshape(-1),
                                      return_index=True, return_inverse=True)
        remap[idx] = idx[first][inverse.reshape(-1)]
    f = remap[faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    used = np.zeros(len(vertices), dtype=bool)
    used[f.reshape(-1)] = True
    new_index = np.cumsum(used) - 1
    return vertices[used], new_index[f].astype(np.int64, copy=False)


def extract_mesh(sdf_fn: SdfFn, grid: Grid, coarse_to_fine: bool = True,
                 coarse_factor: int = 8, safety: float = 1.5, chunk: int = 262_144,
                 tile_cells: int = 128, progress: bool = True, mask=None) -> MeshResult:
    """The zero level set of ``sdf_fn`` on ``grid`` as a welded triangle mesh in world metres.

    ``mask`` (a :class:`panomap.mesh.mask.MapMask` or None) limits both modes to the same cells.
    """
    from tqdm import tqdm

    if coarse_factor < 1 or coarse_factor & (coarse_factor - 1):
        raise ValueError(f"coarse_factor must be a power of two, not {coarse_factor}")
    field = _Field(sdf_fn, chunk)
    t0 = time.perf_counter()
    total = np.array(grid.shape) - 1
    tile_cells = -(-tile_cells // coarse_factor) * coarse_factor
    starts = _lattice(np.array([total[0], total[1], 1]), tile_cells)
    all_v, all_f, all_shared, offset = [], [], [], 0
    for s in tqdm(starts, desc="mesh tiles", disable=not progress, leave=False):
        start = np.array([s[0], s[1], 0])
        cells = np.minimum(tile_cells, total - start)
        cells[2] = total[2]
        tile = _Tile(grid, start, cells, coarse_factor if coarse_to_fine else 1)
        if coarse_to_fine:
            fine = _fine_cells(tile, field, coarse_factor, safety, mask)
        else:
            fine = _near_map(tile, _lattice(cells, 1), 1, mask)[0]
            tile.fill(field, _lattice(cells + 1, 1))
        verts, faces = _tile_mesh(tile, fine)
        if len(faces):
            all_v.append(grid.origin_m + (verts + start) * grid.step_m)
            all_f.append(faces + offset)
            all_shared.append(_maybe_shared(verts, cells))
            offset += len(verts)
    if not all_f:
        return MeshResult(np.zeros((0, 3)), np.zeros((0, 3), np.int64), field.count,
                          time.perf_counter() - t0)
    vertices, faces = weld(np.concatenate(all_v), np.concatenate(all_f),
                           np.concatenate(all_shared))
    return MeshResult(vertices, faces, field.count, time.perf_counter() - t0)

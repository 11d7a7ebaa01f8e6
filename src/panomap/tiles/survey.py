"""Which keyframes see which tile: one cheap pass over the keyframe scans (no normals, no
training) that counts each scan's usable returns per tile box and records the tiles' z range.

A keyframe trains a tile when at least ``tiles.min_points`` of its returns fall in the tile's
box (core + overlap): the few far returns that reach a tile do not make a scan worth replaying
there. A tile gets a model only once its core holds ``min_points`` returns in all: a tile that
only the overlaps of its neighbours reach is left to them. Only new keyframes are surveyed, so
a drive that grows is surveyed incrementally.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from tqdm import tqdm

from panomap.config import Config
from panomap.io.base import Dataset
from panomap.scene.preprocess import usable_scan
from panomap.tiles.grid import TileGrid, parse_tile_id, tile_id
from panomap.tiles.index import TileEntry, TileIndex


def scan_tiles(xyz: np.ndarray, grid: TileGrid, min_points: int) -> dict[str, tuple]:
    """{tile id: (returns in its box, returns in its core, z min, z max)} for the tiles whose box
    holds at least ``min_points`` of this scan's returns."""
    if len(xyz) == 0:
        return {}
    codes = grid.tiles_touching(xyz, grid.overlap_m)
    uniq, counts = np.unique(codes[codes >= 0], return_counts=True)
    cell = grid.cell(xyz)
    core_codes, core_counts = np.unique(TileGrid.code(cell[:, 0], cell[:, 1]), return_counts=True)
    core = dict(zip(core_codes.tolist(), core_counts.tolist(), strict=True))
    out = {}
    for c, n in zip(uniq.tolist(), counts.tolist(), strict=True):
        if n < min_points:
            continue
        z = xyz[np.any(codes == c, axis=1), 2]
        i, j = TileGrid.decode(c)
        out[tile_id(int(i), int(j))] = (int(n), int(core.get(c, 0)), float(z.min()),
                                        float(z.max()))
    return out


def survey(index: TileIndex, dataset: Dataset, scan_indices: Iterable[int], cfg: Config,
           progress: bool = True) -> int:
    """Add ``scan_indices`` (keyframe scans not surveyed yet) to ``index``; returns how many."""
    grid = index.tile_grid()
    done = set(index.surveyed)
    todo = [s for s in scan_indices if s not in done]
    for s in tqdm(todo, desc="survey", unit="kf", disable=not progress, dynamic_ncols=True):
        scan, _ = usable_scan(dataset[s], cfg.data)
        found = scan_tiles(scan.points_world(), grid, cfg.tiles.min_points)
        for tid, (n, n_core, z0, z1) in found.items():
            e = index.tiles.get(tid)
            if e is None:
                lo, hi = grid.core(*parse_tile_id(tid))
                e = index.tiles[tid] = TileEntry(
                    core_min_m=tuple(lo), core_max_m=tuple(hi), z_range_m=(z0, z1),
                    dir=_tile_dir(index.storage, tid))
            e.keyframes.append(int(s))
            e.points += n
            e.core_points += n_core
            e.z_range_m = (min(e.z_range_m[0], z0), max(e.z_range_m[1], z1))
        index.surveyed.append(int(s))
    return len(todo)


def _tile_dir(storage: str, tid: str) -> str:
    return f"{storage.rstrip('/')}/{tid}"


def freeze_box(entry: TileEntry, grid: TileGrid, tid: str, z_margin_m: float) -> None:
    """Fix the tile's model box before it first trains: xy core + overlap, z surveyed +- margin."""
    if entry.box_min_m is not None:
        return
    lo, hi = grid.box_xy(*parse_tile_id(tid))
    entry.box_min_m = (float(lo[0]), float(lo[1]), entry.z_range_m[0] - z_margin_m)
    entry.box_max_m = (float(hi[0]), float(hi[1]), entry.z_range_m[1] + z_margin_m)

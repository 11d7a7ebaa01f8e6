"""``points.ply``: the noise-free static hits of a whole sequence, one per 5 cm voxel.

The first hit in a voxel wins (np.unique keeps first indices, and scans arrive in order), so the
result is deterministic. Batches are merged in memory; past ``max_rows`` (a city run) the merged
set is spilled to disk split by 64 m tiles, and the final file is assembled tile by tile, so
memory stays bounded however long the sequence is.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write, open_new
from panomap.io.voxels import key_axis, voxel_keys
from panomap.mesh.ply import SEMANTIC_RAW, assemble_ply

GT_VOXEL_M = 0.05
ROW = np.dtype([("key", "<i8"), ("x", "<f4"), ("y", "<f4"), ("z", "<f4"), (SEMANTIC_RAW, "<u2"),
                ("instance", "<u2")])
VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), (SEMANTIC_RAW, "<u2"),
                   ("instance", "<u2")])


class VoxelAccumulator:
    def __init__(self, voxel: float = GT_VOXEL_M, merge_every: int = 2_000_000,
                 spill_dir: Path | None = None, max_rows: int = 6_000_000,
                 tile_voxels: int = 1280) -> None:
        self.voxel = voxel
        self.merge_every = merge_every
        self.spill_dir = Path(spill_dir) if spill_dir else None
        self.max_rows = max_rows
        self.tile_voxels = tile_voxels
        self.parts = 0
        self._batches: list[np.ndarray] = []
        self._pending = 0

    def add(self, xyz: np.ndarray, semantic: np.ndarray, instance: np.ndarray) -> None:
        rows = np.empty(len(xyz), ROW)
        rows["key"] = voxel_keys(xyz, self.voxel)
        rows["x"], rows["y"], rows["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        rows[SEMANTIC_RAW], rows["instance"] = semantic, instance
        self._batches.append(rows)
        self._pending += len(rows)
        if self._pending > self.merge_every:
            self._merge()
            if self.spill_dir is not None and len(self._batches[0]) > self.max_rows:
                self._spill()

    def _merge(self) -> np.ndarray:
        rows = np.concatenate(self._batches) if self._batches else np.empty(0, ROW)
        if len(self._batches) > 1:
            _, first = np.unique(rows["key"], return_index=True)
            rows = rows[first]
        self._batches = [rows]
        self._pending = 0
        return rows

    def _tiles(self, keys: np.ndarray) -> np.ndarray:
        qx = key_axis(keys, 0) // self.tile_voxels
        qy = key_axis(keys, 1) // self.tile_voxels
        return qx * 4096 + qy

    def _spill(self) -> None:
        rows = self._merge()
        self.spill_dir.mkdir(parents=True, exist_ok=True)
        tiles = self._tiles(rows["key"])
        for t in np.unique(tiles):
            # Spill parts are resume state: atomic, and the temp name does not end in .npy,
            # so a kill mid-write never leaves a part that restore() or chunks() would read.
            atomic_write(self.spill_dir / f"t{int(t):08d}_p{self.parts:05d}.npy",
                         lambda tmp, part=rows[tiles == t]: _save_npy(tmp, part))
        self.parts += 1
        self._batches = []

    # ---- checkpoints ---------------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, int]:
        return self._merge(), self.parts

    def restore(self, rows: np.ndarray, parts: int) -> None:
        """Continue from a checkpoint: drop spills written after it, reload its rows."""
        if self.spill_dir is not None and self.spill_dir.is_dir():
            for f in self.spill_dir.glob("*.npy"):
                if int(f.stem.split("_p")[1]) >= parts:
                    f.unlink()
        self.parts = parts
        self._batches = [rows.astype(ROW)]
        self._pending = 0

    # ---- output --------------------------------------------------------------------------
    def chunks(self):
        """Deduplicated vertex chunks: everything at once, or one tile at a time after spills."""
        rows = self._merge()
        if self.parts == 0:
            yield _vertices(rows)
            return
        self._spill()
        by_tile: dict[str, list[Path]] = {}
        for f in sorted(self.spill_dir.glob("*.npy")):
            by_tile.setdefault(f.stem.split("_p")[0], []).append(f)
        for tile in sorted(by_tile):
            # part order = scan order
            rows = np.concatenate([np.load(f, allow_pickle=False) for f in by_tile[tile]])
            _, first = np.unique(rows["key"], return_index=True)
            yield _vertices(rows[first])

    def write_ply(self, path: Path) -> int:
        """Write ``points.ply`` atomically; returns the number of points."""
        path.parent.mkdir(parents=True, exist_ok=True)
        body = path.with_name(path.name + ".body")
        count = 0
        with open_new(body) as f:
            for chunk in self.chunks():
                f.write(chunk.tobytes())
                count += len(chunk)
        assemble_ply(path, [("vertex", VERTEX, count)], [body])
        if self.spill_dir is not None:
            shutil.rmtree(self.spill_dir, ignore_errors=True)
        return count


def _save_npy(tmp: Path, rows: np.ndarray) -> None:
    with open(tmp, "wb") as f:  # a file object: np.save would append .npy to a bare name
        np.save(f, rows, allow_pickle=False)


def _vertices(rows: np.ndarray) -> np.ndarray:
    v = np.empty(len(rows), VERTEX)
    for name in VERTEX.names:
        v[name] = rows[name]
    return v

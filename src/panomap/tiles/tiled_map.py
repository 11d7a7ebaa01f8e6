"""Query a tiled map as one field: ``panomap.tiles.load_map(RUN)`` returns this for a tiled run.

Each query point is routed to the tile whose core holds it and to the neighbours whose blend
band reaches it (see :mod:`panomap.tiles.grid`); their SDFs and semantic logits are mixed with
the partition-of-unity weights, so the field is continuous across borders and a surface that two
tiles both see is one surface, not two. The weights are renormalised where a neighbour has no
model (no keyframe saw it); a point near no tile at all takes the nearest tile's field, which is
what an untiled model does outside its data too.

Tiles are loaded on demand and at most ``max_loaded`` stay in memory, so querying a city costs
the memory of a few tiles. Map points are each tile's replay points inside its core, so the
overlaps do not count them twice.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch

from panomap.errors import DataError
from panomap.scene.checkpoint import SCENE_MODEL_NAME
from panomap.tiles.grid import TileGrid, parse_tile_id
from panomap.tiles.index import TileIndex, read_index


class TiledSceneMap:
    def __init__(self, run_dir: Path, index: TileIndex, device: torch.device | None = None,
                 max_loaded: int = 8):
        self.run_dir, self.index = Path(run_dir), index
        self.grid: TileGrid = index.tile_grid()
        self.device = device or torch.device("cpu")
        self.max_loaded = max_loaded
        self.tids = [t for t, e in index.tiles.items()
                     if e.trained_keyframes > 0 and self._model_path(t).is_file()]
        if not self.tids:
            raise DataError(f"{run_dir}: its tile index lists no trained tile; run "
                            "`panomap map --resume` to train them.")
        self._ij = {t: parse_tile_id(t) for t in self.tids}
        self._loaded: OrderedDict = OrderedDict()
        self._bytes: int | None = None
        self.chunk_points = 65_536

    @classmethod
    def load(cls, run_dir: str | Path, device: torch.device | str | None = None):
        dev = torch.device(device) if device is not None else None
        return cls(Path(run_dir), read_index(Path(run_dir)), dev)

    def _model_path(self, tid: str) -> Path:
        return self.index.tile_dir(self.run_dir, tid) / SCENE_MODEL_NAME

    def tile(self, tid: str):
        """The tile's :class:`~panomap.scene.SceneMap` (loaded now if it is not in memory)."""
        from panomap.scene.scene_map import SceneMap

        if tid in self._loaded:
            self._loaded.move_to_end(tid)
            return self._loaded[tid]
        m = SceneMap.load(self.index.tile_dir(self.run_dir, tid), device=self.device)
        self._loaded[tid] = m
        while len(self._loaded) > self.max_loaded:
            self._loaded.popitem(last=False)
        return m

    # --- where each point goes ------------------------------------------------------------
    def _routes(self, xy: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{tile: (point indices, normalised weights)} covering every point once in total."""
        cell = self.grid.cell(xy)
        present = set(self.tids)
        acc: dict[str, list] = {}
        wsum = np.zeros(len(xy))
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                ci, cj = cell[:, 0] + di, cell[:, 1] + dj
                for i, j in set(zip(ci.tolist(), cj.tolist(), strict=True)):
                    tid = f"x{i}_y{j}"
                    if tid not in present:
                        continue
                    idx = np.flatnonzero((ci == i) & (cj == j))
                    w = self.grid.weight(xy[idx], i, j)
                    keep = w > 0
                    if keep.any():
                        acc.setdefault(tid, []).append((idx[keep], w[keep]))
                        wsum[idx[keep]] += w[keep]
        orphans = np.flatnonzero(wsum == 0)
        if len(orphans):
            for tid, idx in self._nearest(xy[orphans], orphans).items():
                acc.setdefault(tid, []).append((idx, np.ones(len(idx))))
                wsum[idx] = 1.0
        out = {}
        for tid, parts in acc.items():
            idx = np.concatenate([p[0] for p in parts])
            w = np.concatenate([p[1] for p in parts])
            out[tid] = (idx, w / wsum[idx])
        return out

    def _nearest(self, xy: np.ndarray, idx: np.ndarray) -> dict[str, np.ndarray]:
        centres = np.array([np.mean(self.grid.core(*self._ij[t]), axis=0) for t in self.tids])
        d = np.linalg.norm(xy[:, None, :2] - centres[None], axis=2)
        best = d.argmin(axis=1)
        return {self.tids[k]: idx[best == k] for k in np.unique(best)}

    def _blend(self, xyz_m: np.ndarray, fn, width: int | None) -> np.ndarray:
        xyz_m = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
        shape = (len(xyz_m),) if width is None else (len(xyz_m), width)
        out = np.zeros(shape, np.float64)
        for s in range(0, len(xyz_m), 4 * self.chunk_points):
            part = xyz_m[s : s + 4 * self.chunk_points]
            for tid, (idx, w) in self._routes(part).items():
                v = np.asarray(fn(self.tile(tid), part[idx]), np.float64)
                out[s + idx] += v * (w if width is None else w[:, None])
        return out

    # --- the SceneMap interface -----------------------------------------------------------
    def sdf(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N,) blended signed distance in metres; positive in free space."""
        return self._blend(xyz_m, lambda m, p: m.sdf(p), None).astype(np.float32)

    def semantic_logits(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N, C) blended logits of the semantic heads. Each tile gives its log-probabilities
        (logits up to a per-point shift, which softmax ignores), so the blend is a weighted
        geometric mean of the tiles' class distributions."""
        def log_probs(m, p):
            return np.log(np.maximum(m.semantic_probs(p), 1e-30))
        return self._blend(xyz_m, log_probs, self._num_classes()).astype(np.float32)

    def semantic_probs(self, xyz_m: np.ndarray) -> np.ndarray:
        z = self.semantic_logits(xyz_m)
        z = np.exp(z - z.max(axis=1, keepdims=True))
        return z / z.sum(axis=1, keepdims=True)

    def semantics(self, xyz_m: np.ndarray) -> np.ndarray:
        xyz_m = np.asarray(xyz_m, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(xyz_m), np.uint8)
        step = self.chunk_points  # (chunk, C) logits at a time, never (N, C)
        for s in range(0, len(xyz_m), step):
            out[s : s + step] = self.semantic_logits(xyz_m[s : s + step]).argmax(1)
        return out

    def _num_classes(self) -> int:
        return int(self.tile(self.tids[0]).semantic_probs(np.zeros((1, 3))).shape[1])

    def map_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Every tile's replay points inside its own core, in world metres, and their ids."""
        xs, ids = [], []
        for tid in self.tids:
            xyz, lab = self.tile(tid).map_points()
            lo, hi = self.grid.core(*self._ij[tid])
            inside = np.all((xyz[:, :2] >= lo) & (xyz[:, :2] < hi), axis=1)
            xs.append(xyz[inside])
            ids.append(lab[inside])
        return np.concatenate(xs), np.concatenate(ids)

    @property
    def bounds_min_m(self) -> np.ndarray:
        return np.min([self.index.tiles[t].box_min_m for t in self.tids], axis=0)

    @property
    def bounds_max_m(self) -> np.ndarray:
        return np.max([self.index.tiles[t].box_max_m for t in self.tids], axis=0)

    @property
    def model_bytes(self) -> int:
        """All tiles' fp32 parameters together (each tile is read once to count)."""
        if self._bytes is None:
            self._bytes = sum(self.tile(t).model_bytes for t in self.tids)
        return self._bytes

    def memory(self) -> dict:
        """:func:`panomap.scene.memory.map_memory` summed over the tiles (each tile's stored
        map points, overlaps included), plus the bytes of every tile's file."""
        from panomap.scene.memory import map_memory

        total: dict = {}
        for tid in self.tids:
            tile = self.tile(tid)
            for k, v in map_memory(tile, tile.stats).items():
                if isinstance(v, int):
                    total[k] = total.get(k, 0) + v
        total["what"] = (f"query map of {len(self.tids)} tiles: weights as saved + the map "
                         "points each tile stores")
        total["tiles"] = len(self.tids)
        total["scene_model_file_bytes"] = self.file_bytes
        return total

    @property
    def file_bytes(self) -> int:
        """Bytes of every tile's scene_model.safetensors (models plus their replay points)."""
        return sum(self._model_path(t).stat().st_size for t in self.tids)

"""The xy tile grid and its partition-of-unity blend weights.

Tile ``(i, j)`` owns the core square ``origin + [i, i+1) x [j, j+1) * size_m``; the grid is
anchored in the world, so scans that arrive later fall into the same tiles as the first ones.
Each tile trains on the points of its core grown by ``overlap_m`` on every side (its box).

Queries blend neighbouring tiles across each border: along x, tile ``i`` has weight
``S((x - (x0 - b)) / 2b)`` at its lower border and ``S(((x1 + b) - x) / 2b)`` at its upper one,
with ``S`` the smoothstep and ``b = overlap_m / 2``; the 2D weight is the product of the x and y
weights. Because ``S(t) + S(1 - t) = 1`` the weights of a full grid sum to one everywhere, are
C1-continuous, and fall to zero half-way into the overlap, where the neighbour still has
``overlap_m / 2`` metres of its own data beyond the border.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def tile_id(i: int, j: int) -> str:
    return f"x{i}_y{j}"


def parse_tile_id(tid: str) -> tuple[int, int]:
    x, y = tid.split("_")
    return int(x[1:]), int(y[1:])


def smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class TileGrid:
    size_m: float
    overlap_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)

    @property
    def blend_m(self) -> float:
        """Half-width of the blend band around each border."""
        return self.overlap_m / 2.0

    def cell(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) int tile indices of the cores holding ``xy``."""
        rel = (np.asarray(xy, np.float64)[:, :2] - np.asarray(self.origin_m)) / self.size_m
        return np.floor(rel).astype(np.int64)

    def core(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.asarray(self.origin_m, np.float64) + np.array([i, j], np.float64) * self.size_m
        return lo, lo + self.size_m

    def box_xy(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """The training box: the core grown by ``overlap_m``."""
        lo, hi = self.core(i, j)
        return lo - self.overlap_m, hi + self.overlap_m

    def _axis_weight(self, v: np.ndarray, lo: float, hi: float) -> np.ndarray:
        b = self.blend_m
        if b == 0:
            return ((v >= lo) & (v < hi)).astype(np.float64)
        return smoothstep((v - (lo - b)) / (2 * b)) * smoothstep(((hi + b) - v) / (2 * b))

    def weight(self, xy: np.ndarray, i: int, j: int) -> np.ndarray:
        """(N,) blend weight of tile (i, j) at ``xy``; zero beyond ``blend_m`` of its core."""
        xy = np.asarray(xy, np.float64)
        lo, hi = self.core(i, j)
        return self._axis_weight(xy[:, 0], lo[0], hi[0]) * self._axis_weight(xy[:, 1], lo[1],
                                                                             hi[1])

    def tiles_touching(self, xy: np.ndarray, margin_m: float) -> np.ndarray:
        """(N, K) int64 codes of every tile whose core grown by ``margin_m`` (< size_m) holds a
        point; a point touches 1, 2 or 4 tiles, padded with -1. Codes come from :meth:`code`."""
        rel = (np.asarray(xy, np.float64)[:, :2] - np.asarray(self.origin_m)) / self.size_m
        m = margin_m / self.size_m
        lo, hi = np.floor(rel - m).astype(np.int64), np.floor(rel + m).astype(np.int64)
        cand = [self.code(a[:, 0], b[:, 1]) for a in (lo, hi) for b in (lo, hi)]
        out = np.stack(cand, axis=1)
        # The same tile twice in a row (a point not near that border) is counted once.
        dup = np.zeros_like(out, bool)
        for k in range(1, out.shape[1]):
            dup[:, k] = np.any(out[:, :k] == out[:, k : k + 1], axis=1)
        out[dup] = -1
        return out

    @staticmethod
    def code(i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """One non-negative int64 per tile (i, j), for np.unique; +-2^30 tiles per axis."""
        return ((np.asarray(i, np.int64) + (1 << 30)) << 31) | (np.asarray(j, np.int64) + (1 << 30))

    @staticmethod
    def decode(code: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        code = np.asarray(code, np.int64)
        return (code >> 31) - (1 << 30), (code & ((1 << 31) - 1)) - (1 << 30)

"""The anisotropic marching-cubes lattice of the paper's Inference section, eqs. (16) and (17).

The scene's cube [G_min, G_max]^3 (G_min/G_max: the smallest/largest bound over all axes) is
sampled with N_x = N_y nodes along x and y. Along z only the slab that holds map points is
sampled: N_z = (Z_max - Z_min) / (G_max - G_min) * N_x nodes, starting at node index
Z_start = (Z_min - G_min) / (G_max - G_min) * N_x, so no queries are spent above or below the map.
All three axes share one step, so the cells are cubes.

Two practical additions, both off by default in :func:`paper_grid`: a padding of a few nodes
around the z slab (a ground plane lying exactly on Z_min would otherwise sit on the grid's edge),
and cropping the x/y node ranges to the scene's own box (lattice columns outside it only cost
queries of an untrained field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from panomap.errors import ConfigError


@dataclass(frozen=True)
class Grid:
    """A regular lattice: node (i, j, k) sits at ``origin_m + (i, j, k) * step_m``."""

    origin_m: np.ndarray  # (3,) world position of node (0, 0, 0)
    step_m: float
    shape: tuple[int, int, int]  # nodes along x, y, z
    n_x: int  # N_x of eq. (16), nodes across the whole cube
    n_z: int  # N_z of eq. (16)
    z_start: int  # Z_start of eq. (17), in nodes from G_min

    @property
    def num_nodes(self) -> int:
        return int(np.prod(self.shape))

    def nodes(self, i: np.ndarray, j: np.ndarray, k: np.ndarray) -> np.ndarray:
        """World positions (N, 3) of integer node indices."""
        ijk = np.stack([i, j, k], axis=-1).astype(np.float64)
        return self.origin_m + ijk * self.step_m


def paper_grid(g_min: float, g_max: float, z_min: float, z_max: float, n_x: int) -> Grid:
    """Eqs. (16)-(17) verbatim: N_x = N_y nodes over [G_min, G_max], z from Z_start, N_z nodes."""
    if not g_max > g_min:
        raise ConfigError(f"mesh grid: G_max ({g_max}) must be larger than G_min ({g_min}).")
    if not (g_min <= z_min <= z_max <= g_max):
        raise ConfigError(f"mesh grid: Z range [{z_min}, {z_max}] must lie in [G_min, G_max].")
    extent = g_max - g_min
    z_start = math.floor((z_min - g_min) / extent * n_x)
    # N_z of eq. (16) counted from the floored Z_start, so the top node still reaches Z_max
    # (counting it from Z_min itself can leave the slab up to one step short).
    n_z = max(2, math.ceil((z_max - g_min) / extent * n_x) - z_start)
    step = extent / n_x
    origin = np.array([g_min, g_min, g_min + z_start * step])
    return Grid(origin, step, (n_x + 1, n_x + 1, n_z + 1), n_x, n_z, z_start)


def scene_grid(bounds_min_m, bounds_max_m, z_min: float, z_max: float, resolution_m: float,
               pad_nodes: int = 2, crop_xy: bool = True) -> Grid:
    """The paper's grid for a scene box at ``resolution_m``, padded in z and cropped in x/y."""
    if resolution_m <= 0:
        raise ConfigError(f"mesh.resolution_m must be positive, not {resolution_m}.")
    lo = np.asarray(bounds_min_m, dtype=np.float64)
    hi = np.asarray(bounds_max_m, dtype=np.float64)
    g_min, g_max = float(lo.min()), float(hi.max())
    n_x = max(2, math.ceil((g_max - g_min) / resolution_m))
    z_lo = max(g_min, z_min - pad_nodes * resolution_m)
    z_hi = min(g_max, z_max + pad_nodes * resolution_m)
    grid = paper_grid(g_min, g_max, z_lo, z_hi, n_x)
    if not crop_xy:
        return grid
    step = grid.step_m
    i0 = np.floor((lo[:2] - g_min) / step).astype(int)
    i1 = np.ceil((hi[:2] - g_min) / step).astype(int)
    i0, i1 = np.clip(i0, 0, n_x), np.clip(i1, 0, n_x)
    origin = grid.origin_m.copy()
    origin[:2] = g_min + i0 * step
    shape = (int(i1[0] - i0[0] + 1), int(i1[1] - i0[1] + 1), grid.shape[2])
    return Grid(origin, step, shape, grid.n_x, grid.n_z, grid.z_start)

"""A multi-resolution hash grid (instant-NGP, Müller et al. 2022) in pure torch.

``levels`` grids with cells from ``coarsest_cell_m`` down to ``finest_cell_m`` (geometric
steps), each holding ``features`` numbers per node in a table of ``2**log2_table_size`` rows.
A level whose nodes all fit in its table is indexed densely (no collisions); finer levels hash
the node's integer coordinates with instant-NGP's primes. The feature of a point is the
trilinear blend of its cell's 8 corners, per level, concatenated over the levels.

The table size is fixed, so the map's memory does not grow with the scene (the paper's
constant-memory claim), while the fine levels give the field local capacity at 10 cm that one
global Fourier MLP lacks.

On the CPU the encoding runs as compiled kernels (:mod:`panomap.scene.grid_kernels`), forward
and table gradient; ``reference`` is the pure-torch definition, which serves CUDA, an analytic
gradient with respect to the points (double backward), and the tests that hold the kernels to it.
In the reference, a bit mask costs 1/17 of ``torch.remainder`` on int64 hashes and
``index_select`` 1/3.5 of advanced indexing on this CPU, so both are used.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from panomap.scene.grid_kernels import HashGridFunction

# instant-NGP's spatial-hash primes (the first is 1, so x needs no multiply).
_PRIMES = (1, 2_654_435_761, 805_459_861)
_CORNERS = torch.tensor([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


def level_cells_m(levels: int, coarsest_cell_m: float, finest_cell_m: float) -> np.ndarray:
    """Cell size per level, coarse to fine, in geometric steps."""
    if levels == 1:
        return np.array([finest_cell_m])
    return np.geomspace(coarsest_cell_m, finest_cell_m, levels)


class HashGridEncoding(nn.Module):
    """Features of points in the unit cube [-1,1]^3 (``half_extent_m`` metres per unit)."""

    def __init__(self, half_extent_m: float, levels: int, coarsest_cell_m: float,
                 finest_cell_m: float, log2_table_size: int, features: int, seed: int = 0,
                 init_scale: float = 1e-4):
        super().__init__()
        self.levels, self.features = int(levels), int(features)
        self.table_size = 1 << int(log2_table_size)
        cells_m = level_cells_m(levels, coarsest_cell_m, finest_cell_m)
        # Cells per unit of the cube; nodes per axis span [-1, 1] plus one for the far corner.
        res = np.ceil(2.0 * half_extent_m / cells_m).astype(np.int64)
        dense = (res + 1) ** 3 <= self.table_size
        self.register_buffer("resolution", torch.from_numpy(res), persistent=False)
        self.register_buffer("dense", torch.from_numpy(dense), persistent=False)
        self._res_np, self._dense_np = res, dense  # the kernels' copies (never on a GPU)
        self.use_kernels = True  # False: always the pure-torch reference
        gen = torch.Generator().manual_seed(seed)
        # In place: the same numbers as (rand * 2 - 1) * scale, but on the meta device (the
        # shape check of a loaded map, scene/model_check.py) an out-of-place product runs a
        # Python decomposition that imports torch._dynamo, ~1 s for every command.
        table = torch.rand(levels * self.table_size, features, generator=gen)
        self.table = nn.Parameter(table.mul_(2.0).sub_(1.0).mul_(init_scale))
        self.out_dim = self.levels * self.features

    def corner_index(self, ijk: torch.Tensor, level: int) -> torch.Tensor:
        """Rows of the flat table for integer nodes ``ijk`` (..., 3) of ``level``."""
        if bool(self.dense[level]):
            r1 = int(self.resolution[level]) + 1
            idx = ijk[..., 0] + r1 * (ijk[..., 1] + r1 * ijk[..., 2])
        else:
            h = ijk[..., 0] ^ (ijk[..., 1] * _PRIMES[1]) ^ (ijk[..., 2] * _PRIMES[2])
            idx = h & (self.table_size - 1)
        return idx + level * self.table_size

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        if (self.use_kernels and p.device.type == "cpu" and not p.requires_grad
                and p.dtype == torch.float32 and self.table.dtype == torch.float32):
            return HashGridFunction.apply(p, self.table, self._res_np, self._dense_np,
                                          self.table_size - 1)
        return self.reference(p)

    def reference(self, p: torch.Tensor) -> torch.Tensor:
        """The encoding in pure torch, differentiable in the points and the table."""
        # One level at a time: the (N, 8) intermediates of a level stay in cache, which made
        # this 2-4x faster than one (L, N, 8, 3) pass, measured on this CPU at 16k and 65k points.
        n = p.shape[0]
        c = _CORNERS.to(p.device)
        cb = c.bool()
        p = p.clamp(-1.0, 1.0) + 1.0
        out = []
        for level in range(self.levels):
            r = int(self.resolution[level])
            x = p * (0.5 * r)
            lo = torch.clamp_max(x.floor(), r - 1)  # the far face stays in the last cell
            w = (x - lo).unsqueeze(1)  # (N, 1, 3)
            rows = self.corner_index(lo.long().unsqueeze(1) + c, level)  # (N, 8)
            feats = self.table.index_select(0, rows.reshape(-1)).view(n, 8, self.features)
            wc = torch.where(cb, w, 1.0 - w).prod(-1)  # (N, 8) trilinear weights
            out.append((feats * wc.unsqueeze(-1)).sum(1))
        return torch.cat(out, dim=-1)

    def table_bytes(self) -> int:
        return int(self.table.numel() * self.table.element_size())


def hash_grid_from_config(cfg, half_extent_m: float, seed: int = 0) -> HashGridEncoding:
    return HashGridEncoding(
        half_extent_m, cfg.grid_levels, cfg.grid_coarsest_cell_m, cfg.grid_finest_cell_m,
        cfg.grid_log2_table_size, cfg.grid_features_per_level, seed=seed,
    )

"""A sparse multi-resolution voxel-feature grid, allocated only near observed surfaces.

The SHINE-Mapping / PIN-SLAM alternative to a hash grid: the same levels of cells from
``coarsest_cell_m`` to ``finest_cell_m``, but a node gets a feature row only when an observed
point lies within ``band_m`` of one of the cells it bounds, and there are no hash collisions.
Memory therefore grows with the observed surface area, not the volume, and a query in space no
keyframe came near reads zero features (the decoder's bias), which the mesher's map mask keeps
out of the mesh anyway.

Each level keeps its node keys sorted, with the row of each key; a query looks its 8 corner keys
up with ``torch.searchsorted``. Rows are preallocated (``levels * 2**log2_table_size``, the same
budget as the hash grid) and handed out in order, so the optimiser's state never has to be
rebuilt; only the rows in use are saved.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from panomap.scene.hash_grid import _CORNERS, level_cells_m

_BITS = 21  # per axis: +-1M nodes


def _pack(ijk: torch.Tensor) -> torch.Tensor:
    """One int64 per non-negative integer node (21 bits per axis)."""
    return (ijk[..., 0] << (2 * _BITS)) | (ijk[..., 1] << _BITS) | ijk[..., 2]


class SparseGridEncoding(nn.Module):
    """Features of points in [-1,1]^3 from nodes allocated by :meth:`allocate`."""

    def __init__(self, half_extent_m: float, levels: int, coarsest_cell_m: float,
                 finest_cell_m: float, log2_table_size: int, features: int, band_m: float,
                 seed: int = 0, init_scale: float = 1e-4):
        super().__init__()
        self.levels, self.features, self.band_m = int(levels), int(features), float(band_m)
        self.capacity = int(levels) * (1 << int(log2_table_size))
        self.half_extent_m = float(half_extent_m)
        res = np.ceil(2.0 * half_extent_m / level_cells_m(levels, coarsest_cell_m,
                                                          finest_cell_m)).astype(np.int64)
        if res.max() >= (1 << _BITS) - 1:
            raise ValueError("sparse_grid: the finest level needs more than 2^21 cells per axis")
        self.register_buffer("resolution", torch.from_numpy(res), persistent=False)
        gen = torch.Generator().manual_seed(seed)
        # In place, as hash_grid.py's table: no torch._dynamo import on the meta device.
        table = torch.rand(self.capacity + 1, features, generator=gen).mul_(2.0).sub_(1.0)
        table.mul_(init_scale)
        table[-1] = 0.0  # the shared row of every unallocated node
        self.table = nn.Parameter(table)
        self.register_buffer("num_rows", torch.zeros((), dtype=torch.int64))
        # Per level: sorted node keys and their rows in the table (saved with the weights).
        for lv in range(self.levels):
            self.register_buffer(f"keys_{lv}", torch.zeros(0, dtype=torch.int64))
            self.register_buffer(f"rows_{lv}", torch.zeros(0, dtype=torch.int64))
        self.out_dim = self.levels * self.features
        self.full = False

    def _cells(self, p: torch.Tensor, lv: int) -> tuple[torch.Tensor, torch.Tensor]:
        r = self.resolution[lv]
        x = (p.clamp(-1.0, 1.0) + 1.0) * 0.5 * r.to(p.dtype)
        lo = torch.minimum(x.floor(), (r - 1).to(p.dtype))
        return lo.long(), x - lo

    @torch.no_grad()
    def allocate(self, p_unit: torch.Tensor, normals: torch.Tensor | None = None) -> int:
        """Give rows to the 8 nodes of every cell holding one of the points, or one of the
        points moved ``band_m`` along their ``normals`` either way (the band the ray samples
        train); returns how many rows were added. Once the budget is spent the grid stops
        growing (``full``) rather than failing the run.

        The band follows the normals instead of dilating every cell by it: a 0.4 m box around
        each point is 9^3 fine cells, which took gigabytes on a tiny city."""
        if normals is not None and self.band_m > 0:
            step = normals.to(p_unit) * (self.band_m / self.half_extent_m)
            p_unit = torch.cat([p_unit, p_unit + step, p_unit - step])
        added = 0
        for lv in range(self.levels):
            cells, _ = self._cells(p_unit, lv)
            keys = torch.unique(_pack(cells))
            cells = torch.stack([keys >> (2 * _BITS), (keys >> _BITS) & ((1 << _BITS) - 1),
                                 keys & ((1 << _BITS) - 1)], -1)
            nodes = torch.unique(_pack((cells[:, None, :] + _CORNERS[None]).reshape(-1, 3)))
            added += self._insert(lv, nodes)
        return added

    def _insert(self, lv: int, nodes: torch.Tensor) -> int:
        keys, rows = getattr(self, f"keys_{lv}"), getattr(self, f"rows_{lv}")
        new = nodes[~torch.isin(nodes, keys)]
        used = int(self.num_rows)
        room = self.capacity - used
        if len(new) > room:
            self.full = True
            new = new[:room]
        if len(new) == 0:
            return 0
        new_rows = torch.arange(used, used + len(new))
        self.num_rows += len(new)
        k, order = torch.sort(torch.cat([keys, new]))
        setattr(self, f"keys_{lv}", k)
        setattr(self, f"rows_{lv}", torch.cat([rows, new_rows])[order])
        return int(len(new))

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        n = p.shape[0]
        empty_row = self.capacity
        c = _CORNERS.to(p.device)
        out = []
        for lv in range(self.levels):
            lo, w = self._cells(p, lv)
            key = _pack(lo.unsqueeze(1) + c)  # (N, 8)
            keys, rows = getattr(self, f"keys_{lv}"), getattr(self, f"rows_{lv}")
            if len(keys):
                pos = torch.searchsorted(keys, key).clamp(max=len(keys) - 1)
                row = torch.where(keys[pos] == key, rows[pos], empty_row)
            else:
                row = torch.full_like(key, empty_row)
            feats = self.table.index_select(0, row.reshape(-1)).view(n, 8, self.features)
            wc = torch.where(c.bool(), w.unsqueeze(1), 1.0 - w.unsqueeze(1)).prod(-1)
            out.append((feats * wc.unsqueeze(-1)).sum(1))
        return torch.cat(out, dim=-1)

    def table_bytes(self) -> int:
        """Bytes of the rows in use (what is saved)."""
        return int(self.num_rows) * self.features * self.table.element_size()

    def _save_to_state_dict(self, destination, prefix, keep_vars):
        super()._save_to_state_dict(destination, prefix, keep_vars)
        # Only the rows handed out: the saved map grows with the surface, not the budget.
        destination[prefix + "table"] = destination[prefix + "table"][: int(self.num_rows)]

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # The key/row buffers change length as the map grows: take the saved ones' shapes,
        # and put the saved rows back into a full-budget table.
        for lv in range(self.levels):
            for name in (f"keys_{lv}", f"rows_{lv}"):
                if prefix + name in state_dict:
                    setattr(self, name, torch.zeros_like(state_dict[prefix + name]))
        rows = state_dict.get(prefix + "table")
        if rows is not None and len(rows) <= self.capacity:
            full = torch.zeros_like(self.table.data)
            full[: len(rows)] = rows
            state_dict = dict(state_dict)
            state_dict[prefix + "table"] = full
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)


def sparse_grid_from_config(cfg, half_extent_m: float, seed: int = 0) -> SparseGridEncoding:
    return SparseGridEncoding(
        half_extent_m, cfg.grid_levels, cfg.grid_coarsest_cell_m, cfg.grid_finest_cell_m,
        cfg.grid_log2_table_size, cfg.grid_features_per_level, cfg.grid_sparse_band_m, seed=seed,
    )

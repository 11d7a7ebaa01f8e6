"""A bound on the marching-cubes grid, checked when the mesh stage is planned.

The mesher's memory is bounded per x/y tile, but a tile holds every z node of its columns, and
the number of tiles grows with 1 / resolution^2: ``mesh.resolution_m: 0.0001`` in a shared run's
config.yaml planned 9.8 M tiles (an ETA of 15,479 h) and passed 4.8 GB in a minute. Both totals
are checked here, before any field is queried, so such a config is one sentence naming the key.
"""

from __future__ import annotations

from panomap.config import MeshConfig
from panomap.errors import ConfigError
from panomap.mesh.grid import Grid

# Nodes of the whole lattice: 1e11 is a 20 km x 20 km city at 0.1 m with 25 m of z (the
# coarse-to-fine pass queries a few percent of them); more is a mistyped resolution.
MAX_GRID_NODES = 10**11
# Nodes of one tile's volume (float32, NaN where unqueried): 2^28 are 1 GiB.
MAX_TILE_NODES = 1 << 28


def check_grid_budget(grid: Grid, cfg: MeshConfig) -> None:
    """Refuse a grid above either node budget, naming ``mesh.resolution_m`` and the finest
    resolution that fits."""
    nx, ny, nz = grid.shape
    total = nx * ny * nz  # python ints: no overflow however fine the resolution
    side = min(cfg.tile_cells, max(nx, ny)) + 1
    per_tile = side * side * nz
    if total <= MAX_GRID_NODES and per_tile <= MAX_TILE_NODES:
        return
    # Nodes grow with 1 / resolution^3 overall, and a tile's with 1 / resolution (its z column).
    need = max((total / MAX_GRID_NODES) ** (1 / 3), per_tile / MAX_TILE_NODES)
    what = (f"{total:.3g} grid nodes (the budget is {MAX_GRID_NODES:.0e})"
            if total > MAX_GRID_NODES else
            f"{per_tile:.3g} nodes in one tile (the budget is {MAX_TILE_NODES:.3g})")
    raise ConfigError(f"mesh.resolution_m: {cfg.resolution_m:g} m gives {what}; use "
                      f"{cfg.resolution_m * need * 1.01:.3g} m or coarser.")

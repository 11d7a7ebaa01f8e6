"""SDF steps along lines across the border x = 0 of a two-tile map of `tiny` (tiles x-1_y0 and
x0_y0, `tiles.origin_m: [0, -20]`, 40 m tiles): blended, in the tile interiors, and with a hard
switch between the tiles instead of blending.

    python benchmarks/tiles_lines.py RUN
"""

from __future__ import annotations

import sys

import numpy as np

from panomap.tiles.load import load_map


def main() -> None:
    m = load_map(sys.argv[1])
    a, b = m.tile("x-1_y0"), m.tile("x0_y0")
    h = 0.05
    x = np.arange(-20, 20 + h / 2, h)
    mid = (x[1:] + x[:-1]) / 2
    band = np.abs(mid) < m.grid.blend_m
    i0 = int(np.argmin(np.abs(x)))
    for y in (-15, -5, 0, 4, 7, 10, 15):
        for z in (-0.5, 0.5, 1.5, 3.0):
            p = np.stack([x, np.full_like(x, y), np.full_like(x, z)], 1)
            d = np.abs(np.diff(m.sdf(p)))
            fa, fb = a.sdf(p), b.sdf(p)
            hard = np.abs(np.diff(np.where(x < 0, fa, fb)))
            print(f"y={y:5} z={z:4} blend max {d[band].max():.4f} interior max "
                  f"{d[~band].max():.4f} hard-switch jump {hard[np.argmin(np.abs(mid))]:.4f} "
                  f"|fa-fb| at 0: {abs(fa[i0] - fb[i0]):.3f}")


if __name__ == "__main__":
    main()

"""Which returns of a scan lie on the ground, for registration only.

Why: a spinning LiDAR's rings hit flat ground at the same radii in every scan, so two scans laid
over each other with no motion match ring on ring, closer than with the true motion (the rings of
a moved scan fall between the old ones). On scans where most returns are ground, point-to-point
ICP from a zero-velocity guess then locks at "no motion" (docs/benchmarks-log/odometry.md).
Taking the ground out of the points ICP aligns (or thinning it) leaves walls, poles and cars,
whose positions do change with the motion.

The test is local, so it holds on hills: in a grid of ``cell_m`` cells in the sensor's x-y plane,
a return is ground when it is within ``height_m`` of the lowest return of its cell and that cell
is below the sensor (``z < -min_drop_m``; the ground is never above the LiDAR).
"""

from __future__ import annotations

import numpy as np


def ground_mask(points: np.ndarray, cell_m: float = 2.0, height_m: float = 0.3,
                min_drop_m: float = 0.5) -> np.ndarray:
    """(N,) bool: the returns of ``points`` (N, 3, sensor frame, metres) on the ground."""
    pts = np.asarray(points, np.float64)
    if len(pts) == 0:
        return np.zeros(0, bool)
    cells = np.floor(pts[:, :2] / cell_m).astype(np.int64)
    _, inverse = np.unique(cells, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    lowest = np.full(inverse.max() + 1, np.inf)
    np.minimum.at(lowest, inverse, pts[:, 2])
    floor = lowest[inverse]
    return (pts[:, 2] <= floor + height_m) & (floor < -min_drop_m)


def thin(mask: np.ndarray, keep_fraction: float) -> np.ndarray:
    """(N,) bool: every point outside ``mask`` and an evenly spread ``keep_fraction`` of those
    inside it (deterministic: every k-th), so the ground still holds height, roll and pitch but
    no longer outvotes the rest."""
    keep = ~mask
    if keep_fraction <= 0.0:
        return keep
    idx = np.flatnonzero(mask)
    step = max(1, round(1.0 / keep_fraction))
    keep[idx[::step]] = True
    return keep

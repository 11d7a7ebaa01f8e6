"""Mesh only near the map: cells farther than ``distance_m`` from every map point are skipped.

A LiDAR-trained SDF is only constrained where the sensor saw something; elsewhere its zero level
can wander (free-space blobs). PRBonn's meshers (SHINE-Mapping, PIN-SLAM) therefore mesh only
cells near observed data; this is the same idea with the map points (the replay memory) as the
observed data. It is off when ``distance_m`` is None.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from panomap.device import compute_threads


class MapMask:
    """``mask(centres, slack_m)``: True where a map point lies within distance_m + slack_m."""

    def __init__(self, map_xyz: np.ndarray, distance_m: float) -> None:
        self.tree = cKDTree(np.unique(np.asarray(map_xyz, dtype=np.float64), axis=0))
        self.distance_m = float(distance_m)

    def __call__(self, centres: np.ndarray, slack_m: float) -> np.ndarray:
        if len(centres) == 0:
            return np.zeros(0, dtype=bool)
        r = self.distance_m + slack_m
        d, _ = self.tree.query(centres, k=1, distance_upper_bound=r, workers=compute_threads())
        return np.isfinite(d)

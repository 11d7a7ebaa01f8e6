"""Road flatness: how bumpy a flat class comes out in the mesh.

For each road vertex within ``radius_m`` of a centre (the first pose), fit a plane by PCA to its
mesh neighbours within ``neighbourhood_m`` and take the vertex's distance to it; report the RMS.
A perfectly flat or gently curved road gives ~0; ring ripples from a LiDAR's scan lines, or a
noisy field, give centimetres.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from panomap.device import compute_threads

ROAD_TRAIN_ID = 9


def plane_residuals(points: np.ndarray, query: np.ndarray, neighbourhood_m: float,
                    min_neighbours: int = 6) -> np.ndarray:
    """Distance of each ``query`` point to the PCA plane of the ``points`` within
    ``neighbourhood_m`` of it (NaN where fewer than ``min_neighbours`` are found)."""
    tree = cKDTree(points)
    out = np.full(len(query), np.nan)
    near = tree.query_ball_point(query, neighbourhood_m, workers=compute_threads())
    for i, nbrs in enumerate(near):
        if len(nbrs) < min_neighbours:
            continue
        nb = points[nbrs]
        centre = nb.mean(axis=0)
        # The plane normal is the direction of least variance of the neighbourhood.
        _, _, vt = np.linalg.svd(nb - centre, full_matrices=False)
        out[i] = abs(float((query[i] - centre) @ vt[-1]))
    return out


def road_flatness(vertices: np.ndarray, train_ids: np.ndarray, centre_m: np.ndarray,
                  radius_m: float = 25.0, neighbourhood_m: float = 1.0,
                  max_vertices: int = 20_000, seed: int = 0) -> dict:
    """RMS plane residual (metres) of road vertices within ``radius_m`` of ``centre_m``."""
    vertices = np.asarray(vertices, np.float64)
    road = np.flatnonzero(np.asarray(train_ids) == ROAD_TRAIN_ID)
    near = road[np.linalg.norm(vertices[road, :2] - np.asarray(centre_m)[:2], axis=1) <= radius_m]
    if len(near) == 0:
        return {"road_rms_m": None, "num_vertices": 0}
    query = near
    if len(query) > max_vertices:  # a random subset: the RMS converges long before 20k
        query = np.random.default_rng(seed).choice(near, max_vertices, replace=False)
    res = plane_residuals(vertices[road], vertices[query], neighbourhood_m)
    res = res[np.isfinite(res)]
    return {"road_rms_m": float(np.sqrt(np.mean(res ** 2))) if len(res) else None,
            "num_vertices": int(len(res)), "radius_m": radius_m,
            "neighbourhood_m": neighbourhood_m}

"""How sure the map is of each mesh vertex: the density of the observed map points around it.

The field is trained only where hits are; between far LiDAR rings, metres apart, the network
interpolates, and the mesh there is a guess. A vertex's confidence is the number of map points
(the scene model's replay memory, one per ``export_points_voxel_m`` voxel) within ``radius_m``,
divided by ``full_points``, the count a surface seen all over gives, and clipped to 1. It is
cheap (one k-d tree count per vertex) and can be checked against the exact ground truth:
``panomap eval`` with ``eval.surface_confidence_levels`` scores the faces kept at each level
(docs/benchmarks-log/quality.md "Vertex confidence").

A face's confidence is the mean of its three vertices'; the mesher drops (or marks, by greying
their colour) the faces below ``MeshConfig.min_confidence``. The value itself is written to the
mesh PLY as the per-vertex float ``confidence``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from panomap.device import compute_threads

MARK_SHADE = 0.35  # "mark": low-confidence vertices keep this share of their colour, toward grey
MARK_GREY = 160


def vertex_confidence(vertices: np.ndarray, map_xyz: np.ndarray, radius_m: float,
                      full_points: int) -> np.ndarray:
    """(V,) float32 in [0, 1]: map points within ``radius_m`` of each vertex / ``full_points``."""
    vertices = np.asarray(vertices, np.float64).reshape(-1, 3)
    if len(vertices) == 0 or len(map_xyz) == 0:
        return np.zeros(len(vertices), np.float32)
    tree = cKDTree(np.asarray(map_xyz, np.float64).reshape(-1, 3))
    counts = tree.query_ball_point(vertices, radius_m, return_length=True,
                                   workers=compute_threads())
    return np.minimum(np.asarray(counts, np.float64) / float(full_points), 1.0).astype(
        np.float32)


def face_confidence(faces: np.ndarray, confidence: np.ndarray) -> np.ndarray:
    """(F,) mean vertex confidence of each triangle."""
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    return np.asarray(confidence, np.float64)[faces].mean(axis=1)


def keep_confident(vertices: np.ndarray, faces: np.ndarray, confidence: np.ndarray,
                   level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangles whose confidence is at least ``level``, without the vertices no kept
    triangle uses: (vertices, faces re-indexed, index of the kept vertices in the input)."""
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    kept = faces[face_confidence(faces, confidence) >= level]
    used, inverse = np.unique(kept.reshape(-1), return_inverse=True)
    return np.asarray(vertices)[used], inverse.reshape(-1, 3), used


def mark_colours(colors: np.ndarray, confidence: np.ndarray, level: float) -> np.ndarray:
    """Colours with the vertices below ``level`` washed toward grey, so any PLY viewer shows
    where the map is unsure without reading the property."""
    out = np.asarray(colors, np.float64).copy()
    low = np.asarray(confidence) < level
    out[low] = MARK_SHADE * out[low] + (1 - MARK_SHADE) * MARK_GREY
    return np.clip(np.round(out), 0, 255).astype(np.uint8)

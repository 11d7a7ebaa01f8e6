"""Per-vertex class ids and SemanticKITTI colours for an extracted mesh.

``nearest`` is the paper's rule (Inference section): a vertex takes the label of its closest
labelled map point. ``field`` asks the semantic head at the vertex instead.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from panomap.errors import ConfigError, DataError
from panomap.io.labels import IGNORE_TRAIN_ID, train_colors


def nearest_labels(vertices: np.ndarray, map_xyz: np.ndarray, map_ids: np.ndarray) -> np.ndarray:
    """The train id of each vertex's nearest labelled map point (scipy cKDTree).

    Map points with train id 0 (ignored, or from unlabelled scans that trained geometry only) are
    not labelled points, so they take no part: otherwise a map built from partly labelled scans
    comes out black wherever an unlabelled keyframe was nearest.
    """
    map_ids = np.asarray(map_ids)
    labelled = map_ids != IGNORE_TRAIN_ID
    if not labelled.any():
        raise DataError("the map holds no labelled points to colour the mesh by nearest label.")
    tree = cKDTree(np.asarray(map_xyz, dtype=np.float64)[labelled])
    _, idx = tree.query(vertices, k=1, workers=-1)
    return map_ids[labelled][idx].astype(np.uint8)


def field_labels(vertices: np.ndarray, semantics_fn: Callable[[np.ndarray], np.ndarray],
                 chunk: int = 262_144) -> np.ndarray:
    """The semantic head's arg-max train id at each vertex, queried in chunks."""
    out = np.empty(len(vertices), dtype=np.uint8)
    for s in range(0, len(vertices), chunk):
        out[s:s + chunk] = np.asarray(semantics_fn(vertices[s:s + chunk])).reshape(-1)
    return out


def vertex_labels(vertices: np.ndarray, color_by: str, scene=None, chunk: int = 262_144
                  ) -> np.ndarray:
    """Train ids per vertex by ``color_by`` ('nearest' or 'field') from a SceneMap-like object."""
    if color_by == "nearest":
        xyz, ids = scene.map_points()
        return nearest_labels(vertices, xyz, ids)
    if color_by == "field":
        return field_labels(vertices, scene.semantics, chunk)
    raise ConfigError(f"mesh.color_by must be 'nearest' or 'field', not '{color_by}'.")


def label_colors(train_ids: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 SemanticKITTI RGB colours for train ids."""
    return train_colors(train_ids)

"""Per-vertex class ids and SemanticKITTI colours for an extracted mesh.

``nearest`` is the paper's rule (Inference section): a vertex takes the label of its closest
labelled map point. ``field`` asks the semantic head at the vertex instead. A map built from
unlabelled scans has no classes: ``height`` and ``normal`` colour its geometry instead (every
vertex keeps class 0), and the labelled rules fall back to ``height`` there.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from panomap.device import compute_threads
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
    _, idx = tree.query(vertices, k=1, workers=compute_threads())
    return map_ids[labelled][idx].astype(np.uint8)


def field_labels(vertices: np.ndarray, semantics_fn: Callable[[np.ndarray], np.ndarray],
                 chunk: int = 262_144) -> np.ndarray:
    """The semantic head's arg-max train id at each vertex, queried in chunks."""
    out = np.empty(len(vertices), dtype=np.uint8)
    for s in range(0, len(vertices), chunk):
        out[s:s + chunk] = np.asarray(semantics_fn(vertices[s:s + chunk])).reshape(-1)
    return out


GEOMETRY_COLOURINGS = ("height", "normal")


def map_is_labelled(scene) -> bool:
    """Whether any map point carries a class (a map of unlabelled scans holds only id 0)."""
    return bool(np.any(np.asarray(scene.map_points()[1]) != IGNORE_TRAIN_ID))


def height_colors(vertices: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 viridis colours of z, spread over the 2nd-98th percentile of the heights."""
    from matplotlib import colormaps

    z = np.asarray(vertices, dtype=np.float64)[:, 2]
    if len(z) == 0:
        return np.zeros((0, 3), np.uint8)
    lo, hi = np.percentile(z, [2, 98])
    t = np.clip((z - lo) / max(hi - lo, 1e-9), 0.0, 1.0)
    return (colormaps["viridis"](t)[:, :3] * 255).round().astype(np.uint8)


def normal_colors(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of the unit vertex normals, (n + 1) / 2 as RGB (trimesh normals)."""
    import trimesh

    if len(faces) == 0:
        return np.full((len(vertices), 3), 128, np.uint8)
    normals = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
    return ((np.asarray(normals) + 1.0) * 127.5).clip(0, 255).round().astype(np.uint8)


def geometry_colors(vertices: np.ndarray, faces: np.ndarray, color_by: str) -> np.ndarray:
    if color_by == "height":
        return height_colors(vertices)
    if color_by == "normal":
        return normal_colors(vertices, faces)
    raise ConfigError(f"mesh.color_by '{color_by}' is not a geometry colouring; use "
                      f"{' or '.join(GEOMETRY_COLOURINGS)}.")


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

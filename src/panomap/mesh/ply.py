"""A binary PLY with per-vertex colour and class id that Open3D, MeshLab and trimesh open.

Vertices carry ``x y z`` (float32), ``red green blue`` (uchar, the SemanticKITTI colour) and
``semantic`` (uchar, the training id 0..19). Readers that do not know ``semantic`` skip it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.atomic import atomic_write


def vertex_records(vertices: np.ndarray, colors: np.ndarray, semantic: np.ndarray) -> np.ndarray:
    """The PLY vertex element: x y z (float32), red green blue and semantic (uchar)."""
    vdt = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"),
           ("blue", "u1"), ("semantic", "u1")]
    v = np.empty(len(vertices), dtype=vdt)
    for i, key in enumerate("xyz"):
        v[key] = vertices[:, i]
    for i, key in enumerate(("red", "green", "blue")):
        v[key] = colors[:, i]
    v["semantic"] = semantic
    return v


def write_semantic_ply(path: Path, vertices: np.ndarray, faces: np.ndarray,
                       colors: np.ndarray, semantic: np.ndarray) -> int:
    """Write the mesh atomically; returns the file size in bytes."""
    from plyfile import PlyData, PlyElement

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    v = vertex_records(vertices, colors, semantic)
    f = np.empty(len(faces), dtype=[("vertex_indices", "i4", (3,))])
    f["vertex_indices"] = faces
    data = PlyData([PlyElement.describe(v, "vertex"), PlyElement.describe(f, "face")])
    atomic_write(path, lambda tmp: data.write(str(tmp)))
    return path.stat().st_size


def read_ply(path: Path, what: str, elements: tuple[str, ...] = ("vertex",), **kwargs):
    """``PlyData.read`` that answers a missing, unreadable or incomplete file with a DataError
    naming it (``what`` says which file it should have been)."""
    from plyfile import PlyData, PlyParseError

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: {what} does not exist.")
    try:
        ply = PlyData.read(str(path), **kwargs)
    except (PlyParseError, ValueError, OSError) as err:
        raise DataError(f"{path}: cannot be read as the {what} ({err}).") from None
    for name in elements:
        if name not in ply:
            raise DataError(f"{path}: the {what} has no '{name}' element.")
    return ply


def read_semantic_ply(path: Path) -> dict[str, np.ndarray]:
    """``vertices``, ``faces``, ``colors`` and ``semantic`` of a PLY written above."""
    elements = ("vertex", "face")
    # All faces are triangles; telling plyfile so makes it read them as one array (much faster).
    try:
        ply = read_ply(path, "mesh file", elements,
                       known_list_len={"face": {"vertex_indices": 3}})
    except DataError:  # e.g. a PLY with other polygons: read it the general way
        ply = read_ply(path, "mesh file", elements)
    path = Path(path)
    v = ply["vertex"].data
    for key in ("x", "y", "z", "red", "green", "blue", "semantic"):
        if key not in v.dtype.names:
            raise DataError(f"{path}: has no per-vertex '{key}' property.")
    faces = np.vstack(ply["face"].data["vertex_indices"]) if len(ply["face"].data) else \
        np.zeros((0, 3), dtype=np.int64)
    return {
        "vertices": np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64),
        "faces": faces.astype(np.int64),
        "colors": np.stack([v["red"], v["green"], v["blue"]], axis=1),
        "semantic": np.asarray(v["semantic"]),
    }

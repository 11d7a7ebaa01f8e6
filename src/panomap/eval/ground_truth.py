"""The simulator's ground truth: ``DATA/ground_truth/points.ply`` (x, y, z, semantic_raw,
instance), the observed hit points; and ``DATA/ground_truth/mesh.ply``, the exact static surface
with a ``semantic_raw`` per face, which real data does not have."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.eval.surface import GTMesh
from panomap.io.labels import to_train_ids
from panomap.mesh.ply import SEMANTIC_RAW, read_mesh, read_ply, semantic_of

GT_MESH_NAME = "mesh.ply"
NO_GT_MESH = "no ground-truth mesh (ground_truth/mesh.ply), so protocol surface is skipped"


def load_gt_points(gt_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """World xyz (N, 3) and train ids (N,) of the ground-truth static points."""
    gt_dir = Path(gt_dir)
    path = gt_dir / "points.ply" if gt_dir.is_dir() else gt_dir
    v = read_ply(path, "ground-truth points.ply")["vertex"].data
    names = v.dtype.names or ()
    for key in ("x", "y", "z"):
        if key not in names:
            raise DataError(f"{path}: has no vertex property '{key}'.")
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
    if len(xyz) == 0:
        raise DataError(f"{path}: holds no points.")
    try:
        ids = to_train_ids(semantic_of(v, SEMANTIC_RAW, path, "vertex"))
    except ValueError as err:
        raise DataError(f"{path}: {err}.") from None
    return xyz, ids


def load_gt_mesh(gt_dir: Path) -> GTMesh | None:
    """The exact GT surface of a ground_truth folder, or None where it has none (real data, or
    ``gt_dir`` naming a points file rather than the folder)."""
    gt_dir = Path(gt_dir)
    path = gt_dir / GT_MESH_NAME
    if not gt_dir.is_dir() or not path.is_file():
        return None
    xyz, faces, _, f = read_mesh(path, "ground-truth mesh")
    if len(faces) == 0:
        raise DataError(f"{path}: the ground-truth mesh holds no triangles.")
    raw = None
    if SEMANTIC_RAW in (f.dtype.names or ()):  # a mesh without classes scores P/R/F only
        raw = semantic_of(f, SEMANTIC_RAW, path, "face")
    try:
        return GTMesh.from_raw(xyz, faces, raw)
    except (ValueError, IndexError) as err:  # a raw id outside the SemanticKITTI table
        raise DataError(f"{path}: {err}.") from None

"""The simulator's ground truth: ``DATA/ground_truth/points.ply`` (x, y, z, semantic_raw,
instance)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.labels import to_train_ids


def load_gt_points(gt_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """World xyz (N, 3) and train ids (N,) of the ground-truth static points."""
    from panomap.mesh.ply import SEMANTIC_RAW, read_ply, semantic_of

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

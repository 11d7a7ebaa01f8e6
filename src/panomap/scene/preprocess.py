"""What every consumer of a scan stream does before using a scan: keyframe selection, the range
window, dynamic-object removal, voxel thinning and the train ids.

panomap's keyframes (panomap.scene.stream) and the TSDF baseline (panomap.baseline.tsdf) both
read scans through these, so the two maps are built from the same points.
"""

from __future__ import annotations

import numpy as np

from panomap.config import DataConfig
from panomap.errors import DataError
from panomap.io.base import Scan
from panomap.io.labels import is_dynamic_or_outlier, to_train_ids
from panomap.io.voxels import first_per_voxel


def keyframe_indices(num_scans: int, every: int, max_scans: int | None = None) -> list[int]:
    """Every ``every``-th scan of the first ``max_scans`` (all when None)."""
    n = num_scans if max_scans is None else min(num_scans, max_scans)
    return list(range(0, n, every))


def usable_scan(scan: Scan, data: DataConfig) -> tuple[Scan, int]:
    """The returns inside the range window, less outliers and moving objects when
    ``data.remove_dynamic`` (and the scan is labelled), and how many of those were removed."""
    rng_m = np.linalg.norm(scan.points, axis=1)
    keep = (rng_m >= data.min_range_m) & (rng_m <= data.max_range_m)
    removed = 0
    if data.remove_dynamic and scan.semantic is not None:
        dyn = is_dynamic_or_outlier(scan.semantic)
        removed = int((keep & dyn).sum())
        keep &= ~dyn
    return scan.select(keep), removed


def thinned(scan: Scan, voxel_size_m: float | None) -> Scan:
    """One return per voxel (None keeps all): near-range returns are far denser than a map
    needs, and every point costs time in normals and k-d trees."""
    if voxel_size_m is None:
        return scan
    keep = np.zeros(len(scan.points), bool)
    keep[first_per_voxel(scan.points, voxel_size_m)] = True
    return scan.select(keep)


def scan_train_ids(scan: Scan) -> np.ndarray | None:
    """The scan's train ids (None when unlabelled); an unknown raw id is a DataError."""
    if scan.semantic is None:
        return None
    try:
        return to_train_ids(scan.semantic)
    except ValueError as err:
        raise DataError(f"{scan.path or f'scan {scan.index}'}: {err}.") from None

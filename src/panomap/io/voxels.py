"""The one voxel key: a point's voxel as one int64, 21 bits per axis (+-100 km at 0.1 m).

Keys sort like their (i, j, k) voxel indices, so ``np.unique`` on keys groups and orders voxels
the same way as on the index triples, at a fraction of the cost.
"""

from __future__ import annotations

import numpy as np

AXIS_BITS = 21
OFFSET = 1 << (AXIS_BITS - 1)  # indices are shifted to be non-negative
AXIS_MASK = (1 << AXIS_BITS) - 1


def voxel_keys(xyz: np.ndarray, voxel_size_m: float) -> np.ndarray:
    """One int64 per point naming its voxel of edge ``voxel_size_m``."""
    ijk = np.floor(np.asarray(xyz, np.float64) / voxel_size_m).astype(np.int64) + OFFSET
    return (ijk[:, 0] << (2 * AXIS_BITS)) | (ijk[:, 1] << AXIS_BITS) | ijk[:, 2]


def key_axis(keys: np.ndarray, axis: int) -> np.ndarray:
    """The non-negative (offset) voxel index along ``axis`` (0, 1, 2) of each key."""
    return (keys >> ((2 - axis) * AXIS_BITS)) & AXIS_MASK


def first_per_voxel(xyz: np.ndarray, voxel_size_m: float) -> np.ndarray:
    """Indices of one point per voxel (the first seen), in voxel order."""
    _, first = np.unique(voxel_keys(xyz, voxel_size_m), return_index=True)
    return first

"""A LiDAR scan as six pinhole depth images (the faces of a cube map around the sensor).

Open3D's VoxelBlockGrid integrates depth images only (isl-org/Open3D#7040), so each scan is
projected onto six 90-degree pinhole cameras sharing the sensor's origin; together they see every
direction once. A pixel keeps the nearest return that falls into it (a z-buffer). A LiDAR's
beams leave empty rows and columns in such an image, and Open3D skips every voxel that projects
onto an empty pixel, so gaps of up to ``fill_px`` pixels take the depth of the nearest return.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _face_rotation(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-from-LiDAR rotation of a camera looking along ``forward`` (Open3D: x right,
    y down, z forward)."""
    right = np.cross(forward, up)
    return np.stack([right, -up, forward]).astype(np.float64)


_X, _Y, _Z = np.eye(3)
FACE_ROTATIONS = np.stack([
    _face_rotation(_X, _Z), _face_rotation(-_X, _Z), _face_rotation(_Y, _Z),
    _face_rotation(-_Y, _Z), _face_rotation(_Z, _X), _face_rotation(-_Z, _X),
])


@dataclass
class Face:
    depth_m: np.ndarray  # (W, W) float32, 0 where no return
    intrinsic: np.ndarray  # (3, 3)
    cam_from_lidar: np.ndarray  # (4, 4)


def intrinsic_matrix(width_px: int) -> np.ndarray:
    """A 90-degree pinhole: the image edges lie at +-45 degrees."""
    f = width_px / 2.0
    c = (width_px - 1) / 2.0
    return np.array([[f, 0, c], [0, f, c], [0, 0, 1]], dtype=np.float64)


def depth_face(points: np.ndarray, rotation: np.ndarray, width_px: int) -> np.ndarray:
    """The z-buffered depth image (metres, 0 = empty) of sensor-frame points for one face."""
    k = intrinsic_matrix(width_px)
    pc = points.astype(np.float64) @ rotation.T
    z = pc[:, 2]
    front = z > 1e-3
    pc, z = pc[front], z[front]
    u = np.round(k[0, 0] * pc[:, 0] / z + k[0, 2]).astype(np.int64)
    v = np.round(k[1, 1] * pc[:, 1] / z + k[1, 2]).astype(np.int64)
    inside = (u >= 0) & (u < width_px) & (v >= 0) & (v < width_px)
    u, v, z = u[inside], v[inside], z[inside]
    img = np.zeros((width_px, width_px), dtype=np.float32)
    if len(z) == 0:
        return img
    key = v * width_px + u
    order = np.lexsort((z, key))  # by pixel, nearest first
    key, z = key[order], z[order]
    first = np.ones(len(key), dtype=bool)
    first[1:] = key[1:] != key[:-1]
    img.reshape(-1)[key[first]] = z[first]
    return img


def fill_gaps(depth: np.ndarray, fill_px: int) -> np.ndarray:
    """Empty pixels within ``fill_px`` of a return take that return's depth (nearest pixel)."""
    from scipy.ndimage import distance_transform_edt

    empty = depth <= 0
    if fill_px <= 0 or not empty.any() or empty.all():
        return depth
    dist, (iy, ix) = distance_transform_edt(empty, return_indices=True)
    out = depth[iy, ix]
    out[dist > fill_px] = 0.0
    return out


def cube_faces(points: np.ndarray, width_px: int, fill_px: int = 0) -> list[Face]:
    """The non-empty faces of a scan (sensor frame) as depth images with their cameras."""
    k = intrinsic_matrix(width_px)
    faces = []
    for rot in FACE_ROTATIONS:
        depth = depth_face(points, rot, width_px)
        if not depth.any():
            continue
        depth = fill_gaps(depth, fill_px)
        t = np.eye(4)
        t[:3, :3] = rot
        faces.append(Face(depth, k, t))
    return faces

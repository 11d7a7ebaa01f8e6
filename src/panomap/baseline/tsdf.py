"""The TSDF baseline: Open3D VoxelBlockGrid fusion of the same keyframes panomap maps.

Keyframes (every ``keyframe_every``-th scan), range limits and dynamic-object removal are the
ones of the mapping config. Each scan is integrated face by face as cube-map depth images
(see :mod:`panomap.baseline.cubemap`); Open3D does the fusion and the meshing. Vertices are
labelled by the paper's rule, the class of the nearest integrated labelled point.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from panomap.baseline.cubemap import cube_faces
from panomap.config import DataConfig
from panomap.io.voxels import first_per_voxel
from panomap.scene.preprocess import keyframe_indices, scan_train_ids, usable_scan

BYTES_PER_VOXEL = 4 + 4  # float32 tsdf + float32 weight


@dataclass
class TsdfResult:
    vertices: np.ndarray
    faces: np.ndarray
    label_xyz: np.ndarray  # labelled integrated points (voxel-downsampled) for nearest labels
    label_ids: np.ndarray
    num_blocks: int
    block_bytes: int
    seconds: float
    num_keyframes: int

    @property
    def memory_bytes(self) -> int:
        """What the map really holds: allocated hash-map blocks x bytes of one block."""
        return self.num_blocks * self.block_bytes


def keyframe_points(scan, data: DataConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """Sensor-frame points of a scan after range limits and dynamic removal, plus train ids
    (the same filtering as panomap's keyframes)."""
    scan, _ = usable_scan(scan, data)
    return scan.points, scan_train_ids(scan)


def _voxel_first(xyz: np.ndarray, ids: np.ndarray, voxel_m: float):
    """One labelled point per voxel (the first seen) to bound the label memory."""
    first = first_per_voxel(xyz, voxel_m)
    return xyz[first], ids[first]


def _new_grid(voxel_m: float, block_res: int, block_count: int):
    import open3d as o3d
    import open3d.core as o3c

    return o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
        attr_channels=((1,), (1,)), voxel_size=voxel_m, block_resolution=block_res,
        block_count=block_count, device=o3c.Device("CPU:0"))


def _integrate_scan(vbg, points: np.ndarray, pose: np.ndarray, face_px: int, fill_px: int,
                    max_range_m: float, trunc_mult: float) -> None:
    import open3d as o3d
    import open3d.core as o3c

    lidar_from_world = np.linalg.inv(pose)
    for face in cube_faces(points, face_px, fill_px):
        depth = o3d.t.geometry.Image(o3c.Tensor(face.depth_m[..., None]))
        k = o3c.Tensor(face.intrinsic, o3c.float64)
        ext = o3c.Tensor(face.cam_from_lidar @ lidar_from_world, o3c.float64)
        coords = vbg.compute_unique_block_coordinates(depth, k, ext, 1.0, max_range_m,
                                                      trunc_mult)
        vbg.integrate(coords, depth, k, ext, 1.0, max_range_m, trunc_mult)


def run_tsdf(dataset, data: DataConfig, keyframe_every: int = 3, voxel_m: float = 0.1,
             block_res: int = 8, trunc_voxel_multiplier: float = 4.0, face_px: int = 256,
             fill_px: int = 2, weight_threshold: float = 1.0, progress: bool = True
             ) -> TsdfResult:
    """Fuse the keyframes of ``dataset`` into a VoxelBlockGrid and mesh it."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    keys = keyframe_indices(len(dataset), keyframe_every, data.max_scans)
    vbg = _new_grid(voxel_m, block_res, block_count=20_000)
    lab_xyz, lab_ids = [np.zeros((0, 3))], [np.zeros(0, np.uint8)]
    for i in tqdm(keys, desc="tsdf keyframes", disable=not progress):
        scan = dataset[i]
        pts, ids = keyframe_points(scan, data)
        if len(pts) == 0:
            continue
        _integrate_scan(vbg, pts, scan.pose, face_px, fill_px, data.max_range_m,
                        trunc_voxel_multiplier)
        if ids is not None:
            world = pts.astype(np.float64) @ scan.pose[:3, :3].T + scan.pose[:3, 3]
            lab_xyz.append(world)
            lab_ids.append(ids)
            if sum(len(a) for a in lab_xyz) > 4_000_000:  # keep the label memory bounded
                x, lab = _voxel_first(np.concatenate(lab_xyz), np.concatenate(lab_ids), voxel_m)
                lab_xyz, lab_ids = [x], [lab]
    mesh = vbg.extract_triangle_mesh(weight_threshold=weight_threshold).to_legacy()
    xyz, ids = _voxel_first(np.concatenate(lab_xyz), np.concatenate(lab_ids), voxel_m)
    vertices, faces = canonical_mesh(np.asarray(mesh.vertices),
                                     np.asarray(mesh.triangles, dtype=np.int64))
    return TsdfResult(vertices, faces, xyz, ids, int(vbg.hashmap().size()),
                      block_res**3 * BYTES_PER_VOXEL, time.perf_counter() - t0, len(keys))


def canonical_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with its vertices sorted by position and its faces by vertex ids.

    Open3D extracts the triangles on several threads, so from run to run the same triangles
    come in another order, and the points sampled from the mesh for scoring change with it
    (F@0.5 by ~0.1 point on the tiny city). Sorted, the mesh and its scores repeat byte for byte.
    Each face keeps its winding: it is only rotated to start at its smallest vertex id.
    """
    order = np.lexsort(vertices.T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    f = rank[faces]
    first = np.argmin(f, axis=1)
    rows = np.arange(len(f))[:, None]
    f = f[rows, (first[:, None] + np.arange(3)) % 3]
    return vertices[order], f[np.lexsort(f.T[::-1])]

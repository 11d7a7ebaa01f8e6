"""From the LiDAR stream to training keyframes.

Every ``keyframe_every``-th scan is a keyframe. Before it is used, returns outside the sensor's
range window, outliers (raw 1) and moving objects (raw 252-259) are removed
(panomap.scene.preprocess, shared with the TSDF baseline); normals are
estimated per scan with Open3D in the sensor frame and oriented towards the sensor (so the SDF
gradient, which points into free space, should agree with them); points outside the
normalisation bounds are dropped and counted. Unlabelled scans train geometry only (label 0).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from panomap.config import DataConfig, SamplingConfig
from panomap.io.base import Dataset, Scan
from panomap.scene.normalize import Normalizer
from panomap.scene.preprocess import scan_train_ids, thinned, usable_scan


@dataclass
class Keyframe:
    scan_index: int
    number: int  # 0, 1, 2, ... among keyframes
    xyz: np.ndarray  # (N,3) float32 world metres
    normal: np.ndarray  # (N,3) float32 unit, world frame, towards the sensor
    label: np.ndarray  # (N,) uint8 train ids, 0 = unlabelled / ignored
    near_instance: np.ndarray  # (N,) bool: within instance_radius_m of an instance-class point
    sensor_m: np.ndarray  # (3,) sensor position, world
    dropped_out_of_bounds: int
    removed_dynamic: int

    def as_points(self) -> dict[str, np.ndarray]:
        return {
            "xyz": self.xyz,
            "normal": self.normal,
            "label": self.label,
            "near_instance": self.near_instance,
            "keyframe": np.full(len(self.xyz), self.number, np.int32),
        }


def estimate_normals(points_sensor: np.ndarray, knn: int, radius_m: float) -> np.ndarray:
    """Per-scan normals with Open3D, flipped to face the sensor at the origin."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points_sensor.astype(np.float64)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius_m, max_nn=knn))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    return np.asarray(pcd.normals, dtype=np.float32)


def near_instance_mask(xyz: np.ndarray, label: np.ndarray, ids: tuple, radius_m: float):
    """Points within ``radius_m`` of a point of an instance class (cars, poles, trunks, signs)."""
    seeds = np.isin(label, np.asarray(ids, dtype=np.uint8))
    if not seeds.any():
        return seeds
    if radius_m <= 0:
        return seeds
    dist, _ = cKDTree(xyz[seeds]).query(xyz, k=1, distance_upper_bound=radius_m)
    return np.isfinite(dist)


def prepare_keyframe(
    scan: Scan, number: int, data: DataConfig, sampling: SamplingConfig, norm: Normalizer
) -> Keyframe:
    scan, removed = usable_scan(scan, data)
    scan = thinned(scan, sampling.keyframe_voxel_size_m)
    normals_s = estimate_normals(scan.points, sampling.normal_knn, sampling.normal_radius_m)
    xyz = scan.points_world()
    inside = norm.inside(xyz)
    normal = normals_s @ scan.pose[:3, :3].T.astype(np.float32)
    label = scan_train_ids(scan)
    if label is None:
        label = np.zeros(len(xyz), np.uint8)
    xyz, normal, label = xyz[inside].astype(np.float32), normal[inside], label[inside]
    near = near_instance_mask(xyz, label, sampling.instance_train_ids, sampling.instance_radius_m)
    return Keyframe(
        scan_index=scan.index, number=number, xyz=xyz, normal=normal, label=label,
        near_instance=near, sensor_m=scan.pose[:3, 3].copy(),
        dropped_out_of_bounds=int((~inside).sum()), removed_dynamic=removed,
    )


def iter_keyframes(
    dataset: Dataset, indices: list[int], start: int, data: DataConfig,
    sampling: SamplingConfig, norm: Normalizer,
) -> Iterator[Keyframe]:
    """Keyframes ``start, start+1, ...`` of ``indices`` (only keyframe scans are read)."""
    for number in range(start, len(indices)):
        yield prepare_keyframe(dataset[indices[number]], number, data, sampling, norm)

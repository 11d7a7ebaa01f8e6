"""A ray-cast test street (ground, a wall, a car-sized box) and tests of the keyframe stream.

The helpers here are imported by the other tests/test_scene_*.py files.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from panomap.config import DataConfig, SamplingConfig
from panomap.io.base import Scan
from panomap.io.preprocess import keyframe_indices
from panomap.scene.normalize import bounds_from_poses
from panomap.scene.stream import prepare_keyframe

ROAD, BUILDING, CAR, MOVING_CAR, OUTLIER = 40, 50, 10, 252, 1
WALL_X = 12.0


def street_meshes():
    """(mesh, raw id) pairs: a 60x30 m ground, a wall at x = WALL_X, a 4x2x1.5 m box."""
    import open3d as o3d

    ground = o3d.geometry.TriangleMesh.create_box(60.0, 30.0, 0.2).translate((-30, -15, -0.2))
    wall = o3d.geometry.TriangleMesh.create_box(0.5, 30.0, 6.0).translate((WALL_X, -15, 0))
    car = o3d.geometry.TriangleMesh.create_box(4.0, 2.0, 1.5).translate((2.0, 3.0, 0.0))
    return [(ground, ROAD), (wall, BUILDING), (car, CAR)]


def raycast_scan(position: np.ndarray, beams: int = 24, azimuths: int = 360) -> tuple:
    """Hits of a spinning LiDAR at ``position``: (points in sensor frame, raw labels)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    labels = [scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m)) for m, _ in
              street_meshes()]
    raw_of = {gid: raw for gid, (_, raw) in zip(labels, street_meshes(), strict=True)}
    el = np.deg2rad(np.linspace(-25.0, 5.0, beams))
    az = np.deg2rad(np.arange(azimuths) * 360.0 / azimuths)
    e, a = np.meshgrid(el, az)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    rays = np.hstack([np.tile(position, (len(d), 1)), d]).astype(np.float32)
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy()
    ok = np.isfinite(t) & (t < 60.0)
    pts = d[ok] * t[ok, None]
    gid = ans["geometry_ids"].numpy()[ok]
    raw = np.array([raw_of[int(g)] for g in gid], dtype=np.uint16)
    return pts.astype(np.float32), raw


class StreetDataset:
    """An in-memory :class:`panomap.io.base.Dataset` of ray-cast scans along the x axis."""

    name: ClassVar[str] = "street"

    def __init__(self, num_scans: int = 6, step_m: float = 1.0, labelled: bool = True,
                 beams: int = 24, azimuths: int = 360):
        self.positions = [np.array([-6.0 + i * step_m, 0.0, 1.7]) for i in range(num_scans)]
        self.labelled, self.beams, self.azimuths = labelled, beams, azimuths

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def poses(self) -> np.ndarray:
        out = np.tile(np.eye(4), (len(self), 1, 1))
        out[:, :3, 3] = np.array(self.positions)
        return out

    @property
    def root(self) -> Path:
        return Path("/nonexistent/street")

    def num_labelled(self) -> int:
        return len(self) if self.labelled else 0

    def __getitem__(self, index: int) -> Scan:
        pts, raw = raycast_scan(self.positions[index], self.beams, self.azimuths)
        return Scan(index=index, points=pts, remission=np.zeros(len(pts), np.float32),
                    pose=self.poses[index], semantic=raw if self.labelled else None)


def surface_truth(n: int = 2000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Held-out surface points seen by the sensors: ground near the road, the wall's face."""
    rng = np.random.default_rng(seed)
    g = np.c_[rng.uniform(-8, 8, n), rng.uniform(-6, 6, n), np.zeros(n)]
    w = np.c_[np.full(n, WALL_X), rng.uniform(-5, 5, n), rng.uniform(0.3, 3.0, n)]
    return np.vstack([g, w]), np.r_[np.full(n, 9), np.full(n, 13)].astype(np.uint8)


def test_keyframes_every_third_scan():
    assert keyframe_indices(10, 3) == [0, 3, 6, 9]
    assert keyframe_indices(10, 3, max_scans=5) == [0, 3]


def test_prepare_keyframe_removes_dynamic_and_orients_normals():
    ds = StreetDataset(num_scans=1)
    scan = ds[0]
    sem = scan.semantic.copy()
    sem[:50], sem[50:60] = MOVING_CAR, OUTLIER
    scan.semantic = sem
    norm = bounds_from_poses(ds.poses, 80.0)
    kf = prepare_keyframe(scan, 0, DataConfig(min_range_m=0.5), SamplingConfig(), norm)
    assert kf.removed_dynamic == 60
    # Normals face the sensor: (sensor - p) . n > 0 for (nearly) all points.
    facing = np.einsum("ij,ij->i", kf.sensor_m - kf.xyz, kf.normal)
    assert (facing > 0).mean() > 0.99
    ground = kf.label == 9
    assert np.median(kf.normal[ground, 2]) > 0.99
    assert kf.near_instance[kf.label == 1].all() and not kf.near_instance[ground].all()


def test_points_outside_bounds_are_dropped_and_counted():
    ds = StreetDataset(num_scans=1)
    scan = ds[0]
    from panomap.scene.normalize import Normalizer

    norm = Normalizer(np.array([-30.0, -30.0, -5.0]), np.array([5.0, 30.0, 20.0]))
    kf = prepare_keyframe(scan, 0, DataConfig(min_range_m=0.5), SamplingConfig(), norm)
    outside = (scan.points_world()[:, 0] > 5.0).sum()
    assert kf.dropped_out_of_bounds == outside > 0
    assert kf.xyz[:, 0].max() <= 5.0


def test_bad_bounds_are_a_config_error():
    from panomap.errors import ConfigError
    from panomap.scene.normalize import make_normalizer

    with pytest.raises(ConfigError, match="bounds_min_m"):
        make_normalizer((0, 0, 0), None, np.tile(np.eye(4), (2, 1, 1)), 80.0)


def write_street(root: Path, num_scans: int = 6, beams: int = 16, azimuths: int = 180) -> Path:
    """Write the ray-cast street as a SemanticKITTI sequence ``root/sequences/00``."""
    from panomap.io.semantic_kitti import write_calib, write_poses, write_scan, write_times

    ds = StreetDataset(num_scans=num_scans, beams=beams, azimuths=azimuths)
    seq = root / "sequences" / "00"
    for i in range(num_scans):
        scan = ds[i]
        write_scan(seq, i, scan.points, scan.remission, scan.semantic,
                   np.zeros(len(scan), np.uint16))
    write_poses(seq, ds.poses, np.eye(4))
    write_calib(seq, np.eye(4))
    write_times(seq, np.arange(num_scans) * 0.1)
    return root


def test_keyframe_voxel_downsampling_keeps_one_return_per_voxel():
    from panomap.io.voxels import voxel_keys as voxel_hash

    ds = StreetDataset(num_scans=1)
    norm = bounds_from_poses(ds.poses, 80.0)
    full = prepare_keyframe(ds[0], 0, DataConfig(min_range_m=0.5),
                            SamplingConfig(keyframe_voxel_size_m=None), norm)
    thin = prepare_keyframe(ds[0], 0, DataConfig(min_range_m=0.5),
                            SamplingConfig(keyframe_voxel_size_m=0.5), norm)
    assert len(thin.xyz) < len(full.xyz) / 2
    sensor = thin.xyz - thin.sensor_m  # identity rotation: sensor frame = world - position
    assert len(np.unique(voxel_hash(sensor, 0.5))) == len(thin.xyz)


def test_unlabelled_scans_train_geometry_only():
    ds = StreetDataset(num_scans=1, labelled=False)
    norm = bounds_from_poses(ds.poses, 80.0)
    kf = prepare_keyframe(ds[0], 0, DataConfig(min_range_m=0.5), SamplingConfig(), norm)
    assert len(kf.xyz) > 1000 and np.all(kf.label == 0) and not kf.near_instance.any()

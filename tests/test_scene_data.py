"""A ray-cast test street (ground, a wall, a car-sized box) and tests of the keyframe stream.

The helpers here are imported by the other tests/test_scene_*.py files.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import MOVING_CAR, OUTLIER, StreetDataset

from panomap.config import DataConfig, SamplingConfig
from panomap.scene.normalize import bounds_from_poses
from panomap.scene.preprocess import keyframe_indices
from panomap.scene.stream import prepare_keyframe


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

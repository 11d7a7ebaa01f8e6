"""The simulated LiDAR against geometry whose ranges are known in closed form."""

from __future__ import annotations

import numpy as np

from panomap.sim import geometry as g
from panomap.sim.lidar import LidarModel, MeshScene, scan


def _wall_scene(distance: float) -> MeshScene:
    # A 4 m thick box whose near face is the plane x = distance, 40 m wide and 60 m tall.
    return MeshScene([g.box((distance + 2.0, 0.0), -30.0, (4.0, 40.0, 60.0), semantic=50,
                            instance=7)])


def test_ray_against_known_box_returns_exact_range_within_noise():
    lidar = LidarModel()
    pose = np.eye(4)
    res = scan(lidar, lidar.directions(), pose, _wall_scene(10.0), MeshScene([]),
               np.random.default_rng(0))
    assert len(res.points) > 5000
    d = res.points / np.linalg.norm(res.points, axis=1, keepdims=True)
    expected = 10.0 / d[:, 0]  # range along each ray to the plane x = 10
    residual = np.linalg.norm(res.points, axis=1) - expected
    assert abs(residual.mean()) < 0.003
    assert 0.015 < residual.std() < 0.025  # the 2 cm range noise, not more, not less
    assert np.all(res.semantic == 50) and np.all(res.instance == 7)
    # The noise-free ground truth lies on the plane itself.
    assert np.abs(res.static_world[:, 0] - 10.0).max() < 1e-4
    assert np.all((res.remission >= 0) & (res.remission < 1))


def test_moving_geometry_occludes_static_and_is_labelled_as_such():
    lidar = LidarModel(base_dropout=0.0)
    mover = MeshScene([g.box((5.0, 0.0), -1.0, (1.0, 2.0, 2.0), semantic=252, instance=1000)])
    res = scan(lidar, lidar.directions(), np.eye(4), _wall_scene(10.0), mover,
               np.random.default_rng(1))
    moving = res.semantic == 252
    assert moving.sum() > 50
    assert np.all(res.instance[moving] == 1000)
    # Moving hits are closer than the wall, and never enter the static ground truth.
    assert np.all(res.points[moving, 0] < 5.6)
    assert np.all(np.abs(res.static_world[:, 0] - 10.0) < 1e-4)


def test_beam_pattern_is_hdl64_like():
    lidar = LidarModel()
    el = lidar.elevations_deg
    assert len(el) == 64 and lidar.azimuth_steps == 2048
    assert abs(el.max() - 2.0) < 0.15 and abs(el.min() + 24.8) < 0.15
    d = lidar.directions()
    assert d.shape == (64 * 2048, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)


def test_ranges_outside_the_sensor_limits_are_not_returned():
    lidar = LidarModel()
    far = scan(lidar, lidar.directions(), np.eye(4), _wall_scene(85.0), MeshScene([]),
               np.random.default_rng(2))
    assert len(far.points) == 0


def test_beams_reach_into_foliage():
    lidar = LidarModel()
    hedge = MeshScene([g.box((12.0, 0.0), -30.0, (4.0, 40.0, 60.0), semantic=70)])
    res = scan(lidar, lidar.directions(), np.eye(4), hedge, MeshScene([]),
               np.random.default_rng(3))
    d = res.points / np.linalg.norm(res.points, axis=1, keepdims=True)
    excess = np.linalg.norm(res.points, axis=1) - 10.0 / d[:, 0]
    assert 0.15 < excess.mean() < 0.3  # ~0.25 m mean depth into the leaves
    assert excess.max() < 0.6 + 0.1 and np.percentile(excess, 5) > -0.05

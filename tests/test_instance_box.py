"""Box-frame transforms, box fitting from partial car points, and KITTI detections."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.config import InstanceConfig
from panomap.errors import DataError
from panomap.instance.box import CarBox
from panomap.instance.detections import read_detections
from panomap.instance.extract import fit_box
from panomap.instance.sdf_samples import UNIT_EXTENT
from panomap.sim.cars import make_car


def test_box_frame_round_trips() -> None:
    box = CarBox(np.array([10.0, -4.0, 0.8]), np.array([4.5, 1.8, 1.5]), 2.3)
    pts = np.random.default_rng(0).normal(size=(50, 3)) * 3 + box.center
    assert np.allclose(box.from_box(box.to_box(pts)), pts)
    assert np.allclose(box.from_unit(box.to_unit(pts)), pts)
    # The forward axis maps onto +x, and the box length onto UNIT_EXTENT.
    front = box.center + 2.25 * np.array([np.cos(2.3), np.sin(2.3), 0.0])
    assert np.allclose(box.to_unit(front[None]), [[UNIT_EXTENT / 2, 0, 0]])
    T = box.world_from_box()
    local = box.to_box(pts)
    assert np.allclose((np.c_[local, np.ones(50)] @ T.T)[:, :3], pts)
    flipped = box.flipped()
    assert np.allclose(flipped.to_box(pts)[:, :2], -local[:, :2])


def _world_car_points(yaw: float, keep_side: float | None):
    car = make_car(1_000_007, "sedan")
    pts, _ = car.mesh.sample(20000, return_index=True)
    if keep_side is not None:  # only the side facing the sensor (+y or -y of the car) is seen
        pts = pts[pts[:, 1] * keep_side > 0]
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return car, pts @ R.T + np.array([5.0, 2.0, 0.0])


def test_box_fit_recovers_a_full_car() -> None:
    car, world = _world_car_points(0.7, None)
    box = fit_box(world, np.zeros_like(world), ground_z=0.0)
    assert np.angle(np.exp(2j * (box.yaw - 0.7))) == pytest.approx(0.0, abs=0.03)
    assert np.allclose(box.size, car.size_m, atol=0.05)
    assert np.allclose(box.center, [5.0, 2.0, car.size_m[2] / 2], atol=0.05)


def test_sparse_side_grows_away_from_the_sensor() -> None:
    car, world = _world_car_points(0.0, keep_side=1.0)  # the car's left (+y) side is seen
    world = world[world[:, 1] > 2.0 + 0.7]  # a thin sliver of it, so the width is too small
    sensor = np.tile([5.0, 12.0, 1.7], (len(world), 1))  # the sensor is on the +y side
    box = fit_box(world, sensor, ground_z=0.0, limits=InstanceConfig(min_width_m=1.8))
    assert box.size[1] == pytest.approx(1.8)
    near_face = box.center[1] + box.size[1] / 2
    assert near_face == pytest.approx(world[:, 1].max(), abs=1e-3)  # the seen face stays put


def test_kitti_tracking_detections_become_lidar_boxes(tmp_path) -> None:
    # KITTI's velodyne->camera rotation (x fwd, y left, z up -> x right, y down, z fwd).
    tr = np.array([[0, -1, 0, 0], [0, 0, -1, -0.08], [1, 0, 0, -0.27], [0, 0, 0, 1.0]])
    # A car 10 m ahead in the camera frame, facing the camera's x axis (ry = 0), 1.5 m tall.
    path = tmp_path / "dets.txt"
    path.write_text("0 3 Car 0 0 0 0 0 50 50 1.5 1.8 4.5 0.0 1.0 10.0 0.0 0.9\n"
                    "0 4 Pedestrian 0 0 0 0 0 5 5 1.7 0.5 0.5 1 1 5 0\n")
    dets = read_detections(path, tr)
    assert len(dets) == 1 and dets[0].track_id == 3
    box = dets[0].box
    assert np.allclose(box.size, [4.5, 1.8, 1.5])
    # Camera (0, 1 - 0.75, 10) -> LiDAR: x = z + 0.27, y = -x, z = -(y + 0.08).
    assert np.allclose(box.center, [10.27, 0.0, -0.33])
    assert np.angle(np.exp(1j * (box.yaw + np.pi / 2))) == pytest.approx(0.0, abs=1e-9)
    path.write_text("0 3 Car 0 0\n")
    with pytest.raises(DataError, match="line 1"):
        read_detections(path, tr)

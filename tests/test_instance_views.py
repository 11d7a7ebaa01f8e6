"""Simulated drive-by views of one car: points on its surface, on the sensor's side only."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.instance.views import ViewSettings, drive_by, perturb_box
from panomap.sim.cars import make_car


def test_drive_by_sees_the_near_side_of_the_car_only() -> None:
    car = make_car(3, "sedan")
    yaw, xy = 0.6, (5.0, 2.0)
    view = drive_by(car.mesh, ViewSettings(num_scans=3), yaw=yaw, xy=xy)
    assert len(view.points) > 1000 and view.origins.shape == view.points.shape
    local = view.box.to_box(view.points)
    assert np.all(np.abs(local) < view.box.size / 2 + 0.1)  # on the car (2 cm noise)
    assert np.mean(local[:, 1] < 0) > 0.8  # the track is on the car's right (-y); ends seen too
    assert np.allclose(view.box.size, car.mesh.extents)
    assert view.box.yaw == pytest.approx(yaw)
    one = drive_by(car.mesh, ViewSettings(track_m=0.0), yaw=yaw, xy=xy)
    assert np.ptp(one.origins, axis=0).max() == 0.0  # a single scan abeam: one side only
    assert np.mean(view.box.to_box(one.points)[:, 1] < 0) > 0.97


def test_perturb_box_moves_turns_and_scales_by_the_given_amounts() -> None:
    view = drive_by(make_car(1, "van").mesh, ViewSettings(num_scans=1))
    box = view.box
    bad = perturb_box(box, yaw_err_rad=0.1, shift_m=0.3, size_err=-0.1, seed=4)
    assert np.linalg.norm(bad.center - box.center) == pytest.approx(0.3)
    assert bad.center[2] == box.center[2]
    assert np.allclose(bad.size, 0.9 * box.size)
    assert bad.yaw == pytest.approx(box.yaw + 0.1)

"""Cars stand on the ground: the free space below it, and taller boxes for cut-off tops."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from panomap.config import InstanceConfig
from panomap.eval.metrics import reconstruction_metrics
from panomap.instance.box import CarBox
from panomap.instance.extract import fit_box
from panomap.instance.fit import fit_car
from panomap.instance.ground import ground_points, height_candidates, top_is_censored, with_height
from panomap.instance.pipeline import resolve_prior
from panomap.instance.prior import CarPrior
from panomap.instance.views import ViewSettings, drive_by, place
from panomap.mesh.sample import sample_mesh_points
from panomap.sim.cars import HELDOUT_SEED_BASE, make_car, make_primitive_car


@pytest.fixture(scope="module")
def prior() -> CarPrior:
    return CarPrior.load(resolve_prior("priors/car.safetensors"))


BOX = CarBox(np.array([3.0, -2.0, 1.05]), np.array([6.0, 2.1, 2.1]), 0.7)  # floor at z = 0


def _wall(top_deg: float, roof_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A vertical wall 10 m ahead of a sensor at the origin, up to ``top_deg`` of elevation, and
    a flat roof ``roof_m`` deep on top of it."""
    top = 10.0 * np.tan(np.radians(top_deg))
    y, z = np.meshgrid(np.linspace(-1.0, 1.0, 41), np.linspace(-1.0, top, 41))
    pts = [np.stack([np.full(y.size, 10.0), y.ravel(), z.ravel()], axis=1)]
    if roof_m > 0:
        x, y = np.meshgrid(np.linspace(10.0, 10.0 + roof_m, 41), np.linspace(-1.0, 1.0, 41))
        pts.append(np.stack([x.ravel(), y.ravel(), np.full(x.size, top)], axis=1))
    pts = np.concatenate(pts)
    return pts, np.zeros_like(pts)


def test_a_wall_up_to_the_top_beam_means_the_top_is_cut_off() -> None:
    assert top_is_censored(*_wall(1.9), top_elevation_deg=2.0)
    assert not top_is_censored(*_wall(1.0), top_elevation_deg=2.0)  # below the top beam
    assert not top_is_censored(*_wall(1.9, roof_m=2.0), top_elevation_deg=2.0)  # a roof: seen


def test_taller_boxes_stand_on_the_same_floor() -> None:
    tall = with_height(BOX, 2.7)
    assert tall.size[2] == pytest.approx(2.7)
    assert tall.center[2] - tall.size[2] / 2 == pytest.approx(0.0)
    assert np.allclose(tall.center[:2], BOX.center[:2]) and tall.yaw == BOX.yaw
    cut = height_candidates(BOX, *_wall(1.9), 2.0, (0.2, 0.4))
    assert [round(float(b.size[2]), 3) for b in cut] == [2.1, 2.3, 2.5]
    assert height_candidates(BOX, *_wall(1.0), 2.0, (0.2, 0.4)) == [BOX]
    assert height_candidates(BOX, *_wall(1.9), 2.0, ()) == [BOX]
    assert height_candidates(BOX, _wall(1.9)[0], None, 2.0, (0.2,)) == [BOX]


def test_ground_points_lie_below_the_floor_under_the_footprint() -> None:
    g = ground_points(BOX, 0.03)
    assert np.allclose(g[:, 2], -0.03)
    local = BOX.to_box(g)
    assert np.abs(local[:, 0]).max() == pytest.approx(3.2)  # the footprint grown by 0.2 m
    assert np.abs(local[:, 1]).max() == pytest.approx(1.25)
    assert len(g) >= 30 * 11


def test_a_truck_taller_than_the_top_beam_is_completed_closer_with_taller_boxes(prior) -> None:
    torch.set_num_threads(1)
    car = make_car(HELDOUT_SEED_BASE + 11, "truck")  # 2.4-2.95 m: above the top beam at 5 m
    yaw, xy = 0.3, (10.0, -4.0)
    view = drive_by(car.mesh, ViewSettings(seed=0), yaw=yaw, xy=xy)
    box = fit_box(view.points, view.origins, ground_z=0.0)
    assert box.size[2] < car.size_m[2] - 0.3  # the points stop at the top beam
    whole = sample_mesh_points(place(car.mesh, yaw, xy), 10000, seed=4)
    cfg = InstanceConfig(fit_iterations=40, fit_max_points=800, grid_resolution=32,
                         observed_union_m=0.0)
    error = {}
    for extra in ((), cfg.censored_height_extra_m):
        tall = cfg.model_copy(update={"censored_height_extra_m": extra})
        got = fit_car(prior, box, view.points, view.origins, tall)
        assert got is not None
        error[extra] = reconstruction_metrics(sample_mesh_points(got.mesh, 10000), whole,
                                              0.1)["chamfer_l1_m"]
        if extra:
            assert got.box.size[2] > box.size[2] + 0.3  # a taller box won
    assert error[cfg.censored_height_extra_m] < error[()] - 0.02  # metres


def test_free_space_below_the_ground_lifts_a_sunk_completion(prior) -> None:
    torch.set_num_threads(1)
    car = make_primitive_car(HELDOUT_SEED_BASE + 500_000)  # boxes and cylinders: not its family
    yaw = float(np.random.default_rng(0).uniform(-np.pi, np.pi))
    view = drive_by(car.mesh, ViewSettings(seed=0), yaw=yaw, xy=(10.0, -4.0))
    box = fit_box(view.points, view.origins, ground_z=0.0)
    # The loss picks the heading here, as when this test was written: by the residual, a fit
    # that sinks only 3 cm wins, and this test is about the ground term, not the heading.
    cfg = InstanceConfig(fit_iterations=60, fit_max_points=1000, grid_resolution=48,
                         observed_union_m=0.0, fit_select_by="loss")
    bottom = {}
    for depth in (None, 0.03):
        ground = cfg.model_copy(update={"fit_ground_depth_m": depth})
        got = fit_car(prior, box, view.points, view.origins, ground)
        assert got is not None
        bottom[depth] = got.mesh.bounds[0, 2]
    assert bottom[None] < -0.05  # without it, this shape sinks into the road
    assert bottom[0.03] > bottom[None] + 0.03 and bottom[0.03] > -0.04

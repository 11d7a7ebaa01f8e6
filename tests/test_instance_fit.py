"""Fitting the shipped prior to a partial car: the front/back flip is found, the car completed."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from panomap.config import InstanceConfig
from panomap.eval.metrics import reconstruction_metrics
from panomap.instance.box import CarBox
from panomap.instance.fit import fit_car, free_space_points
from panomap.instance.pipeline import resolve_prior
from panomap.instance.prior import CarPrior
from panomap.mesh.sample import sample_mesh_points
from panomap.sim.cars import HELDOUT_SEED_BASE, make_car


@pytest.fixture(scope="module")
def prior() -> CarPrior:
    return CarPrior.load(resolve_prior("priors/car.safetensors"))


def test_shipped_prior_is_small_enough(prior) -> None:
    path = resolve_prior("priors/car.safetensors")
    assert path.stat().st_size <= 2.4e6
    assert prior.latents.shape[1] == prior.arch.latent_dim


def test_front_back_flip_is_found_on_a_half_car(prior) -> None:
    torch.set_num_threads(1)
    car = make_car(HELDOUT_SEED_BASE + 3, "sedan")  # a shape the prior never trained on
    yaw, pos = 0.4, np.array([10.0, 5.0, 0.0])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pts = sample_mesh_points(car.mesh, 6000, seed=2)
    half = pts[pts[:, 0] > 0.0]  # only the front half was seen
    world = half @ R.T + pos
    truth = CarBox(pos + [0.0, 0.0, car.size_m[2] / 2], np.array(car.size_m), yaw)
    # The detector got the heading backwards; the fit must turn it round.
    result = fit_car(prior, truth.flipped(), world, None,
                     InstanceConfig(fit_iterations=30, fit_max_points=1000, grid_resolution=48))
    assert result is not None and result.flipped
    # Turned round; the pose refinement may move the yaw by a little, not by degrees.
    assert np.cos(result.box.yaw - yaw) > np.cos(np.radians(3.0))
    whole = sample_mesh_points(car.mesh, 10000, seed=4) @ R.T + pos
    got = reconstruction_metrics(sample_mesh_points(result.mesh, 10000), whole, 0.1)
    assert got["chamfer_l1_m"] < 0.08  # metres, hidden rear half included
    assert got["fscore"] > 0.8


def test_free_space_points_lie_between_sensor_and_hit() -> None:
    rng = np.random.default_rng(0)
    hits = np.array([[10.0, 0.0, 1.0], [0.0, 0.3, 0.5]])
    origins = np.zeros((2, 3))
    free = free_space_points(hits, origins, InstanceConfig(free_space_per_point=4), rng)
    free = free.reshape(2, 4, 3)
    for hit, f in zip(hits, free, strict=True):
        d = np.linalg.norm(hit)
        t = np.linalg.norm(f, axis=1)
        assert np.all(t < d) and np.all(t > 0)
        assert np.allclose(np.cross(f, hit), 0.0, atol=1e-9)  # on the ray


def test_pose_correction_maps_unit_points_like_the_corrected_box() -> None:
    from panomap.instance.pose import PoseCorrection, canonical

    box = CarBox(np.array([3.0, -2.0, 0.8]), np.array([4.5, 1.8, 1.5]), 0.7)
    corr = PoseCorrection(0.1, (0.02, -0.03, 0.01), np.log(1.08))
    q = np.random.default_rng(0).uniform(-0.4, 0.4, (50, 3))
    c, s = np.cos(corr.yaw), np.sin(corr.yaw)
    u = np.exp(corr.log_scale) * q @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).T
    u += np.asarray(corr.shift)
    assert np.allclose(corr.apply(box).from_unit(q), box.from_unit(u))
    pose = torch.tensor([corr.yaw, *corr.shift, corr.log_scale], dtype=torch.float64)
    back = canonical(torch.as_tensor(u), pose).numpy()
    assert np.allclose(back, q)


def test_pose_refinement_corrects_a_wrong_yaw_and_centre(prior) -> None:
    torch.set_num_threads(1)
    car = make_car(HELDOUT_SEED_BASE + 5, "hatchback")
    pts = sample_mesh_points(car.mesh, 4000, seed=3)
    pts = pts[pts[:, 1] < 0.0]  # one side only
    truth = CarBox(np.array([0.0, 0.0, car.size_m[2] / 2]), np.array(car.size_m), 0.0)
    wrong = CarBox(truth.center + [0.2, -0.15, 0.0], truth.size * 1.06, np.radians(8.0))
    cfg = InstanceConfig(fit_iterations=60, fit_max_points=800, grid_resolution=40)
    fixed = fit_car(prior, wrong, pts, None, cfg.model_copy(update={"fit_pose": False}))
    refined = fit_car(prior, wrong, pts, None, cfg)

    def yaw_err(b: CarBox) -> float:  # modulo the front/back flip
        return abs(np.angle(np.exp(2j * b.yaw))) / 2

    assert yaw_err(refined.box) < 0.5 * yaw_err(wrong)
    assert np.linalg.norm(refined.box.center[:2]) < np.linalg.norm(wrong.center[:2])
    # The refined completion explains the points better than the one stuck with the wrong box.
    assert refined.residual_m < fixed.residual_m
    whole = sample_mesh_points(car.mesh, 8000, seed=4)
    got = reconstruction_metrics(sample_mesh_points(refined.mesh, 8000), whole, 0.1)
    assert got["chamfer_l1_m"] < 0.08


def test_residual_is_the_mean_distance_to_the_surface() -> None:
    import trimesh

    from panomap.instance.fit import surface_residual_m

    cube = trimesh.creation.box((2.0, 2.0, 2.0))
    pts = np.array([[0.0, 0.0, 1.1], [0.0, 0.0, 0.7], [1.0, 0.0, 0.0]])
    assert surface_residual_m(cube, pts) == pytest.approx((0.1 + 0.3 + 0.0) / 3, abs=1e-5)


def test_the_residual_picks_the_heading_where_the_loss_picks_the_wrong_end(prior) -> None:

    from panomap.instance.extract import fit_box
    from panomap.instance.views import ViewSettings, drive_by, place
    from panomap.sim.cars import make_primitive_car

    torch.set_num_threads(1)
    # Boxes and cylinders, a family the prior never saw: its front and back fit about as well.
    car = make_primitive_car(HELDOUT_SEED_BASE + 21)
    yaw, xy = 21.3, (10.0, -4.0)
    view = drive_by(car.mesh, ViewSettings(seed=0), yaw=yaw, xy=xy)
    box = fit_box(view.points, view.origins, ground_z=0.0)
    whole = sample_mesh_points(place(car.mesh, yaw, xy), 10000, seed=4)
    cfg = InstanceConfig(fit_iterations=40, fit_max_points=800, grid_resolution=32,
                         observed_union_m=0.0)
    got = {sel: fit_car(prior, box, view.points, view.origins,
                        cfg.model_copy(update={"fit_select_by": sel}))
           for sel in ("loss", "residual")}
    assert got["loss"].flipped != got["residual"].flipped
    assert got["residual"].residual_m < got["loss"].residual_m
    cd = {sel: reconstruction_metrics(sample_mesh_points(r.mesh, 10000), whole, 0.1)
          ["chamfer_l1_m"] for sel, r in got.items()}
    assert cd["residual"] < cd["loss"] - 0.02  # metres: the hidden side comes out right

"""Pose refinement against a signed distance field: a scan of a known corridor, its pose
perturbed, is brought back by Gauss-Newton on the SDF at its points."""

from __future__ import annotations

import numpy as np
from helpers import rigid
from scipy.spatial.transform import Rotation

from panomap.config import Config
from panomap.io.base import Scan
from panomap.odometry.refine import accepted, refine_pose, refine_poses


def corridor_sdf(xyz: np.ndarray) -> np.ndarray:
    """Inside a 30 x 8 x 6 m box (world frame), the distance to its nearest wall: an exact SDF,
    positive in free space."""
    x, y, z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    return np.minimum.reduce([x + 15, 15 - x, y + 4, 4 - y, z, 6 - z])


def corridor_scan(pose: np.ndarray, rng, n: int = 4000) -> np.ndarray:
    """Returns of a sensor at ``pose`` on the corridor's walls, in the sensor frame."""
    walls = [
        np.c_[rng.uniform(-15, 15, n), rng.uniform(-4, 4, n), np.zeros(n)],
        np.c_[rng.uniform(-15, 15, n), np.full(n, 4.0), rng.uniform(0, 6, n)],
        np.c_[rng.uniform(-15, 15, n), np.full(n, -4.0), rng.uniform(0, 6, n)],
        np.c_[np.full(n, 15.0), rng.uniform(-4, 4, n), rng.uniform(0, 6, n)],
        np.c_[rng.uniform(-15, 15, n), rng.uniform(-4, 4, n), np.full(n, 6.0)],
    ]
    world = np.concatenate(walls)
    inv = np.linalg.inv(pose)
    return world @ inv[:3, :3].T + inv[:3, 3]


def test_a_perturbed_pose_is_brought_back_to_the_walls():
    rng = np.random.default_rng(0)
    truth = rigid([0.0, 0.0, 0.3], [2.0, 0.5, 1.7])
    pts = corridor_scan(truth, rng)
    off = truth @ rigid(np.radians([0.5, -0.5, 1.0]), [0.15, -0.1, 0.05])
    refined, info = refine_pose(corridor_sdf, pts, off, iterations=8)
    assert np.linalg.norm(off[:3, 3] - truth[:3, 3]) > 0.15
    assert np.linalg.norm(refined[:3, 3] - truth[:3, 3]) < 0.005
    turn = Rotation.from_matrix(refined[:3, :3].T @ truth[:3, :3]).magnitude()
    assert np.degrees(turn) < 0.05
    assert info["mean_abs_sdf_after_m"] < 0.1 * info["mean_abs_sdf_before_m"]
    # A pose that is already right stays where it is.
    same, _ = refine_pose(corridor_sdf, pts, truth)
    np.testing.assert_allclose(same, truth, atol=1e-6)


def test_refine_poses_takes_each_scan_with_its_pose():
    rng = np.random.default_rng(1)
    truths = [rigid([0, 0, 0.1 * i], [2.0 * i - 4, 0.3, 1.7]) for i in range(3)]
    scans = []
    for i, t in enumerate(truths):
        pts = corridor_scan(t, rng, 2000).astype(np.float32)
        scans.append(Scan(i, pts, np.zeros(len(pts), np.float32), t))
    noisy = np.stack([t @ rigid([0, 0, 0.01], [0.05, 0.03, 0.0]) for t in truths])  # in bounds
    cfg = Config().odometry.model_copy(update={"refine_iterations": 8, "refine_max_range_m": 80.0})
    out = refine_poses(corridor_sdf, scans, noisy, cfg)
    for est, t in zip(out, truths, strict=True):
        assert np.linalg.norm(est[:3, 3] - t[:3, 3]) < 0.01


def test_a_refinement_that_moves_a_pose_far_or_fits_worse_is_refused():
    cfg = Config().odometry
    pose = rigid([0, 0, 0], [1.0, 2.0, 0.0])
    better = {"mean_abs_sdf_before_m": 0.05, "mean_abs_sdf_after_m": 0.01}
    worse = {"mean_abs_sdf_before_m": 0.05, "mean_abs_sdf_after_m": 0.06}
    near = pose @ rigid([0, 0, np.radians(0.2)], [0.03, 0.0, 0.0])
    assert accepted(pose, near, better, cfg)
    assert not accepted(pose, near, worse, cfg)
    assert not accepted(pose, pose @ rigid([0, 0, 0], [0.3, 0, 0]), better, cfg)
    assert not accepted(pose, pose @ rigid([0, 0, np.radians(3.0)], [0, 0, 0]), better, cfg)

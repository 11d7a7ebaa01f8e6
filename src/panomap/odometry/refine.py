"""Scan poses refined against a map's signed distance field: Gauss-Newton on se(3) that drives
the SDF at each scan's points to zero, as PIN-SLAM's and SHINE-Mapping's pose refinement do.

Odometry registers a scan to the last few scans; the map averages every scan that saw a
surface, so a scan whose pose is a few centimetres off sits off the map's zero level set, and
the SDF's gradient says which way to move it. The map is given as a function (xyz in metres ->
SDF in metres, positive in free space), so any trained map serves: ``SceneMap.sdf``. Its
gradient is taken by central differences of ``fd_step_m`` (the map's own gradient would need
autograd through the encoding; six more queries a point are cheap next to training).

Each scan: the returns between the range limits, the ground thinned as for registration
(:mod:`panomap.odometry.ground`: its rings constrain only height, roll and pitch), ``points`` of
them drawn with a fixed seed; ``iterations`` Gauss-Newton steps, each on the points whose SDF is
within ``max_sdf_m`` (the others lie on surfaces the map lacks, or moved). A result is kept only
when it lowers the SDF at the points and moves the pose by a few centimetres (:func:`accepted`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from panomap.odometry.ground import ground_mask, thin

SdfFn = Callable[[np.ndarray], np.ndarray]


def _sdf_and_gradient(sdf: SdfFn, q: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.vstack([np.eye(3) * h, -np.eye(3) * h])
    f = np.asarray(sdf(np.concatenate([q] + [q + o for o in offsets])), np.float64)
    f = f.reshape(7, len(q))
    return f[0], np.stack([(f[1 + k] - f[4 + k]) / (2 * h) for k in range(3)], axis=1)


def refine_pose(sdf: SdfFn, pts: np.ndarray, pose: np.ndarray, iterations: int = 5,
                fd_step_m: float = 0.05, max_sdf_m: float = 0.3) -> tuple[np.ndarray, dict]:
    """``pose`` (4x4, world from sensor) moved so that ``sdf`` vanishes at ``pts`` (sensor
    frame), and the mean |SDF| of the points used before and after."""
    pose = np.asarray(pose, np.float64).copy()
    before = after = float("nan")
    for it in range(iterations):
        q = pts @ pose[:3, :3].T + pose[:3, 3]
        f, g = _sdf_and_gradient(sdf, q, fd_step_m)
        near = np.abs(f) < max_sdf_m
        if it == 0:
            before = float(np.abs(f[near]).mean()) if near.any() else float("nan")
        if near.sum() < 6:
            break
        # d sdf = g . (dt + w x (q - c)) for a rotation w about the sensor centre c, then dt.
        jac = np.concatenate([g, np.cross(q - pose[:3, 3], g)], axis=1)[near]
        step = np.linalg.solve(jac.T @ jac + 1e-6 * np.eye(6), -jac.T @ f[near])
        pose[:3, :3] = Rotation.from_rotvec(step[3:]).as_matrix() @ pose[:3, :3]
        pose[:3, 3] += step[:3]
    q = pts @ pose[:3, :3].T + pose[:3, 3]
    f = np.asarray(sdf(q), np.float64)
    near = np.abs(f) < max_sdf_m
    after = float(np.abs(f[near]).mean()) if near.any() else float("nan")
    return pose, {"mean_abs_sdf_before_m": before, "mean_abs_sdf_after_m": after}


def refine_poses(sdf: SdfFn, scans, poses: np.ndarray, cfg, seed: int = 0) -> np.ndarray:
    """Every pose of ``poses`` (N, 4, 4) refined against ``sdf`` with its scan of ``scans``
    (``cfg``: an :class:`panomap.config.OdometryConfig`)."""
    rng = np.random.default_rng(seed)
    out = np.asarray(poses, np.float64).copy()
    for i in range(len(out)):
        pts = scans[i].points.astype(np.float64)
        r = np.linalg.norm(pts, axis=1)
        pts = pts[(r >= cfg.min_range_m) & (r <= cfg.refine_max_range_m)]
        pts = pts[thin(ground_mask(pts, cfg.ground_cell_m, cfg.ground_height_m),
                       cfg.ground_keep_fraction)]
        if len(pts) > cfg.refine_points:
            pts = pts[rng.choice(len(pts), cfg.refine_points, replace=False)]
        pose, info = refine_pose(sdf, pts, out[i], cfg.refine_iterations, cfg.refine_fd_step_m,
                                 cfg.refine_max_sdf_m)
        if accepted(out[i], pose, info, cfg):
            out[i] = pose
    return out


def accepted(old: np.ndarray, new: np.ndarray, info: dict, cfg) -> bool:
    """Whether a refinement may replace the pose: it brought the points closer to the surface
    and moved the pose by less than ``refine_max_move_m`` / ``refine_max_turn_deg``. A map
    that is still rough (few iterations, few scans) pulls scans by decimetres; odometry's own
    error is centimetres, so a larger move is the map's fault, not the pose's."""
    step = np.linalg.inv(old) @ new
    turn = np.degrees(Rotation.from_matrix(step[:3, :3]).magnitude())
    better = info["mean_abs_sdf_after_m"] < info["mean_abs_sdf_before_m"]
    return bool(better and np.linalg.norm(step[:3, 3]) <= cfg.refine_max_move_m
                and turn <= cfg.refine_max_turn_deg)

"""Poses from the scans alone with KISS-ICP (Vizzo et al., RA-L 2023), scan by scan.

KISS-ICP registers each scan to a local voxel map, starting from a constant-velocity guess.
panomap drives KISS-ICP's own parts (preprocessing, voxelisation, adaptive threshold, ICP, map)
with two changes, both measured in docs/benchmarks-log/odometry.md:

- ``odometry.ground``: the ground is thinned (or removed) from the points ICP aligns, because on
  ground-dominated scans its rings make "no motion" the best fit (:mod:`panomap.odometry.ground`);
- ``odometry.initial_guesses``: besides the constant-velocity guess, ICP also starts from a few
  shifted ones and keeps the result with the smallest residual off the ground, so a first step
  that starts from zero velocity is not stuck there.

KISS-ICP reports no convergence flag, so panomap judges it: a scan with too few returns in
range, a non-finite pose, or an ICP result further from the guess than ``max_correction_m`` /
``max_correction_deg`` (at 10 Hz a car does not jump metres or tens of degrees between two
scans) stops the run with one sentence naming the scan. Softer trouble (a stall, a jump, a
residual outlier) is a warning of :mod:`panomap.odometry.quality`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from panomap.config import OdometryConfig
from panomap.errors import DataError
from panomap.io.extras import require
from panomap.odometry.ground import ground_mask, thin
from panomap.odometry.quality import StepQuality

SCAN_PERIOD_S = 0.1  # 10 Hz: the times of scans that carry none


def kiss_config(cfg: OdometryConfig):
    from kiss_icp.config import KISSConfig

    kc = KISSConfig()
    kc.data.min_range, kc.data.max_range, kc.data.deskew = (cfg.min_range_m, cfg.max_range_m,
                                                            cfg.deskew)
    kc.mapping.voxel_size = cfg.voxel_size_m or cfg.max_range_m / 100.0
    return kc


def _shifted(guess: np.ndarray, last: np.ndarray, cfg: OdometryConfig) -> list[np.ndarray]:
    """The starting poses ICP tries: the constant-velocity guess, then (``multi``) no motion and
    the guess moved ``guess_shift_m`` forward, back, left and right in the sensor frame."""
    if cfg.initial_guesses == "constant_velocity":
        return [guess]
    out = [guess, last]
    for axis, sign in ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0)):
        step = np.eye(4)
        step[axis, 3] = sign * cfg.guess_shift_m
        out.append(guess @ step)
    return out


def _residual(tree: cKDTree | None, pts: np.ndarray, pose: np.ndarray,
              max_m: float) -> tuple[float, int]:
    """Mean distance (truncated at ``max_m``) of ``pts`` posed by ``pose`` to the map, and how
    many have a map point within ``max_m``: the score the guesses compete on."""
    if tree is None or len(pts) == 0:
        return float("nan"), 0
    d, _ = tree.query(pts @ pose[:3, :3].T + pose[:3, 3], distance_upper_bound=max_m)
    near = np.isfinite(d)
    return float(np.minimum(d, max_m).mean()), int(near.sum())


def estimate_poses(scans, cfg: OdometryConfig, count: int | None = None,
                   progress: bool = True, quality: list | None = None) -> np.ndarray:
    """(N, 4, 4) world-from-LiDAR poses of the first ``count`` scans, the first the identity.
    ``quality``, if given, receives one :class:`StepQuality` per scan."""
    require("kiss_icp", "odometry", "--odometry kiss-icp")
    from kiss_icp.kiss_icp import KissICP

    odom = KissICP(kiss_config(cfg))
    n = len(scans) if count is None else min(count, len(scans))
    poses = np.empty((n, 4, 4))
    for i in tqdm(range(n), desc="KISS-ICP", unit="scan", disable=not progress):
        scan = scans[i]
        pts = scan.points.astype(np.float64)
        rng = np.linalg.norm(pts, axis=1)
        in_range = int(((rng >= cfg.min_range_m) & (rng <= cfg.max_range_m)).sum())
        where = f"{scan.path or scans.root}"
        if in_range < cfg.min_points:
            raise DataError(f"{where}: KISS-ICP cannot register scan {i}: it has {in_range} "
                            f"returns between {cfg.min_range_m} and {cfg.max_range_m} m, fewer "
                            f"than odometry.min_points = {cfg.min_points}.")
        pose, step = _register(odom, pts, i, cfg)
        check_converged(where, i, step.guess_pose, pose, cfg)
        poses[i] = pose
        if quality is not None:
            quality.append(step)
    return poses


def _register(odom, pts: np.ndarray, index: int, cfg: OdometryConfig):
    """One scan through KISS-ICP's pipeline (``KissICP.register_frame``, with the ground and
    the guesses of ``cfg``); returns the new pose and the scan's quality record."""
    frame = odom.preprocessor.preprocess(pts, np.zeros(len(pts)), odom.last_delta)
    source, frame_down = odom.voxelize(frame)
    on_ground = ground_mask(source, cfg.ground_cell_m, cfg.ground_height_m)
    if cfg.ground == "keep":
        align_pts = source
    else:
        align_pts = source[thin(on_ground, cfg.ground_keep_fraction
                                if cfg.ground == "thin" else 0.0)]
    if cfg.ground == "remove":  # the map then holds no ground either
        frame_down = frame_down[~ground_mask(frame_down, cfg.ground_cell_m, cfg.ground_height_m)]
    sigma = odom.adaptive_threshold.get_threshold()
    guess = odom.last_pose @ odom.last_delta
    map_pts = odom.local_map.point_cloud() if not odom.local_map.empty() else np.zeros((0, 3))
    tree = cKDTree(map_pts) if len(map_pts) else None
    scored = source[~on_ground]  # the guesses compete off the ground, where motion shows
    best = None
    starts = _shifted(guess, odom.last_pose, cfg) if tree is not None else [guess]
    for k, start in enumerate(starts):
        pose = odom.registration.align_points_to_map(
            points=align_pts, voxel_map=odom.local_map, initial_guess=start,
            max_correspondance_distance=3 * sigma, kernel=sigma)
        res, _ = _residual(tree, scored, pose, cfg.residual_max_m)
        if best is None or (np.isfinite(res) and res < best[1] - 1e-9):
            best = (pose, res, k)
    pose, res, k = best
    _, matched = _residual(tree, source, pose, 3 * sigma)
    odom.adaptive_threshold.update_model_deviation(np.linalg.inv(guess) @ pose)
    odom.local_map.update(frame_down, pose)
    step = np.linalg.inv(odom.last_pose) @ pose
    predicted = float(np.linalg.norm(odom.last_delta[:3, 3]))
    odom.last_delta, odom.last_pose = step, pose
    dev = np.linalg.inv(guess) @ pose
    quality = StepQuality(
        scan=index, step_m=float(np.linalg.norm(step[:3, 3])), predicted_m=predicted,
        correction_m=float(np.linalg.norm(dev[:3, 3])),
        correction_deg=float(np.degrees(np.linalg.norm(
            Rotation.from_matrix(dev[:3, :3]).as_rotvec()))),
        residual_m=res, correspondences=matched, source_points=len(source),
        fitness=matched / len(source) if len(source) else 0.0, guess=k, guess_pose=guess)
    return pose, quality


def check_converged(where: str, index: int, guess: np.ndarray, pose: np.ndarray,
                    cfg: OdometryConfig) -> None:
    if not np.all(np.isfinite(pose)):
        raise DataError(f"{where}: KISS-ICP did not converge on scan {index} (non-finite pose).")
    if index == 0:
        return
    step = np.linalg.inv(guess) @ pose
    moved_m = float(np.linalg.norm(step[:3, 3]))
    turned = float(np.degrees(np.linalg.norm(Rotation.from_matrix(step[:3, :3]).as_rotvec())))
    if moved_m > cfg.max_correction_m or turned > cfg.max_correction_deg:
        raise DataError(
            f"{where}: KISS-ICP did not converge on scan {index}: ICP moved it {moved_m:.2f} m "
            f"and {turned:.1f} deg from the constant-velocity guess, beyond "
            f"odometry.max_correction_m = {cfg.max_correction_m} / max_correction_deg = "
            f"{cfg.max_correction_deg}.")

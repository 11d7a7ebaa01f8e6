"""Poses from the scans alone with KISS-ICP (Vizzo et al., RA-L 2023), scan by scan.

KISS-ICP registers each scan to a local voxel map, starting from a constant-velocity guess. It
reports no convergence flag, so panomap judges it: a scan with too few returns in range, a
non-finite pose, or an ICP result further from the guess than ``max_correction_m`` /
``max_correction_deg`` (at 10 Hz a car does not jump metres or tens of degrees between two
scans) stops the run with one sentence naming the scan.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from panomap.config import OdometryConfig
from panomap.errors import DataError
from panomap.io.extras import require

SCAN_PERIOD_S = 0.1  # 10 Hz: the times of scans that carry none


def kiss_config(cfg: OdometryConfig):
    from kiss_icp.config import KISSConfig

    kc = KISSConfig()
    kc.data.min_range, kc.data.max_range, kc.data.deskew = (cfg.min_range_m, cfg.max_range_m,
                                                            cfg.deskew)
    kc.mapping.voxel_size = cfg.voxel_size_m or cfg.max_range_m / 100.0
    return kc


def estimate_poses(scans, cfg: OdometryConfig, count: int | None = None,
                   progress: bool = True) -> np.ndarray:
    """(N, 4, 4) world-from-LiDAR poses of the first ``count`` scans, the first the identity."""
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
        guess = odom.last_pose @ odom.last_delta
        # Per-point times only matter when deskewing; KISS-ICP wants them either way.
        odom.register_frame(pts, np.zeros(len(pts)))
        pose = np.asarray(odom.last_pose, dtype=np.float64)
        check_converged(where, i, guess, pose, cfg)
        poses[i] = pose
    return poses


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

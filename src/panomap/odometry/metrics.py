"""How far estimated poses are from the truth: ATE after a rigid alignment, RPE, and drift.

ATE is the RMSE of the positions after the SE(3) Umeyama alignment that best fits them to the
truth (no scale: LiDAR odometry has metric scale). Drift is KITTI's relative error: over every
pair of poses ``length`` metres of travel apart, the translation error of the relative motion
as a percentage of ``length`` and its rotation error in degrees per metre, averaged; plus the
end-point error after aligning the first pose only, as a share of the trajectory length.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def umeyama_se3(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 4x4 rigid transform T minimising sum |T src_i - dst_i|^2 (Umeyama 1991, no scale)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    u, _, vt = np.linalg.svd(cov)
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt)) or 1.0
    t = np.eye(4)
    t[:3, :3] = u @ d @ vt
    t[:3, 3] = mu_d - t[:3, :3] @ mu_s
    return t


def ate_rmse_m(est: np.ndarray, gt: np.ndarray) -> float:
    align = umeyama_se3(est[:, :3, 3], gt[:, :3, 3])
    moved = est[:, :3, 3] @ align[:3, :3].T + align[:3, 3]
    return float(np.sqrt(np.mean(np.sum((moved - gt[:, :3, 3]) ** 2, axis=1))))


def relative_errors(est: np.ndarray, gt: np.ndarray, length_m: float) -> dict:
    """KITTI-style relative translation (%) and rotation (deg/m) error over ``length_m``."""
    dist = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt[:, :3, 3], axis=0),
                                                           axis=1))])
    t_err, r_err = [], []
    for i in range(len(gt)):
        j = int(np.searchsorted(dist, dist[i] + length_m))
        if j >= len(gt):
            break
        d_gt = np.linalg.inv(gt[i]) @ gt[j]
        d_est = np.linalg.inv(est[i]) @ est[j]
        e = np.linalg.inv(d_gt) @ d_est
        t_err.append(np.linalg.norm(e[:3, 3]) / length_m)
        r_err.append(np.degrees(np.linalg.norm(Rotation.from_matrix(e[:3, :3]).as_rotvec()))
                     / length_m)
    if not t_err:
        return {"length_m": length_m, "pairs": 0, "translation_pct": None,
                "rotation_deg_per_m": None}
    return {"length_m": length_m, "pairs": len(t_err),
            "translation_pct": 100.0 * float(np.mean(t_err)),
            "rotation_deg_per_m": float(np.mean(r_err))}


def pose_errors(est: np.ndarray, gt: np.ndarray, lengths_m=(10.0, 25.0, 50.0)) -> dict:
    """ATE, relative errors at ``lengths_m`` and the end-point drift of ``est`` against ``gt``."""
    est, gt = np.asarray(est, np.float64), np.asarray(gt, np.float64)
    first = gt[0] @ np.linalg.inv(est[0])  # start both at the true first pose
    anchored = first @ est
    length = float(np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1).sum())
    end_m = float(np.linalg.norm(anchored[-1, :3, 3] - gt[-1, :3, 3]))
    return {
        "scans": len(gt),
        "trajectory_m": length,
        "ate_rmse_m": ate_rmse_m(est, gt),
        "end_point_error_m": end_m,
        "end_point_drift_pct": 100.0 * end_m / length if length > 0 else None,
        "relative": [relative_errors(est, gt, L) for L in lengths_m],
    }


def rpe(est: np.ndarray, gt: np.ndarray, delta: int = 1) -> dict:
    """evo's RPE (``evo_rpe``'s defaults: ``delta`` frames, pairs (0, d), (d, 2d), ...): for each
    pair the error E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j) of the estimate P against the truth Q; the
    RMSE of its translation (m) and of its rotation angle (deg). No alignment: a rigid one
    leaves relative motions unchanged."""
    est, gt = np.asarray(est, np.float64), np.asarray(gt, np.float64)
    ids = np.arange(0, len(gt), delta)
    if len(ids) < 2:
        return {"delta_frames": delta, "pairs": 0, "translation_rmse_m": None,
                "rotation_rmse_deg": None}
    i, j = ids[:-1], ids[1:]
    d_gt = np.linalg.inv(gt[i]) @ gt[j]
    d_est = np.linalg.inv(est[i]) @ est[j]
    e = np.linalg.inv(d_gt) @ d_est
    t = np.linalg.norm(e[:, :3, 3], axis=1)
    r = np.degrees(np.linalg.norm(Rotation.from_matrix(e[:, :3, :3]).as_rotvec(), axis=1))
    return {"delta_frames": delta, "pairs": len(i),
            "translation_rmse_m": float(np.sqrt(np.mean(t ** 2))),
            "rotation_rmse_deg": float(np.sqrt(np.mean(r ** 2)))}


def reference_errors(est: np.ndarray, gt: np.ndarray) -> dict:
    """What a run reports against a reference trajectory, with evo's conventions: APE (ATE)
    after an SE(3) Umeyama alignment of the positions (``evo_ape --align``), RPE over one frame
    (``evo_rpe``), and the alignment itself (reference from estimate, 4x4 row-major), which
    ``eval`` applies to score the map in the reference's frame."""
    est, gt = np.asarray(est, np.float64), np.asarray(gt, np.float64)
    align = umeyama_se3(est[:, :3, 3], gt[:, :3, 3])
    return {"scans": len(gt), "ate_rmse_m": ate_rmse_m(est, gt), "rpe": rpe(est, gt),
            "alignment": "SE(3) Umeyama on the positions, no scale (evo_ape --align)",
            "reference_from_estimate": align.tolist()}

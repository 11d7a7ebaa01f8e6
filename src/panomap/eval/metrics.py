"""Point-set reconstruction metrics: Chamfer distance, precision, recall and F-score.

Distances are nearest-neighbour distances from scipy's cKDTree. ``accuracy`` distances go from
each predicted point to the ground truth, ``completeness`` distances from each ground-truth point
to the prediction. Precision, recall and F-score are fractions in [0, 1].
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from panomap.device import compute_threads
from panomap.errors import DataError


def nearest_distances(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """For every point of ``src`` the distance to its nearest point in ``dst`` (metres)."""
    # Duplicates (samples drawn with replacement) make k-d tree leaves unsplittable and queries
    # hundreds of times slower; they do not change any nearest distance, so drop them.
    dst = np.unique(np.asarray(dst, dtype=np.float64), axis=0)
    tree = cKDTree(dst)
    dist, _ = tree.query(np.asarray(src, dtype=np.float64), k=1, workers=compute_threads())
    return dist


def metrics_from_distances(acc: np.ndarray, comp: np.ndarray, threshold_m: float) -> dict:
    """The metric dict from accuracy (pred->gt) and completeness (gt->pred) distances."""
    precision = float(np.mean(acc < threshold_m))
    recall = float(np.mean(comp < threshold_m))
    denom = precision + recall
    return {
        # Sum over both directions of the mean squared NN distance (the paper's "CD").
        "chamfer_sq_m2": float(np.mean(acc**2) + np.mean(comp**2)),
        # Mean of the two mean NN distances (Chamfer-L1, as in PRBonn's SHINE/PIN evaluations).
        "chamfer_l1_m": float(0.5 * (np.mean(acc) + np.mean(comp))),
        "accuracy_m": float(np.mean(acc)),
        "completeness_m": float(np.mean(comp)),
        "precision": precision,
        "recall": recall,
        "fscore": float(2 * precision * recall / denom) if denom > 0 else 0.0,
        "threshold_m": float(threshold_m),
        "num_pred": int(len(acc)),
        "num_gt": int(len(comp)),
    }


def _check_points(pts: np.ndarray, name: str) -> np.ndarray:
    pts = np.asarray(pts, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise DataError(f"{name} must be a non-empty (N, 3) point array, not shape {pts.shape}.")
    return pts


def reconstruction_metrics(pred_pts: np.ndarray, gt_pts: np.ndarray, threshold_m: float) -> dict:
    """Chamfer (squared and L1), precision, recall and F-score of ``pred_pts`` vs ``gt_pts``."""
    pred = _check_points(pred_pts, "the predicted points")
    gt = _check_points(gt_pts, "the ground-truth points")
    return metrics_from_distances(nearest_distances(pred, gt), nearest_distances(gt, pred),
                                  threshold_m)


def sample_points(pts: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """``n`` points drawn uniformly from a point set (without replacement when it has enough)."""
    pts = np.asarray(pts)
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(pts), size=int(n), replace=len(pts) < n)
    return pts[idx]

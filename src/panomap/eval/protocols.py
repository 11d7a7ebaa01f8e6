"""The two reconstruction protocols that panomap reports, each exactly as documented here.

``paper``: the paper's Experiments/Metrics paragraph. ``n`` points are sampled uniformly by area
on the reconstructed mesh and ``n`` points uniformly from the ground-truth points; from the
nearest-neighbour distances in both directions we report Chamfer (sum of the two mean squared
distances, m^2), Chamfer-L1 (mean of the two mean distances, m), precision (fraction of mesh
samples within ``threshold_m`` of the ground truth), recall (fraction of ground-truth samples
within ``threshold_m`` of the mesh) and the F-score (their harmonic mean).

``prbonn``: the protocol of PRBonn's SHINE-Mapping / PIN-SLAM evaluation scripts. The mesh is
cropped to the ground truth's axis-aligned box (grown by ``down_sample_m`` in z; triangles with all
three vertices inside are kept), ``n`` points are sampled on it uniformly, both clouds are voxel-
downsampled at ``down_sample_m`` (Open3D, voxel centroids). Accuracy distances (mesh -> GT) above
``truncation_acc_m`` are *dropped* as outliers; completeness distances (GT -> mesh) above
``truncation_com_m`` are *clamped* to it. Precision and recall are taken over those kept/clamped
distances at each threshold; Chamfer-L1 is the mean of the two mean distances and Chamfer-L2 the
square root of the mean of the two mean squared distances. Dropping accuracy outliers means mesh
parts farther than ``truncation_acc_m`` from any GT point never lower this precision.
"""

from __future__ import annotations

import numpy as np

from panomap.eval.metrics import metrics_from_distances, nearest_distances, sample_points
from panomap.mesh.sample import sample_mesh_points


def _mesh(vertices: np.ndarray, faces: np.ndarray):
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False)


def paper_protocol(vertices: np.ndarray, faces: np.ndarray, gt_xyz: np.ndarray,
                   threshold_m: float = 0.5, n: int = 1_000_000, seed: int = 0,
                   extra_thresholds_m: tuple[float, ...] = ()) -> dict:
    """The paper's CD / P / R / F at ``threshold_m`` from ``n`` samples on each side, and
    P / R / F at each of ``extra_thresholds_m`` from the same distances (``by_threshold``)."""
    pred = sample_mesh_points(_mesh(vertices, faces), n, seed=seed)
    gt = sample_points(gt_xyz, n, seed=seed + 1)
    acc, comp = nearest_distances(pred, gt), nearest_distances(gt, pred)
    out = metrics_from_distances(acc, comp, threshold_m)
    out["by_threshold"] = {}
    for t in extra_thresholds_m:
        m = metrics_from_distances(acc, comp, t)
        out["by_threshold"][f"{t:g}"] = {k: m[k] for k in ("precision", "recall", "fscore")}
    out["protocol"] = "paper"
    return out


def crop_to_box(vertices: np.ndarray, faces: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """The triangles whose three vertices lie inside [lo, hi] (as Open3D's mesh crop)."""
    inside = np.all((vertices >= lo) & (vertices <= hi), axis=1)
    keep = inside[faces].all(axis=1)
    return vertices, faces[keep]


def _voxel_down(pts: np.ndarray, voxel_m: float) -> np.ndarray:
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(pts, np.float64)))
    return np.asarray(pcd.voxel_down_sample(voxel_m).points)


def prbonn_protocol(vertices: np.ndarray, faces: np.ndarray, gt_xyz: np.ndarray,
                    thresholds_m: tuple[float, ...] = (0.1, 0.2), down_sample_m: float = 0.05,
                    truncation_acc_m: float = 0.5, truncation_com_m: float = 0.5,
                    n: int = 1_000_000, seed: int = 0) -> dict:
    """PRBonn-style accuracy/completeness, Chamfer-L1/L2 and P/R/F at each threshold."""
    lo, hi = gt_xyz.min(axis=0), gt_xyz.max(axis=0)
    lo[2] -= down_sample_m
    hi[2] += down_sample_m
    v, f = crop_to_box(vertices, faces, lo, hi)
    out: dict = {"protocol": "prbonn", "down_sample_m": down_sample_m,
                 "truncation_acc_m": truncation_acc_m, "truncation_com_m": truncation_com_m}
    if len(f) == 0:
        return out | {"accuracy_m": None, "completeness_m": None, "by_threshold": {}}
    pred = _voxel_down(sample_mesh_points(_mesh(v, f), n, seed=seed), down_sample_m)
    gt = _voxel_down(gt_xyz, down_sample_m)
    acc = nearest_distances(pred, gt)
    acc = acc[acc < truncation_acc_m]
    com = np.minimum(nearest_distances(gt, pred), truncation_com_m)
    out |= {
        "accuracy_m": float(acc.mean()) if len(acc) else None,
        "completeness_m": float(com.mean()),
        "chamfer_l1_m": float(0.5 * (acc.mean() + com.mean())) if len(acc) else None,
        "chamfer_l2_m": float(np.sqrt(0.5 * (np.mean(acc**2) + np.mean(com**2))))
        if len(acc) else None,
        "num_pred": int(len(pred)), "num_gt": int(len(gt)), "by_threshold": {},
    }
    for t in thresholds_m:
        p = float(np.mean(acc < t)) if len(acc) else 0.0
        r = float(np.mean(com < t))
        out["by_threshold"][f"{t:g}"] = {
            "precision": p, "recall": r, "fscore": 2 * p * r / (p + r) if p + r > 0 else 0.0}
    return out

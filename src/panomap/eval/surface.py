"""Protocol ``surface``: precision against the exact ground-truth mesh, recall against the hit
points the sensor could see.

``n`` points are sampled uniformly by area on the reconstructed mesh; each one's distance to the
simulator's ground-truth mesh (``ground_truth/mesh.ply``) is the exact point-to-triangle
distance (Open3D ``RaycastingScene``). Precision@t is the share of those samples closer than
``t``. Recall@t is the share of the observed ground-truth hit points (``points.ply``, a seeded
subset of ``n`` when there are more) closer than ``t`` to the reconstructed mesh, again point to
triangle. F is their harmonic mean. Each mesh sample is also given the class of its nearest GT
triangle, so precision can be read per class; recall per class uses the hit points' own class.

Why a third protocol (docs/design.md "Evaluation"): against hit points alone, a surface that
correctly fills the gap between two distant LiDAR rings lies far from every hit and is scored
as imprecise, so protocol ``paper`` cannot tell completion from error. The exact mesh can.
Recall stays on the hit points so that the reference is only what the sensor saw: no method is
asked to reconstruct surfaces that were never observed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.device import compute_threads
from panomap.io.labels import TRAIN_NAMES, to_train_ids
from panomap.mesh.sample import sample_mesh_points


@dataclass
class GTMesh:
    """The exact ground-truth surface: vertices (V, 3), triangles (F, 3) and each triangle's
    train id (F,), all zero when the mesh carries no classes."""

    vertices: np.ndarray
    faces: np.ndarray
    face_train_ids: np.ndarray

    @classmethod
    def from_raw(cls, vertices: np.ndarray, faces: np.ndarray,
                 face_raw_ids: np.ndarray | None) -> GTMesh:
        ids = (np.zeros(len(faces), np.int64) if face_raw_ids is None
               else to_train_ids(np.asarray(face_raw_ids, np.int64)).astype(np.int64))
        return cls(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), ids)

    @property
    def has_classes(self) -> bool:
        return bool(np.any(self.face_train_ids != 0))


class TriangleDistance:
    """Point-to-triangle distances to one mesh (Open3D's BVH). Coordinates are taken relative to
    ``origin`` before the float32 cast Open3D needs, so city-scale (UTM-like) coordinates keep
    millimetre precision."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray):
        import open3d as o3d

        self.origin = np.asarray(origin, np.float64)
        self._o3c = o3d.core
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor((np.asarray(vertices, np.float64) - self.origin).astype(np.float32)),
            o3d.core.Tensor(np.asarray(faces, np.uint32)))

    def _query(self, points: np.ndarray):
        return self._o3c.Tensor((np.asarray(points, np.float64) - self.origin)
                                .astype(np.float32).reshape(-1, 3))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) distance of each point to the nearest triangle (metres)."""
        d = self.scene.compute_distance(self._query(points), nthreads=compute_threads())
        return d.numpy().astype(np.float64)

    def nearest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) distances and (N,) index of the nearest triangle."""
        q = self._query(points)
        closest = self.scene.compute_closest_points(q, nthreads=compute_threads())
        diff = closest["points"].numpy().astype(np.float64) - q.numpy().astype(np.float64)
        return np.linalg.norm(diff, axis=1), closest["primitive_ids"].numpy().astype(np.int64)


def prf(acc: np.ndarray, comp: np.ndarray, t: float) -> dict:
    """Precision, recall and F-score at ``t`` from accuracy and completeness distances."""
    p = float(np.mean(acc < t)) if len(acc) else None
    r = float(np.mean(comp < t)) if len(comp) else None
    f = None if p is None or r is None else (2 * p * r / (p + r) if p + r > 0 else 0.0)
    return {"precision": p, "recall": r, "fscore": f}


def _subset(n_items: int, n: int, seed: int) -> np.ndarray:
    if n_items <= n:
        return np.arange(n_items)
    return np.sort(np.random.default_rng(seed).choice(n_items, size=n, replace=False))


def _per_class(acc: np.ndarray, acc_cls: np.ndarray, comp: np.ndarray, comp_cls: np.ndarray,
               thresholds_m: tuple[float, ...]) -> dict:
    """{class name: share of the mesh samples, and P (of the samples nearest that GT class) and
    R (of that class's hit points) at each threshold}."""
    out = {}
    for c in sorted(set(np.unique(acc_cls).tolist()) | set(np.unique(comp_cls).tolist())):
        if c == 0:
            continue  # unlabelled GT: no class to report it under
        a, r = acc[acc_cls == c], comp[comp_cls == c]
        out[TRAIN_NAMES[c]] = {
            "mesh_share": float(len(a) / max(len(acc), 1)), "num_samples": int(len(a)),
            "num_gt_points": int(len(r)),
            "by_threshold": {f"{t:g}": {
                "precision": float(np.mean(a < t)) if len(a) else None,
                "recall": float(np.mean(r < t)) if len(r) else None} for t in thresholds_m}}
    return out


def surface_protocol(vertices: np.ndarray, faces: np.ndarray, gt_mesh: GTMesh,
                     gt_xyz: np.ndarray, gt_ids: np.ndarray | None = None,
                     thresholds_m: tuple[float, ...] = (0.05, 0.1, 0.2), n: int = 1_000_000,
                     seed: int = 0) -> dict:
    """P / R / F at each of ``thresholds_m`` (see the module doc), mean distances both ways and,
    where the GT mesh has classes, the same per class."""
    vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    origin = 0.5 * (gt_mesh.vertices.min(axis=0) + gt_mesh.vertices.max(axis=0))
    samples = sample_mesh_points(_trimesh(vertices, faces), n, seed=seed)
    acc, tri = TriangleDistance(gt_mesh.vertices, gt_mesh.faces, origin).nearest(samples)
    idx = _subset(len(gt_xyz), n, seed + 1)
    comp = TriangleDistance(vertices, faces, origin).distance(np.asarray(gt_xyz)[idx])
    out: dict = {
        "protocol": "surface", "accuracy_m": float(acc.mean()),
        "completeness_m": float(comp.mean()),
        "chamfer_l1_m": float(0.5 * (acc.mean() + comp.mean())),
        "num_pred": int(len(acc)), "num_gt": int(len(comp)),
        "by_threshold": {f"{t:g}": prf(acc, comp, t) for t in thresholds_m},
        "per_class": None}
    if gt_mesh.has_classes:
        comp_cls = (np.asarray(gt_ids)[idx] if gt_ids is not None
                    else np.zeros(len(idx), np.int64))
        out["per_class"] = _per_class(acc, gt_mesh.face_train_ids[tri], comp, comp_cls,
                                      thresholds_m)
    return out


def mesh_to_gt_distance(vertices: np.ndarray, gt_mesh: GTMesh) -> np.ndarray:
    """Each vertex's exact distance to the ground-truth surface (the viewer's error layer)."""
    origin = 0.5 * (gt_mesh.vertices.min(axis=0) + gt_mesh.vertices.max(axis=0))
    return TriangleDistance(gt_mesh.vertices, gt_mesh.faces, origin).distance(vertices)


def _trimesh(vertices: np.ndarray, faces: np.ndarray):
    import trimesh

    return trimesh.Trimesh(vertices, faces, process=False)

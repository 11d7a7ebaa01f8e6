"""One evaluation for any map (panomap or a baseline): the three protocols, mIoU and memory.

The same function scores every method, so the rows of the side-by-side table are comparable.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from panomap.config import EvalConfig
from panomap.eval.ground_truth import NO_GT_MESH
from panomap.eval.protocols import paper_protocol, prbonn_protocol
from panomap.eval.semantic import miou, miou_paper
from panomap.eval.surface import GTMesh, surface_protocol
from panomap.mesh.confidence import keep_confident

LabelFn = Callable[[np.ndarray], np.ndarray]


def _subset(n: int, limit: int | None, seed: int) -> np.ndarray:
    if limit is None or n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


def label_subset(gt_ids: np.ndarray, cfg: EvalConfig) -> np.ndarray:
    """Indices of the labelled GT points scored for mIoU (a seeded subset when there are many)."""
    labelled = np.flatnonzero(gt_ids != 0)
    return labelled[_subset(len(labelled), cfg.miou_max_points, cfg.seed)]


def surface_scores(vertices: np.ndarray, faces: np.ndarray, gt_mesh: GTMesh,
                   gt_xyz: np.ndarray, gt_ids: np.ndarray, cfg: EvalConfig,
                   confidence: np.ndarray | None = None) -> dict:
    """Protocol surface on the whole mesh and, for each of ``cfg.surface_confidence_levels``
    (when the mesh has a vertex confidence), on the faces the mesher would keep at that level."""
    n, ts = cfg.num_sample_points, cfg.surface_thresholds_m
    out = surface_protocol(vertices, faces, gt_mesh, gt_xyz, gt_ids, ts, n, cfg.seed)
    if confidence is None or not cfg.surface_confidence_levels:
        return out
    out["by_confidence"] = {}
    for level in cfg.surface_confidence_levels:
        v, f, _ = keep_confident(vertices, faces, confidence, level)
        s = (surface_protocol(v, f, gt_mesh, gt_xyz, gt_ids, ts, n, cfg.seed) if len(f)
             else {"by_threshold": {}})
        out["by_confidence"][f"{level:g}"] = {"face_share": len(f) / max(len(faces), 1),
                                              "by_threshold": s["by_threshold"],
                                              "per_class": s.get("per_class")}
    return out


def evaluate_map(vertices: np.ndarray, faces: np.ndarray, gt_xyz: np.ndarray,
                 gt_ids: np.ndarray, label_fn: LabelFn | None, cfg: EvalConfig,
                 memory: dict, label_source: str, gt_mesh: GTMesh | None = None,
                 confidence: np.ndarray | None = None) -> dict:
    """Metrics of a mesh + labelling against the ground truth; ``memory`` is passed through.

    Protocol surface needs ``gt_mesh``; without one (real data) it is None and ``surface_note``
    says why."""
    n = cfg.num_sample_points
    out: dict = {"threshold_m": cfg.threshold_m, "num_sample_points": n}
    out["surface"], out["surface_note"] = None, (NO_GT_MESH if gt_mesh is None else None)
    if len(faces) == 0:
        out["paper"] = out["prbonn"] = None
    else:
        if gt_mesh is not None:
            out["surface"] = surface_scores(vertices, faces, gt_mesh, gt_xyz, gt_ids, cfg,
                                            confidence)
        out["paper"] = paper_protocol(vertices, faces, gt_xyz, cfg.threshold_m, n, cfg.seed,
                                      cfg.prbonn_thresholds_m)
        out["prbonn"] = prbonn_protocol(
            vertices, faces, gt_xyz, cfg.prbonn_thresholds_m, cfg.prbonn_down_sample_m,
            cfg.prbonn_truncation_m, cfg.prbonn_truncation_m, n, cfg.seed)
    idx = label_subset(gt_ids, cfg)
    sem: dict = {"miou": None}
    if len(idx) and label_fn is not None:  # label_fn None: a geometry-only map, no classes
        gt, pred = gt_ids[idx], label_fn(gt_xyz[idx])
        sem = miou(gt, pred)
        # The paper's protocol (17 classes, absent ones count 0) next to ours (present classes).
        sem["miou_paper17"] = miou_paper(gt, pred)["miou"]
    sem["label_source"] = label_source
    out["semantic"] = sem
    out["memory"] = memory
    return out

"""One evaluation for any map (panomap or a baseline): both protocols, mIoU and memory.

The same function scores every method, so the rows of the side-by-side table are comparable.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from panomap.config import EvalConfig
from panomap.eval.protocols import paper_protocol, prbonn_protocol
from panomap.eval.semantic import miou, miou_paper

LabelFn = Callable[[np.ndarray], np.ndarray]


def _subset(n: int, limit: int | None, seed: int) -> np.ndarray:
    if limit is None or n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


def label_subset(gt_ids: np.ndarray, cfg: EvalConfig) -> np.ndarray:
    """Indices of the labelled GT points scored for mIoU (a seeded subset when there are many)."""
    labelled = np.flatnonzero(gt_ids != 0)
    return labelled[_subset(len(labelled), cfg.miou_max_points, cfg.seed)]


def evaluate_map(vertices: np.ndarray, faces: np.ndarray, gt_xyz: np.ndarray,
                 gt_ids: np.ndarray, label_fn: LabelFn | None, cfg: EvalConfig,
                 memory: dict, label_source: str) -> dict:
    """Metrics of a mesh + labelling against the ground truth; ``memory`` is passed through."""
    n = cfg.num_sample_points
    out: dict = {"threshold_m": cfg.threshold_m, "num_sample_points": n}
    if len(faces) == 0:
        out["paper"] = out["prbonn"] = None
    else:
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

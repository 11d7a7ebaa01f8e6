"""Scoring a panomap scene map: its mesh against the ground truth, its semantic head, its memory."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from panomap.config import EvalConfig
from panomap.eval.evaluate import evaluate_map, label_subset
from panomap.eval.ground_truth import load_gt_mesh, load_gt_points
from panomap.eval.semantic import miou

UNLABELLED = "none: the map was built from unlabelled scans, so only its geometry is scored"


def panomap_memory(scene, model_file: Path) -> dict:
    """The query map and the mapping state (see panomap.scene.memory), and the file's size;
    a tiled map (panomap.tiles) sums its tiles and their files itself."""
    from panomap.scene.memory import map_memory

    if hasattr(scene, "memory"):
        return scene.memory()
    out = map_memory(scene, scene.stats)
    out["scene_model_file_bytes"] = Path(model_file).stat().st_size
    return out


def nearest_map_point_miou(scene, gt_xyz: np.ndarray, gt_ids: np.ndarray,
                           eval_cfg: EvalConfig) -> dict:
    """A diagnostic next to the head's mIoU: the paper's colouring rule (label of the nearest
    labelled map point) at the same GT points; it needs the replay points, not just the model."""
    from panomap.mesh.colour import nearest_labels

    xyz, ids = scene.map_points()
    idx = label_subset(gt_ids, eval_cfg)
    if len(idx) == 0 or len(xyz) == 0:
        return {"miou": None}
    out = miou(gt_ids[idx], nearest_labels(gt_xyz[idx], xyz, ids))
    out["label_source"] = "nearest labelled map point (replay memory)"
    return out


def evaluate_scene(scene, model_file: Path, mesh_path: Path, gt_dir: Path,
                   eval_cfg: EvalConfig, gt_from_map: np.ndarray | None = None,
                   progress: bool = False) -> dict:
    """The three reconstruction protocols on ``mesh_path`` (surface only where ``gt_dir`` has a
    mesh), mIoU of the semantic head and of the nearest map point, and the map's memory.
    ``gt_from_map`` (4x4), when the map's frame is not the ground truth's (poses from
    odometry), takes map points into the ground truth's frame: the ground truth (points and
    mesh) is moved by its inverse instead, so the mesh, the head and the replay points are all
    scored where they are (distances do not change under a rigid motion)."""
    from dataclasses import replace

    from tqdm import tqdm

    from panomap.mesh.colour import map_is_labelled
    from panomap.mesh.ply import read_semantic_ply

    t0 = time.perf_counter()
    bar = tqdm(total=3, desc="eval", unit="stage", disable=not progress)
    mesh = read_semantic_ply(mesh_path)
    gt_xyz, gt_ids = load_gt_points(gt_dir)
    surface = {"gt_mesh": load_gt_mesh(gt_dir), "confidence": mesh["confidence"]}
    if gt_from_map is not None:
        back = np.linalg.inv(np.asarray(gt_from_map, np.float64))
        gt_xyz = (gt_xyz @ back[:3, :3].T + back[:3, 3]).astype(gt_xyz.dtype)
        if surface["gt_mesh"] is not None:
            v = surface["gt_mesh"].vertices
            surface["gt_mesh"] = replace(surface["gt_mesh"],
                                         vertices=v @ back[:3, :3].T + back[:3, 3])
    bar.update()
    if not map_is_labelled(scene):  # unlabelled scans made it: score the geometry only
        out = evaluate_map(mesh["vertices"], mesh["faces"], gt_xyz, gt_ids, None, eval_cfg,
                           panomap_memory(scene, model_file), UNLABELLED, **surface)
        bar.update()
        out["semantic_nearest_map_point"] = {"miou": None, "label_source": UNLABELLED}
    else:
        out = evaluate_map(mesh["vertices"], mesh["faces"], gt_xyz, gt_ids, scene.semantics,
                           eval_cfg, panomap_memory(scene, model_file),
                           "semantic head at the GT points", **surface)
        bar.update()
        out["semantic_nearest_map_point"] = nearest_map_point_miou(scene, gt_xyz, gt_ids,
                                                                   eval_cfg)
    bar.update()
    bar.close()
    out["method"] = "panomap"
    out["eval_seconds"] = time.perf_counter() - t0
    return out

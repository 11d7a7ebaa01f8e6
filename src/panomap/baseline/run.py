"""The TSDF baseline end to end: fuse, label, write its mesh, and score it like panomap."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rich.console import Console

from panomap.baseline.tsdf import run_tsdf
from panomap.config import Config
from panomap.mesh.colour import label_colors, nearest_labels
from panomap.mesh.ply import write_semantic_ply


def run_tsdf_baseline(dataset, cfg: Config, voxel_m: float, mesh_path: Path,
                      gt_dir: Path | None, progress: bool = True) -> dict | None:
    """Write the baseline's mesh to ``mesh_path``; return its metrics when ``gt_dir`` is given."""
    from panomap.eval.evaluate import evaluate_map
    from panomap.eval.ground_truth import load_gt_mesh, load_gt_points

    t0 = time.perf_counter()
    res = run_tsdf(dataset, cfg.data, cfg.sampling.keyframe_every, voxel_m, progress=progress)
    labels = (nearest_labels(res.vertices, res.label_xyz, res.label_ids)
              if len(res.vertices) and len(res.label_xyz) else np.zeros(len(res.vertices),
                                                                        np.uint8))
    size = write_semantic_ply(mesh_path, res.vertices, res.faces, label_colors(labels), labels)
    build_s = time.perf_counter() - t0
    Console().print(f"TSDF: {res.num_keyframes} keyframes, {res.num_blocks:,} blocks of "
                    f"{res.block_bytes:,} B = {res.memory_bytes / 1e6:.1f} MB, "
                    f"{len(res.vertices):,} vertices, mesh {size / 1e6:.1f} MB, {build_s:.0f} s")
    if gt_dir is None:
        return None
    memory = {"map_bytes": int(res.memory_bytes),
              "what": "VoxelBlockGrid hash-map blocks x block bytes (float32 tsdf + weight)",
              "num_blocks": res.num_blocks, "block_bytes": res.block_bytes, "voxel_m": voxel_m}
    gt_xyz, gt_ids = load_gt_points(gt_dir)
    if len(res.vertices):
        def label_fn(x):
            return nearest_labels(x, res.vertices, labels)
    else:
        def label_fn(x):
            return np.zeros(len(x), np.uint8)
    out = evaluate_map(res.vertices, res.faces, gt_xyz, gt_ids, label_fn, cfg.eval, memory,
                       "label of the nearest TSDF mesh vertex (nearest integrated point)",
                       gt_mesh=load_gt_mesh(gt_dir))
    return out | {"method": "tsdf", "time_s": build_s, "num_keyframes": res.num_keyframes}

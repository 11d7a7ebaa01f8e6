"""The SIREN baseline run end to end: train, mesh and score it as a run folder.

The setting (network, losses, samples) is :func:`panomap.baseline.siren.siren_config`; this
driver sits in ``bench/`` because it drives a :class:`panomap.Run`, which the baselines below
the run layer must not.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from panomap.baseline.siren import sdf_network_bytes, siren_config
from panomap.config import Config


def run_siren_baseline(data: Path, base: Config, out_dir: Path, sequence: str = "00",
                       gt: Path | None = None, progress: bool = True,
                       resume: bool = False, overwrite: bool = False) -> dict:
    """Train, mesh (OUT/mesh/scene.ply) and, when a ground truth is known (``gt`` or
    DATA/ground_truth), score it (OUT/metrics.json); OUT is laid out as a :class:`Run`.

    With ``resume`` a finished training is kept and an interrupted one continues from its
    checkpoint; otherwise a folder that already holds a run is refused unless ``overwrite``.
    """
    from panomap.errors import DataError
    from panomap.eval.evaluate import evaluate_map
    from panomap.eval.ground_truth import load_gt_mesh, load_gt_points
    from panomap.io import open_dataset
    from panomap.mesh.colour import nearest_labels
    from panomap.mesh.ply import read_semantic_ply
    from panomap.run import Run
    from panomap.scene import SceneMap
    from panomap.scene.normalize import make_normalizer
    from panomap.scene.preprocess import keyframe_indices

    ds = open_dataset(data, sequence=sequence)
    norm = make_normalizer(base.scene.bounds_min_m, base.scene.bounds_max_m, ds.poses,
                           base.data.max_range_m)
    n_kf = len(keyframe_indices(len(ds), base.sampling.keyframe_every, base.data.max_scans))
    cfg = siren_config(base, norm.half_extent_m, n_kf)
    run = Run(out_dir)
    if not (resume and run.holds_results() and run.config_path.is_file()
            and run.config == cfg):
        run = Run.create(out_dir, cfg, data, sequence, overwrite=overwrite, latest=False)
    if resume and run.scene_model.is_file() and run.map_summary.is_file():
        summary = run.read_json(run.map_summary)
    else:
        summary = run.train(dataset=ds, resume=resume, progress=progress)
    t0 = time.perf_counter()
    run.mesh(progress=progress)
    mesh_s = time.perf_counter() - t0
    scene = SceneMap.load(run.root)
    xyz, ids = scene.map_points()
    memory = {"map_bytes": sdf_network_bytes(scene.model),
              "what": "SIREN SDF network parameters (float32)",
              "replay_points": int(len(xyz)), "replay_points_bytes": int(xyz.nbytes + ids.nbytes)}
    out: dict = {"method": "siren", "memory": memory, "map_s": summary.get("wall_s", 0.0),
                 "mesh_s": mesh_s, "time_s": summary.get("wall_s", 0.0) + mesh_s,
                 "num_keyframes": n_kf, "iterations": summary.get("iterations"),
                 "half_extent_m": norm.half_extent_m, "loss_terms": summary.get("loss_terms")}
    try:
        gt_dir = run.ground_truth(gt)
    except DataError:
        return out
    gt_xyz, gt_ids = load_gt_points(gt_dir)
    mesh = read_semantic_ply(run.mesh_path)

    def label_fn(x: np.ndarray) -> np.ndarray:
        return nearest_labels(x, xyz, ids)

    out = evaluate_map(mesh["vertices"], mesh["faces"], gt_xyz, gt_ids, label_fn, base.eval,
                       memory, "label of the nearest labelled map point (SIREN has no labels)",
                       gt_mesh=load_gt_mesh(gt_dir)) | out
    run.write_json(run.metrics, out)
    return out


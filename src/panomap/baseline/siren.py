"""SIREN (Sitzmann et al. 2020) as a scene baseline, scored by the same meshing and evaluation.

SIREN fits one sine-activated MLP to a whole point cloud with its own losses: |f| on the
surface, exp(-100 |f|) at points drawn uniformly in the cube, 1 - cos to the normals and the
eikonal term, weighted 3e3 / 1e2 / 1e2 / 5e1 (``loss_functions.sdf`` of vsitzmann/siren); no
labels, no semantic or near-surface sampling, no continual schedule. This is panomap's own
scene model and trainer with that setting, not a second implementation:

- the network is ``scene.model`` with ``activation: sine`` and ``encoding: none``, 4 sine layers
  of 256 (SIREN's ``num_hidden_layers=3`` counts the layers after the first);
- it sees the same keyframes and the same replay memory as the base config; as SIREN is not a
  continual method, it takes the minimum of 1 step per keyframe while the points accumulate and
  then spends the rest of the base config's iteration budget on all of them at once;
- the weights are SIREN's in its normalised units converted to panomap's metres: SIREN takes
  every mean over the whole batch (on- and off-surface samples, half each), so a term that is
  zero on the other half counts 0.5x, and f in cube units is F / ``half_extent_m``.

The mesh is coloured by the nearest labelled map point (the paper's rule; SIREN has no labels),
and its map memory is the SDF network alone.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from panomap.config import Config, load_config, with_overrides

# vsitzmann/siren loss_functions.sdf, in its normalised units.
SIREN_SURFACE_WEIGHT = 3e3
SIREN_OFF_WEIGHT = 1e2
SIREN_ALPHA_PER_UNIT = 1e2
SIREN_NORMAL_WEIGHT = 1e2
SIREN_EIKONAL_WEIGHT = 5e1
SIREN_LEARNING_RATE = 1e-4
# The grid and mask of configs/cpu_fourier.yaml, the preset that owns them for a global MLP.
GLOBAL_MLP_MESH = load_config("cpu_fourier").mesh.model_dump(
    include={"resolution_m", "mask_distance_m"})


def siren_config(base: Config, half_extent_m: float, num_keyframes: int) -> Config:
    """``base`` with SIREN's network, sampling and losses; the same points and budget."""
    t = base.train
    budget = t.iterations_per_keyframe * num_keyframes + t.final_iterations
    return with_overrides(
        base, "the SIREN baseline",
        model={"encoding": "none", "activation": "sine", "hidden_dim": 256,
               "num_hidden_layers": 4, "semantic_hidden_dim": 1,
               "semantic_num_hidden_layers": 1, "save_dtype": "float32"},
        sampling={"instance_points_per_iter": 0, "off_surface_points_per_iter": None,
                  "off_surface_global": 1.0, "off_surface_local": 0.0,
                  "off_surface_near": 0.0, "ray_near_samples": 0, "ray_free_samples": 0,
                  "ray_behind_samples": 0},
        loss={"surface_weight": 0.5 * SIREN_SURFACE_WEIGHT / half_extent_m,
              "off_surface_weight": 0.5 * SIREN_OFF_WEIGHT,
              "off_surface_alpha_per_m": SIREN_ALPHA_PER_UNIT / half_extent_m,
              "normal_weight": 0.5 * SIREN_NORMAL_WEIGHT,
              "eikonal_weight": SIREN_EIKONAL_WEIGHT, "eikonal_points_per_iter": None,
              "semantic_weight": 0.0, "ray_weight": 0.0, "gradient": "analytic"},
        train={"iterations_per_keyframe": 1,
               "final_iterations": max(budget - num_keyframes, 0),
               "learning_rate": SIREN_LEARNING_RATE, "export_points_voxel_m": None},
        # A global MLP's surface is decimetres off: the previous default's grid and mask.
        mesh={"color_by": "nearest", **GLOBAL_MLP_MESH},
    )


def sdf_network_bytes(model) -> int:
    """float32 bytes of what SIREN's map is: the SDF MLP (and its encoding's buffers)."""
    parts = list(model.sdf_net.state_dict().values()) + list(model.encoding.state_dict().values())
    return int(sum(t.numel() * 4 for t in parts))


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
    from panomap.eval.ground_truth import load_gt_points
    from panomap.io import open_dataset
    from panomap.io.preprocess import keyframe_indices
    from panomap.mesh.colour import nearest_labels
    from panomap.mesh.ply import read_semantic_ply
    from panomap.run import Run
    from panomap.scene import SceneMap
    from panomap.scene.normalize import make_normalizer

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
                       memory, "label of the nearest labelled map point (SIREN has no labels)"
                       ) | out
    run.write_json(run.metrics, out)
    return out


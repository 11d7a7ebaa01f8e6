"""Forgetting, measured: F@0.1 m of the first third of the route, right after that third was
mapped and again at the end of the sequence.

    python benchmarks/forgetting.py DATA --config cpu --out runs/forgetting [--full RUN]

The region is the part of the ground truth whose nearest sensor position lies in the first third
of the scans (and within ``--radius-m`` of it); the same rule picks the mesh samples of both maps,
so the later scans' streets are scored in neither. ``--full`` reuses a finished full run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from panomap import Run
from panomap.config import load_config, with_overrides
from panomap.eval.ground_truth import load_gt_points
from panomap.eval.metrics import reconstruction_metrics, sample_points
from panomap.io import open_dataset
from panomap.mesh.sample import sample_mesh_points

THRESHOLDS_M = (0.1, 0.2, 0.5)


def in_first_part(xyz: np.ndarray, sensors: np.ndarray, k: int, radius_m: float) -> np.ndarray:
    """Points whose nearest sensor position is one of the first ``k`` and within ``radius_m``."""
    d, i = cKDTree(sensors).query(xyz, k=1, workers=-1)
    return (i < k) & (d <= radius_m)


def region_scores(mesh_path: Path, gt_xyz: np.ndarray, sensors: np.ndarray, k: int,
                  radius_m: float, n: int) -> dict:
    pred = sample_mesh_points(mesh_path, 4 * n, seed=0)
    pred = pred[in_first_part(pred, sensors, k, radius_m)]
    gt = gt_xyz[in_first_part(gt_xyz, sensors, k, radius_m)]
    pred, gt = sample_points(pred, min(n, len(pred)), 0), sample_points(gt, min(n, len(gt)), 1)
    out = {}
    for t in THRESHOLDS_M:
        m = reconstruction_metrics(pred, gt, t)
        out[f"{t}"] = {"precision": m["precision"], "recall": m["recall"], "fscore": m["fscore"]}
    return out


def mapped(out: Path, cfg, data: str, progress: bool) -> Run:
    if (out / "mesh" / "scene.ply").is_file():
        return Run.open(out)
    run = Run.create(out, config=cfg, data=data, overwrite=True, latest=False)
    run.train(progress=progress)
    run.mesh(progress=progress)
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("--config", default=None)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--full", type=Path, default=None, help="A finished full run to reuse.")
    ap.add_argument("--fraction", type=float, default=1 / 3)
    ap.add_argument("--radius-m", type=float, default=20.0)
    ap.add_argument("--samples", type=int, default=300_000)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args()
    cfg = load_config(a.config)
    ds = open_dataset(a.data)
    k = max(1, int(round(len(ds) * a.fraction)))
    sensors = np.asarray(ds.poses)[:, :3, 3]
    first = mapped(a.out / "first_part", with_overrides(cfg, "forgetting", data={"max_scans": k}),
                   a.data, not a.quiet)
    full = Run.open(a.full) if a.full else mapped(a.out / "full", cfg, a.data, not a.quiet)
    gt_xyz, _ = load_gt_points(Path(a.data) / "ground_truth")
    result = {"scans": len(ds), "first_part_scans": k, "radius_m": a.radius_m,
              "config": a.config or "cpu",
              "after_first_part": region_scores(first.mesh_path, gt_xyz, sensors, k,
                                                a.radius_m, a.samples),
              "at_end": region_scores(full.mesh_path, gt_xyz, sensors, k, a.radius_m,
                                      a.samples)}
    drop = (result["after_first_part"]["0.1"]["fscore"] - result["at_end"]["0.1"]["fscore"])
    result["f01_drop_points"] = 100.0 * drop
    (a.out / "forgetting.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

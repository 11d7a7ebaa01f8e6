"""Score a map against the simulator's ground truth: |sdf| and semantic accuracy at GT points.

    .venv/bin/python benchmarks/scene_quality.py RUN SIM_OUT [--max-points 200000]

SIM_OUT is the folder `panomap simulate` wrote (it holds ground_truth/points.ply).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def ground_truth_points(sim_out: Path, max_points: int, seed: int = 0):
    from panomap.eval.ground_truth import load_gt_points

    xyz, ids = load_gt_points(sim_out / "ground_truth")
    if len(xyz) > max_points:
        keep = np.random.default_rng(seed).choice(len(xyz), max_points, replace=False)
        xyz, ids = xyz[keep], ids[keep]
    return xyz, ids


def score(run: Path, sim_out: Path, max_points: int = 200_000) -> dict:
    from panomap.tiles.load import load_map

    m = load_map(run)
    xyz, ids = ground_truth_points(sim_out, max_points)
    sdf = np.abs(m.sdf(xyz))
    labelled = ids != 0
    pred = m.semantics(xyz[labelled])
    # A field that is ~0 everywhere near the data would score well above; these catch it:
    # 1 m above road/sidewalk/parking the SDF should be about +1 m (free space).
    ground = np.isin(ids, (9, 10, 11))
    above = m.sdf(xyz[ground] + np.array([0.0, 0.0, 1.0]))
    # Ground truth the run observed (within 0.3 m of its replay memory): for partial runs.
    from scipy.spatial import cKDTree

    seen = cKDTree(m.map_points()[0]).query(xyz, distance_upper_bound=0.3)[0] < np.inf
    seen_lab = seen[labelled]
    per_class = {int(c): float((pred[ids[labelled] == c] == c).mean())
                 for c in np.unique(ids[labelled])}
    return {
        "points": int(len(xyz)),
        "median_abs_sdf_m": float(np.median(sdf)),
        "p90_abs_sdf_m": float(np.percentile(sdf, 90)),
        "semantic_accuracy": float((pred == ids[labelled]).mean()),
        "per_class_accuracy": per_class,
        "median_sdf_1m_above_ground_m": float(np.median(above)),
        "frac_positive_1m_above_ground": float((above > 0).mean()),
        "observed_fraction": float(seen.mean()),
        "observed_median_abs_sdf_m": float(np.median(sdf[seen])),
        "observed_semantic_accuracy": float((pred[seen_lab] == ids[labelled][seen_lab]).mean()),
        "model_bytes": m.model_bytes,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("sim_out", type=Path)
    ap.add_argument("--max-points", type=int, default=200_000)
    a = ap.parse_args()
    print(json.dumps(score(a.run, a.sim_out, a.max_points), indent=2))


if __name__ == "__main__":
    main()

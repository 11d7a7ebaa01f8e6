"""KISS-ICP's lock at "no motion" and each remedy, on a simulated city against its exact poses.

    .venv/bin/python benchmarks/odometry_remedies.py SIM [--scans N] [--out OUT.json]

SIM is a `panomap simulate` folder. Each row runs panomap's odometry (KISS-ICP's pipeline,
panomap.odometry.kiss) with one setting changed, and Open3D's point-to-plane ICP scan to scan
(a constant-velocity guess, 0.4 m voxels; Open3D is already a panomap dependency) as another
registration package. Reports ATE (SE(3) Umeyama, evo_ape --align), RPE per scan (evo_rpe),
the travel against the true one, the first three steps, the wall time and the warnings.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROWS = {
    "KISS-ICP as it is (ground kept, constant velocity)": ["odometry.ground=keep"],
    "+ 6 initial guesses, best off-ground residual": ["odometry.ground=keep",
                                                      "odometry.initial_guesses=multi"],
    "ground thinned to 10 % (default)": [],
    "ground thinned to 5 %": ["odometry.ground_keep_fraction=0.05"],
    "ground thinned to 50 %": ["odometry.ground_keep_fraction=0.5"],
    "ground thinned + 6 initial guesses": ["odometry.initial_guesses=multi"],
    "ground removed (scan and local map)": ["odometry.ground=remove"],
}


def open3d_point_to_plane(data, n: int) -> np.ndarray:
    import open3d as o3d

    reg = o3d.pipelines.registration

    def cloud(i):
        p = data[i].points.astype(np.float64)
        r = np.linalg.norm(p, axis=1)
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[(r > 1.5) & (r < 80)]))
        pc = pc.voxel_down_sample(0.4)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=1.0, max_nn=20))
        return pc

    poses, delta, prev = [np.eye(4)], np.eye(4), cloud(0)
    for i in range(1, n):
        cur = cloud(i)
        delta = reg.registration_icp(cur, prev, 1.0, delta,
                                     reg.TransformationEstimationPointToPlane(),
                                     reg.ICPConvergenceCriteria(max_iteration=50)).transformation
        poses.append(poses[-1] @ delta)
        prev = cur
    return np.stack(poses)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sim", type=Path)
    ap.add_argument("--scans", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    from panomap.config import Config, with_assignments
    from panomap.io import open_dataset
    from panomap.odometry.kiss import estimate_poses
    from panomap.odometry.metrics import reference_errors
    from panomap.odometry.quality import warnings

    data = open_dataset(args.sim)
    n = len(data) if args.scans is None else min(args.scans, len(data))
    gt = data.poses[:n]
    truth = np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)
    rows = []
    for name, sets in [*ROWS.items(), ("Open3D point-to-plane ICP, scan to scan", None)]:
        t0 = time.perf_counter()
        steps: list = []
        if sets is None:
            est, warned = open3d_point_to_plane(data, n), None
        else:
            cfg = with_assignments(Config(), sets).odometry
            est = estimate_poses(data, cfg, n, progress=False, quality=steps)
            warned = warnings(steps, cfg)
        seconds = time.perf_counter() - t0
        err = reference_errors(est, gt)
        step = np.linalg.norm(np.diff(est[:, :3, 3], axis=0), axis=1)
        rows.append({"remedy": name, "set": sets, "ate_rmse_m": err["ate_rmse_m"],
                     "rpe_m": err["rpe"]["translation_rmse_m"], "travel_m": float(step.sum()),
                     "true_travel_m": float(truth.sum()), "first_steps_m": step[:3].tolist(),
                     "true_first_steps_m": truth[:3].tolist(), "seconds": seconds,
                     "warnings": warned})
        r = rows[-1]
        print(f"| {name} | {r['ate_rmse_m']:.3f} | {r['rpe_m']:.3f} | {r['travel_m']:.2f} / "
              f"{r['true_travel_m']:.2f} | "
              + ", ".join(f"{s:.2f}" for s in r["first_steps_m"])
              + f" | {seconds:.1f} | {'-' if warned is None else len(warned)} |", flush=True)
    if args.out is not None:
        args.out.write_text(json.dumps({"sim": str(args.sim), "scans": n, "rows": rows},
                                       indent=2))


if __name__ == "__main__":
    main()

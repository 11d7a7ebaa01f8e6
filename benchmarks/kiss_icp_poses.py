"""KISS-ICP poses against the simulator's exact poses, and what they do to the map.

    .venv/bin/python benchmarks/kiss_icp_poses.py SIM OUT [--samples 1000000] [--config cpu]
        [--set section.key=value ...] [--poses-only]

SIM is a `panomap simulate` folder (e.g. `--preset small`). Maps SIM twice with the same config
and seed, once on its true poses and once with `--odometry kiss-icp` (the estimate starts at the
true first pose, and eval scores that map after the trajectory's SE(3) alignment to the truth,
as `panomap eval` does), meshes and evaluates both, and
writes OUT/kiss_icp_poses.json: ATE and drift of the KISS-ICP trajectory, and F@0.1 m (PRBonn
protocol) and F@0.5 m (paper protocol) of both maps. Finished stages are kept, so a rerun resumes
(the KISS-ICP trajectory too). ``--poses-only`` stops after the trajectory and its errors.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def build(run_root: Path, sim: Path, cfg, odometry: bool) -> tuple:
    from panomap.io import open_dataset
    from panomap.run import Run
    from panomap.run.odometry import odometry_dataset

    run = Run(run_root)  # not Run.open: the first time, the folder does not exist yet
    run = run if run.scene_model.is_file() else None
    seconds = {}
    if run is None:
        # overwrite: a folder may hold the trajectory of a --poses-only run, which is reused.
        # poses="kiss-icp": eval then scores the map after aligning its trajectory to the truth
        run = Run.create(run_root, cfg, sim, overwrite=True,
                         poses="kiss-icp" if odometry else "data")
        t0 = time.perf_counter()
        data = (odometry_dataset(run, sim, progress=False, reuse=True)
                if odometry else open_dataset(sim))
        seconds["poses_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        run.train(data, progress=False)
        seconds["map_s"] = time.perf_counter() - t0
    if not run.mesh_path.is_file():
        t0 = time.perf_counter()
        run.mesh(progress=False)
        seconds["mesh_s"] = time.perf_counter() - t0
    return run, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sim", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--samples", type=int, default=1_000_000, help="eval samples per side")
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--poses-only", action="store_true")
    args = ap.parse_args()

    from panomap.config import load_config, with_assignments, with_overrides
    from panomap.io import open_dataset
    from panomap.io.poses import read_kitti_poses
    from panomap.odometry.metrics import pose_errors
    from panomap.run import Run
    from panomap.run.odometry import odometry_dataset

    cfg = with_assignments(load_config(args.config), args.sets)
    eval_cfg = with_overrides(cfg, "--samples", eval={"num_sample_points": args.samples}).eval
    args.out.mkdir(parents=True, exist_ok=True)
    result: dict = {"sim": str(args.sim), "config": args.config, "set": args.sets,
                    "samples": args.samples}
    kiss = args.out / "kiss_icp"
    if not (kiss / "poses_kitti.txt").is_file():
        t0 = time.perf_counter()
        odometry_dataset(Run.create(kiss, cfg, args.sim, overwrite=True), args.sim,
                         progress=False)
        result["kiss_icp_s"] = time.perf_counter() - t0
    gt = open_dataset(args.sim).poses
    est = read_kitti_poses(kiss / "poses_kitti.txt")
    result["pose_errors"] = pose_errors(est, gt[: len(est)])
    print(json.dumps(result, indent=2), flush=True)
    for name, odometry in (() if args.poses_only else
                           (("true_poses", False), ("kiss_icp", True))):
        run, seconds = build(args.out / name, args.sim, cfg, odometry)
        metrics = run.evaluate(eval_cfg=eval_cfg)
        result[name] = {
            **seconds,
            "f_at_0.1_m_prbonn": metrics["prbonn"]["by_threshold"]["0.1"]["fscore"],
            "f_at_0.5_m_paper": metrics["paper"]["fscore"],
            "chamfer_l1_m_prbonn": metrics["prbonn"]["chamfer_l1_m"],
            "miou": metrics["semantic"]["miou"],
        }
        print(name, json.dumps(result[name]), flush=True)
    (args.out / "kiss_icp_poses.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

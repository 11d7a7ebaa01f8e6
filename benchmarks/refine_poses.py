"""Map-based pose refinement, measured: a run mapped on KISS-ICP poses, each scan's pose refined
against that run's map, and (with ``--remap``) the map made again on the refined poses.

    .venv/bin/python benchmarks/refine_poses.py RUN SIM [--remap OUT] [--rounds N]
        [--samples 1000000]

RUN is a run folder mapped with `--odometry kiss-icp` (e.g. OUT/kiss_icp of
benchmarks/kiss_icp_poses.py) on SIM, a `panomap simulate` folder whose exact poses score the
trajectory (ATE, RPE: evo's conventions). ``--remap OUT`` trains, meshes and evaluates a map on
the refined poses in OUT (after the trajectory's alignment, as `eval` does); ``--rounds N``
refines and re-maps N times, each round against the last round's map.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("sim", type=Path)
    ap.add_argument("--remap", type=Path, default=None)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--samples", type=int, default=1_000_000)
    args = ap.parse_args()

    import torch

    from panomap.config import with_overrides
    from panomap.io import open_dataset
    from panomap.odometry.metrics import reference_errors
    from panomap.odometry.refine import refine_poses
    from panomap.odometry.scans import PosedScans
    from panomap.run import Run
    from panomap.run.odometry import read_trajectory, write_trajectory
    from panomap.tiles.load import load_map

    source = Run.open(args.run)
    cfg = source.config
    truth = open_dataset(args.sim).poses
    scans = open_dataset(args.sim, require_poses=False)
    poses = read_trajectory(source)
    rows = [{"round": 0, **_errors(reference_errors(poses, truth[: len(poses)]))}]
    print(json.dumps(rows[-1]), flush=True)
    current = source
    for k in range(1, args.rounds + 1):
        t0 = time.perf_counter()
        scene = load_map(current.root, torch.device("cpu"))
        poses = refine_poses(scene.sdf, scans, poses, cfg.odometry)
        row = {"round": k, "refine_s": time.perf_counter() - t0,
               **_errors(reference_errors(poses, truth[: len(poses)]))}
        if args.remap is not None:
            out = Run.create(args.remap / f"round{k}", cfg, args.sim, overwrite=True,
                             poses="kiss-icp")
            write_trajectory(out, poses, None)
            t0 = time.perf_counter()
            out.train(PosedScans(scans, read_trajectory(out)), progress=False)
            row["map_s"] = time.perf_counter() - t0
            out.mesh(progress=False)
            ev = with_overrides(cfg, "--samples", eval={"num_sample_points": args.samples}).eval
            m = out.evaluate(eval_cfg=ev)
            row |= {"f_at_0.1_m_prbonn": m["prbonn"]["by_threshold"]["0.1"]["fscore"],
                    "f_at_0.5_m_paper": m["paper"]["fscore"],
                    "chamfer_l1_m_prbonn": m["prbonn"]["chamfer_l1_m"],
                    "miou": m["semantic"]["miou"]}
            current = out
        rows.append(row)
        print(json.dumps(row), flush=True)
        if args.remap is None:
            break
    if args.remap is not None:
        (args.remap / "refine_poses.json").write_text(json.dumps(rows, indent=2))


def _errors(err: dict) -> dict:
    return {"ate_rmse_m": err["ate_rmse_m"], "rpe_m": err["rpe"]["translation_rmse_m"],
            "rpe_deg": err["rpe"]["rotation_rmse_deg"]}


if __name__ == "__main__":
    main()

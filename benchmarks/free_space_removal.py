"""The label-free free-space test against the simulator's moving-object labels.

    .venv/bin/python benchmarks/free_space_removal.py SIM [--scans N] [--poses POSES_KITTI]
        [--set data.free_space_window=5 ...]

SIM is a `panomap simulate` folder; its labels are used only to score: a return is truly moving
when its raw SemanticKITTI id is a moving class (252-259). Reports recall and precision of the
returns the test removes (panomap.dynamic.freespace with the config's ``data.free_space_*``),
the share of parked-car returns (raw 10) removed, and the time. ``--poses`` scores it on other
poses (a run's RUN/poses_kitti.txt from `map --odometry kiss-icp`) instead of the true ones.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sim", type=Path)
    ap.add_argument("--scans", type=int, default=None)
    ap.add_argument("--poses", type=Path, default=None)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()

    from panomap.config import Config, with_assignments
    from panomap.dynamic.freespace import FreeSpaceTest, moving_masks
    from panomap.io import open_dataset
    from panomap.io.poses import read_kitti_poses

    data = open_dataset(args.sim)
    n = len(data) if args.scans is None else min(args.scans, len(data))
    poses = read_kitti_poses(args.poses)[:n] if args.poses else data.poses[:n]
    test = FreeSpaceTest.from_config(with_assignments(Config(), args.sets).data)
    scans = [data[i] for i in range(n)]
    t0 = time.perf_counter()
    pred = np.concatenate(moving_masks([s.points for s in scans], poses, test))
    seconds = time.perf_counter() - t0
    sem = np.concatenate([s.semantic for s in scans])
    truth = (sem >= 252) & (sem <= 259)
    hit = int((pred & truth).sum())
    print(json.dumps({
        "sim": str(args.sim), "scans": n, "poses": str(args.poses or "true"), "set": args.sets,
        "moving_returns": int(truth.sum()), "removed": int(pred.sum()),
        "recall": hit / max(int(truth.sum()), 1), "precision": hit / max(int(pred.sum()), 1),
        "parked_car_removed_share": float(pred[sem == 10].mean()) if (sem == 10).any() else None,
        "seconds": seconds}, indent=2))


if __name__ == "__main__":
    main()

"""What making KITTI's rotations orthonormal (the pose readers, issue 17) does to the scans.

    .venv/bin/python benchmarks/orthonormal_poses.py KITTI [KITTI ...] [--kitti-digits]
        [--map OUT [--samples 200000] [--set section.key=value ...]]

For each SemanticKITTI root: how far the raw world-from-LiDAR rotations (``inv(Tr) @ P @ Tr`` from
the text) are from orthonormal, how far the reader's rotations (the nearest rotation, through
its quaternion) are, and how far that moves every point of every scan in the world frame: the
largest shift, and the share of float32 world coordinates that change at all. ``--kitti-digits``
first rounds poses.txt to KITTI's own ``%e`` (7 significant digits), in a copy, so a simulated
city reads like the real benchmark. The map is trained on those world points; a shift far below
a float32 step at the scan's range cannot change what it learns beyond the last bits.

``--map OUT`` (one simulated root, which has ground_truth/) also maps it twice with the cpu
config, once as read and once on the raw rotations, meshes both and scores them against the
ground truth (``--samples`` points a side), into OUT/reader and OUT/raw.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np


def kitti_digits_copy(root: Path, tmp: Path) -> Path:
    """``root`` with its poses.txt rewritten as KITTI writes it (``%e``); the scans are links."""
    src, dst = root / "sequences" / "00", tmp / "sequences" / "00"
    dst.mkdir(parents=True)
    for name in ("velodyne", "labels"):
        if (src / name).is_dir():
            (dst / name).symlink_to((src / name).resolve())
    for name in ("calib.txt", "times.txt"):
        if (src / name).is_file():
            shutil.copyfile(src / name, dst / name)
    rows = np.loadtxt(src / "poses.txt", ndmin=2)
    (dst / "poses.txt").write_text("".join(" ".join(f"{v:e}" for v in r) + "\n" for r in rows))
    return tmp


def measure(root: Path) -> dict:
    from panomap.io import open_dataset
    from panomap.io.poses import lidar_from_camera_poses, read_calib, read_kitti_poses

    seq_dir = root / "sequences" / "00"
    raw = lidar_from_camera_poses(read_kitti_poses(seq_dir / "poses.txt"),
                                  read_calib(seq_dir / "calib.txt")["Tr"])
    ds = open_dataset(root)

    def off(poses: np.ndarray) -> float:
        r = poses[:, :3, :3]
        return float(np.abs(np.swapaxes(r, 1, 2) @ r - np.eye(3)).max())

    shift, changed, total = 0.0, 0, 0
    for i in range(len(ds)):
        p = ds[i].points.astype(np.float64)
        a = p @ raw[i, :3, :3].T + raw[i, :3, 3]
        b = p @ ds.poses[i, :3, :3].T + ds.poses[i, :3, 3]
        shift = max(shift, float(np.abs(a - b).max()))
        changed += int((a.astype(np.float32) != b.astype(np.float32)).sum())
        total += a.size
    return {"scans": len(ds), "raw_off": off(raw), "reader_off": off(ds.poses),
            "rotation_change": float(np.abs(ds.poses[:, :3, :3] - raw[:, :3, :3]).max()),
            "max_point_shift_m": shift, "float32_coords_changed": changed / total}


def map_both(src: Path, gt: Path, out: Path, samples: int, sets: list[str]) -> None:
    import json

    from panomap.config import load_config, with_assignments, with_overrides
    from panomap.io import open_dataset
    from panomap.io.poses import lidar_from_camera_poses, read_calib, read_kitti_poses
    from panomap.odometry.scans import PosedScans
    from panomap.run import Run

    cfg = with_assignments(load_config("cpu"), sets)
    eval_cfg = with_overrides(cfg, "--samples", eval={"num_sample_points": samples}).eval
    seq_dir = src / "sequences" / "00"
    raw = lidar_from_camera_poses(read_kitti_poses(seq_dir / "poses.txt"),
                                  read_calib(seq_dir / "calib.txt")["Tr"])
    for name in ("reader", "raw"):
        data = open_dataset(src)
        if name == "raw":  # the poses as the readers gave them before issue 17's change
            data = PosedScans(data, raw)
        run = Run.create(out / name, cfg, src, overwrite=True)
        run.train(data, progress=False)
        run.mesh(progress=False)
        m = run.evaluate(gt, eval_cfg)
        print(name, json.dumps({
            "f_at_0.1_m_prbonn": m["prbonn"]["by_threshold"]["0.1"]["fscore"],
            "f_at_0.5_m_paper": m["paper"]["fscore"],
            "chamfer_l1_m_prbonn": m["prbonn"]["chamfer_l1_m"],
            "miou": m["semantic"]["miou"]}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="+", type=Path)
    ap.add_argument("--kitti-digits", action="store_true")
    ap.add_argument("--map", type=Path, default=None)
    ap.add_argument("--samples", type=int, default=200_000)
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()
    for root in args.roots:
        with tempfile.TemporaryDirectory() as tmp:
            src = kitti_digits_copy(root, Path(tmp)) if args.kitti_digits else root
            m = measure(src)
            if args.map is not None:
                map_both(src, root / "ground_truth", args.map, args.samples, args.sets)
        print(f"{root}: {m['scans']} scans; max |R^T R - I| raw {m['raw_off']:.2e}, reader "
              f"{m['reader_off']:.2e}; rotation change {m['rotation_change']:.2e}; largest "
              f"world-point shift {m['max_point_shift_m']:.2e} m; float32 world coordinates "
              f"changed {m['float32_coords_changed']:.3%}")


if __name__ == "__main__":
    main()

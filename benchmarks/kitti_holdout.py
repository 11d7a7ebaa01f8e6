"""Real scans: map KITTI seq-00 mini frames 0 and 2-5, leave frame 1 out, and score the field at
frame 1's points (|sdf| median and p90) and the road's flatness in the mesh.

    python benchmarks/kitti_holdout.py ../shared/data/semantickitti_seq00_mini --config cpu \\
        --out runs/kitti_holdout

Every frame is a keyframe (there are only five). Flatness: road-class mesh vertices within 25 m
of the first pose, distance to the PCA plane of their mesh neighbours within 1 m, RMS
(panomap.eval.flatness).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from panomap import Run
from panomap.config import load_config, with_overrides
from panomap.eval.flatness import road_flatness
from panomap.io import open_dataset
from panomap.mesh.ply import read_semantic_ply
from panomap.scene.preprocess import usable_scan
from panomap.scene.scene_map import SceneMap

HELD_OUT = 1


def without_frame(src_root: Path, dst_root: Path, frame: int) -> Path:
    """A SemanticKITTI copy of sequence 00 without ``frame`` (renumbered, poses and times cut)."""
    src, dst = src_root / "sequences" / "00", dst_root / "sequences" / "00"
    if dst_root.exists():
        shutil.rmtree(dst_root)
    (dst / "velodyne").mkdir(parents=True)
    (dst / "labels").mkdir()
    shutil.copyfile(src / "calib.txt", dst / "calib.txt")
    n = len(list((src / "velodyne").glob("*.bin")))
    keep = [i for i in range(n) if i != frame]
    for j, i in enumerate(keep):
        shutil.copyfile(src / "velodyne" / f"{i:06d}.bin", dst / "velodyne" / f"{j:06d}.bin")
        label = src / "labels" / f"{i:06d}.label"
        if label.is_file():
            shutil.copyfile(label, dst / "labels" / f"{j:06d}.label")
    for name in ("poses.txt", "times.txt"):
        lines = (src / name).read_text().splitlines()
        (dst / name).write_text("\n".join(lines[i] for i in keep) + "\n")
    return dst_root


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--config", default=None)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args()
    cfg = with_overrides(load_config(a.config), "kitti_holdout", sampling={"keyframe_every": 1})
    data = without_frame(a.data, a.out / "data", HELD_OUT)
    run = Run.create(a.out / "run", config=cfg, data=data, overwrite=True, latest=False)
    summary = run.train(progress=not a.quiet)
    run.mesh(progress=not a.quiet)
    full = open_dataset(a.data)
    scan, _ = usable_scan(full[HELD_OUT], cfg.data)
    xyz = scan.points_world()
    scene = SceneMap.load(run.root)
    sdf = np.abs(scene.sdf(xyz))
    mesh = read_semantic_ply(run.mesh_path)
    flat = road_flatness(mesh["vertices"], mesh["semantic"], full.poses[0][:3, 3])
    result = {
        "config": a.config or "cpu", "held_out_frame": HELD_OUT, "points": int(len(xyz)),
        "abs_sdf_median_m": float(np.median(sdf)), "abs_sdf_p90_m": float(np.percentile(sdf, 90)),
        "road_flatness": flat, "train_s": summary.get("train_s"),
        "mesh_faces": int(len(mesh["faces"])),
    }
    (a.out / "kitti_holdout.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

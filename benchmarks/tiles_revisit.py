"""A second pass over the same streets: does it improve the tiles, without a second surface?

    python benchmarks/tiles_revisit.py DATA OUT --tiles 60 [--config cpu] [--set K=V ...]

DATA is a simulated SemanticKITTI city. ``OUT/revisit/`` becomes a folder dataset that drives
the route twice: first its even scans, then its odd ones, so the second pass sees the same
streets from viewpoints about a scan's spacing away (a loop revisit). The tiled map is made from
the first pass (``map --max-scans``), meshed and scored; then ``map --resume`` takes the second
pass, which updates the tiles it sees, and the map is meshed and scored again.

Reported for both, and for a reference map of the same scans in drive order in one go: PRBonn
F@0.1 / F@0.2 and CD-L1, mIoU, and the mesh area per m^2 of ground (over the 0.5 m cells that
hold ground-truth points). The first pass sees less than both, so its area is lower for that
reason alone; a duplicated surface would put a second sheet wherever both passes saw a street
and lift the revisited map's area above the one-pass reference's, by up to 2x.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np


def revisit_folder(data: Path, out: Path) -> tuple[Path, int, int]:
    """The drive's even scans, then its odd ones, as a folder dataset; returns it, the length
    of the first pass and of both."""
    from panomap.io import open_dataset
    from panomap.io.folder import write_folder_poses, write_folder_scan

    ds = open_dataset(data)
    order = list(range(0, len(ds), 2)) + list(range(1, len(ds), 2))
    poses = []
    for k, i in enumerate(order):
        s = ds[i]
        write_folder_scan(out, k, s.points, s.remission, s.semantic, s.instance, fmt="bin")
        poses.append(s.pose)
    write_folder_poses(out, np.stack(poses), fmt="kitti")
    return out, len(range(0, len(ds), 2)), len(ds)


def area_per_ground_m2(mesh_path: Path, gt_xyz: np.ndarray, cell_m: float = 0.5) -> float:
    from panomap.mesh.sample import load_mesh

    mesh = load_mesh(mesh_path)
    occupied = {tuple(c) for c in np.floor(gt_xyz[:, :2] / cell_m).astype(np.int64).tolist()}
    cent = np.floor(mesh.triangles_center[:, :2] / cell_m).astype(np.int64)
    inside = np.fromiter((tuple(c) in occupied for c in cent.tolist()), bool, len(cent))
    return float(mesh.area_faces[inside].sum() / (len(occupied) * cell_m**2))


def scores(run: Path, gt: Path, gt_xyz: np.ndarray, panomap: list[str]) -> dict:
    for argv in (["mesh", str(run), "-q"], ["eval", str(run), "--gt", str(gt)]):
        subprocess.run([*panomap, *argv], check=True, capture_output=True)
    m = json.loads((run / "metrics.json").read_text())
    by_t = m["prbonn"]["by_threshold"]
    return {"f_0.1": by_t["0.1"]["fscore"], "f_0.2": by_t["0.2"]["fscore"],
            "cd_l1_m": m["prbonn"]["chamfer_l1_m"], "miou": m["semantic"]["miou"],
            "mesh_m2_per_ground_m2": area_per_ground_m2(run / "mesh" / "scene.ply", gt_xyz)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--tiles", type=float, required=True)
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--set", dest="sets", nargs="*", default=[])
    a = ap.parse_args()
    from panomap.eval.ground_truth import load_gt_points

    panomap = [sys.executable, "-m", "panomap.cli"]
    data, n1, n = revisit_folder(a.data, a.out / "revisit")
    run, gt = a.out / "run", a.data / "ground_truth"
    gt_xyz, _ = load_gt_points(gt)
    sets = [x for s in a.sets for x in ("--set", s)]
    subprocess.run([*panomap, "map", str(data), "--config", a.config, "--tiles", f"{a.tiles:g}",
                    "--max-scans", str(n1), "--out", str(run), "--overwrite", "-q", *sets],
                   check=True)
    first = scores(run, gt, gt_xyz, panomap)
    # The run keeps its --max-scans; the revisit is the rest of the drive arriving.
    subprocess.run([*panomap, "map", str(data), "--out", str(run), "--resume", "--max-scans",
                    str(n), "-q"], check=True)
    second = scores(run, gt, gt_xyz, panomap)
    s = json.loads((run / "map_summary.json").read_text())
    # The reference: the same scans in drive order, mapped in one go. Its mesh area per m^2 is
    # what a map of this coverage has without a second sheet.
    ref = a.out / "one_pass"
    subprocess.run([*panomap, "map", str(a.data), "--config", a.config, "--tiles", f"{a.tiles:g}",
                    "--out", str(ref), "--overwrite", "-q", *sets], check=True)
    report = {"first_pass": first, "after_revisit": second,
              "one_pass_reference": scores(ref, gt, gt_xyz, panomap), "first_pass_scans": n1,
              "revisit_keyframes_new": s["keyframes_new"], "tiles_updated": s["tiles_trained"],
              "tiles": s["tiles"]}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()

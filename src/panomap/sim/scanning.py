"""The scan loop: cast, write each scan as soon as it exists, accumulate the ground-truth points.

Only the current tile neighbourhood and this scan's movers are in memory, so a 3000-scan city
streams to disk with bounded RAM. Every ``checkpoint_every`` scans the ground-truth accumulator is
saved atomically with the next scan index; a rerun with the same preset and seed resumes there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write
from panomap.sim.city import City
from panomap.sim.gt_points import VoxelAccumulator
from panomap.sim.lidar import LidarModel, MeshScene, scan
from panomap.sim.movers import MovingCar, Pedestrian, movers_meshes


def _load_checkpoint(path: Path, tag: str, acc: VoxelAccumulator) -> tuple[int, np.ndarray]:
    if not path.is_file():
        return 0, np.zeros(1 << 16, np.int64)
    with np.load(path, allow_pickle=False) as z:
        if str(z["tag"]) != tag:
            return 0, np.zeros(1 << 16, np.int64)
        acc.restore(z["rows"], int(z["parts"]))
        return int(z["next_scan"]), z["histogram"].copy()


def _save_checkpoint(path: Path, tag: str, next_scan: int, acc: VoxelAccumulator,
                     histogram: np.ndarray) -> None:
    rows, parts = acc.state()
    atomic_write(path, lambda tmp: np.savez(tmp, tag=tag, next_scan=next_scan, rows=rows,
                                            parts=parts, histogram=histogram), ".npz")


def run_scans(city: City, lidar: LidarModel, poses: np.ndarray, cars: list[MovingCar],
              people: list[Pedestrian], seq_dir: Path, checkpoint: Path, seed: int, tag: str,
              progress: bool = False, checkpoint_every: int = 250) -> dict:
    """Simulate and write every scan, then ``points.ply`` next to the checkpoint; returns the
    class histogram and the ground-truth point count."""
    from panomap.io.semantic_kitti import write_scan

    dirs = lidar.directions()
    acc = VoxelAccumulator(spill_dir=checkpoint.parent / "points_parts")
    start, histogram = _load_checkpoint(checkpoint, tag, acc)
    steps = range(start, len(poses))
    if progress:
        from tqdm import tqdm

        steps = tqdm(steps, total=len(poses), initial=start, desc="scans", unit="scan")
    # Objects belong to the tile of their anchor but reach up to ~15 m beyond it.
    radius = lidar.max_range_m + 20.0
    for k in steps:
        xy = poses[k, :2, 3]
        static = city.scene_at(xy, radius)
        moving = MeshScene(movers_meshes(city.net, cars, people, k, xy, radius))
        rng = np.random.default_rng([int(seed), 0x5CA9, k])  # per scan: resumable, reproducible
        res = scan(lidar, dirs, poses[k], static, moving, rng)
        write_scan(seq_dir, k, res.points, res.remission, res.semantic, res.instance)
        acc.add(res.static_world, res.static_semantic, res.static_instance)
        histogram += np.bincount(res.semantic, minlength=1 << 16)
        if checkpoint_every and (k + 1) % checkpoint_every == 0 and k + 1 < len(poses):
            _save_checkpoint(checkpoint, tag, k + 1, acc, histogram)
    hist = {int(i): int(histogram[i]) for i in np.nonzero(histogram)[0]}
    count = acc.write_ply(checkpoint.parent / "points.ply")
    return {"gt_points": count, "class_histogram": hist}

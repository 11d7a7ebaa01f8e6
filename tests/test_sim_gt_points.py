"""The ground-truth point accumulator: first hit per voxel, in memory or spilled by tiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from plyfile import PlyData

from panomap.sim.gt_points import VoxelAccumulator


def _batches(n: int = 12, size: int = 5000):
    rng = np.random.default_rng(0)
    for _ in range(n):
        xyz = rng.uniform(-150, 150, (size, 3)) * np.array([1, 1, 0.02])
        yield xyz, rng.integers(40, 52, size).astype(np.uint16), np.zeros(size, np.uint16)


def _read(path: Path) -> np.ndarray:
    v = PlyData.read(str(path))["vertex"]
    rows = np.stack([v["x"], v["y"], v["z"], v["semantic_raw"]], 1)
    return rows[np.lexsort(rows.T[::-1])]


def test_spilled_and_in_memory_accumulators_agree(tmp_path: Path):
    mem = VoxelAccumulator(voxel=0.5)
    spill = VoxelAccumulator(voxel=0.5, merge_every=8000, spill_dir=tmp_path / "parts",
                             max_rows=10_000, tile_voxels=64)
    for xyz, sem, inst in _batches():
        # Every batch is added twice, the second time with other labels: the first must win.
        for acc in (mem, spill):
            acc.add(xyz, sem, inst)
            acc.add(xyz, sem + 10, inst)
    assert spill.parts > 1
    n_mem = mem.write_ply(tmp_path / "mem.ply")
    n_spill = spill.write_ply(tmp_path / "spill.ply")
    assert n_mem == n_spill
    a, b = _read(tmp_path / "mem.ply"), _read(tmp_path / "spill.ply")
    assert np.array_equal(a, b)
    assert a[:, 3].max() < 52  # no second-batch labels survived
    assert not (tmp_path / "parts").exists()
    keys = np.floor(a[:, :3] / 0.5)
    assert len(np.unique(keys, axis=0)) > 0.99 * len(keys)

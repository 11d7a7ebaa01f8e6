"""The samplers put their points where they promise, in the proportions they promise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from panomap.config import SamplingConfig
from panomap.io.voxels import voxel_keys as voxel_hash
from panomap.scene.normalize import Normalizer
from panomap.scene.replay import ReplayMemory
from panomap.scene.sampling import Pool, Sampler, layer_counts

NORM = Normalizer(np.array([-50.0, -50.0, -10.0]), np.array([50.0, 50.0, 10.0]))


def _points(n: int, rng, number: int = 0, lo=(-20, -20, 0), hi=(20, 20, 3), label=9):
    xyz = rng.uniform(lo, hi, (n, 3)).astype(np.float32)
    lab = np.full(n, label, np.uint8)
    return {"xyz": xyz, "normal": np.tile(np.float32([0, 0, 1]), (n, 1)), "label": lab,
            "near_instance": lab == 1, "keyframe": np.full(n, number, np.int32)}


def _pool(rng):
    memory = _points(5000, rng)
    memory["near_instance"][:100] = True
    newest = _points(2000, rng, number=1, lo=(20, -5, 0), hi=(30, 5, 3), label=13)
    return Pool(memory, newest), memory, newest


def test_off_surface_layers_land_where_promised():
    rng = np.random.default_rng(0)
    cfg = SamplingConfig(surface_points_per_iter=4000, near_surface_sigma_m=0.1,
                         off_surface_points_per_iter=None)  # as many as N_g
    sampler = Sampler(cfg, NORM)
    pool, _, newest = _pool(rng)
    lo, hi = NORM.unit_box(newest["xyz"].min(0), newest["xyz"].max(0))
    b = sampler.sample(pool, lo, hi, rng)
    c = b.counts
    glob = b.off_xyz[: c["global"]]
    local = b.off_xyz[c["global"] : c["global"] + c["local"]]
    near = b.off_xyz[c["global"] + c["local"] :]
    assert np.all(np.abs(glob) <= 1.0) and glob.std(axis=0).min() > 0.5  # spans the cube
    assert np.all((local >= lo - 1e-6) & (local <= hi + 1e-6))
    # Near-surface points lie within a few sigma_h (metres) of the batch's surface points.
    dist_m, _ = cKDTree(NORM.to_world(b.surf_xyz)).query(NORM.to_world(near))
    assert np.all(dist_m < 5 * 0.1 * np.sqrt(3)) and np.median(dist_m) > 0.02
    assert len(glob) == 2200 and len(local) == 1400 and len(near) == 400


def test_layer_proportions_and_switching_off():
    cfg = SamplingConfig(off_surface_global=0.55, off_surface_local=0.35, off_surface_near=0.10)
    assert layer_counts(1001, cfg) == {"global": 551, "local": 350, "near": 100}
    off = SamplingConfig(off_surface_global=1.0, off_surface_local=0.0, off_surface_near=0.0)
    assert layer_counts(1000, off) == {"global": 1000, "local": 0, "near": 0}
    with pytest.raises(ValueError, match="must be 1"):
        SamplingConfig(off_surface_global=0.5, off_surface_local=0.35, off_surface_near=0.1)


def test_surface_split_instances_old_new():
    rng = np.random.default_rng(1)
    cfg = SamplingConfig(surface_points_per_iter=4000, instance_points_per_iter=400)
    pool, memory, newest = _pool(rng)
    idx, counts = Sampler(cfg, NORM).surface_indices(pool, rng)
    assert counts == {"instance": 400, "old": 2700, "new": 900}  # 75/25 of the 3600 left
    assert np.all(pool.arrays["near_instance"][idx[:400]])
    assert np.all(idx[400:3100] < pool.n_old) and np.all(idx[3100:] >= pool.n_old)
    # The first keyframe has no memory: everything comes from it.
    first = Pool({k: v[:0] for k, v in memory.items()}, newest)
    idx, counts = Sampler(cfg, NORM).surface_indices(first, rng)
    assert counts["old"] == 0 and counts["new"] == 4000


def test_replay_memory_stays_under_its_cap_and_covers_space():
    rng = np.random.default_rng(2)
    mem = ReplayMemory(voxel_size_m=1.0, per_voxel=4, max_points=3000)
    for k in range(8):
        mem.insert(_points(4000, rng, number=k, lo=(-10, -10, 0), hi=(10, 10, 2)), rng)
        assert len(mem) <= 3000
    _, counts = np.unique(mem.data["voxel"], return_counts=True)
    assert counts.max() <= 4
    assert len(counts) == 20 * 20 * 2  # every voxel keeps at least one point
    # Reservoir: each keyframe keeps about an equal share of the memory.
    share = np.bincount(mem.data["keyframe"], minlength=8) / len(mem)
    assert np.all(np.abs(share - 1 / 8) < 0.04)


def test_replay_state_roundtrip():
    rng = np.random.default_rng(3)
    mem = ReplayMemory(0.2, 2, 10_000)
    mem.insert(_points(500, rng), rng)
    other = ReplayMemory(0.2, 2, 10_000)
    other.load_state_dict(mem.state_dict())
    assert np.array_equal(other.data["xyz"], mem.data["xyz"])
    assert voxel_hash(np.zeros((1, 3)), 0.2).dtype == np.int64


@pytest.mark.parametrize("max_points", [1_000_000, 3_000, 900])
def test_the_incremental_merge_keeps_exactly_what_the_full_sort_keeps(max_points, monkeypatch):
    def points(rng, n, centre):
        xyz = (centre + rng.normal(0, 2.0, (n, 3))).astype(np.float32)
        return {"xyz": xyz, "normal": np.tile(np.float32([0, 0, 1]), (n, 1)),
                "label": rng.integers(0, 20, n).astype(np.uint8),
                "near_instance": rng.random(n) < 0.1, "keyframe": np.full(n, 0, np.int32)}

    fast, full = ReplayMemory(0.5, 2, max_points), ReplayMemory(0.5, 2, max_points)
    monkeypatch.setattr(full, "_merge_sorted", lambda new: None)  # always the whole sort
    rf, rg, rng = np.random.default_rng(3), np.random.default_rng(3), np.random.default_rng(4)
    for k in range(8):  # overlapping keyframes along a street, some voxels revisited
        kf = points(rng, 2_000, np.array([3.0 * k, 0.0, 0.0]))
        fast.insert(kf, rf)
        full.insert(kf, rg)
        assert set(fast.data) == set(full.data)
        for name in fast.data:
            np.testing.assert_array_equal(fast.data[name], full.data[name], err_msg=name)
    assert len(fast) == len(full) <= max_points and len(fast) > 0

"""Table III's growth curve: map memory against the number of scans on one long sequence.

One pass over the first ``max(scans)`` scans, every 3rd a keyframe. The TSDF is fused as the
baseline fuses it (Open3D VoxelBlockGrid, cube-map depth faces) and its allocated blocks are
counted at each checkpoint. panomap's map is its network, whose size does not depend on the
data (its parameters are counted per preset); what grows with the data is the replay memory
that trains it, which is reported beside it: cpu.yaml's bounded voxel reservoir (the keyframe
points go through the same filtering and voxel hashing as in training; normals, which do not
change what is kept, are not estimated) and the authors' unbounded store (every keyframe point).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.config import load_config
from panomap.scene.replay import FIELDS


def _bytes_per_point() -> int:
    return int(sum(np.dtype(t).itemsize * (w or 1) for t, w in FIELDS.values()))


def network_bytes() -> dict[str, int]:
    """float32 bytes of each preset's scene model and of the SIREN baseline's SDF network."""
    from panomap.baseline.siren import sdf_network_bytes, siren_config
    from panomap.scene.model import SceneModel, model_bytes

    out = {}
    for name in ("paper", "authors", "cpu_fourier", "cpu"):
        out[name] = model_bytes(SceneModel(load_config(name).model, 1.0))
    siren = siren_config(load_config("cpu_fourier"), 1.0, 1)
    out["siren"] = sdf_network_bytes(SceneModel(siren.model, 1.0))
    return out


def memory_growth(data: Path, scans: tuple[int, ...], tsdf_voxel_m: float = 0.1,
                  progress: bool = True) -> dict:
    """Memory at each scan count of ``scans`` (a dict of rows, one per count)."""
    from tqdm import tqdm

    from panomap.baseline.tsdf import BYTES_PER_VOXEL, _integrate_scan, _new_grid
    from panomap.io import open_dataset
    from panomap.scene.normalize import make_normalizer
    from panomap.scene.preprocess import thinned, usable_scan
    from panomap.scene.replay import ReplayMemory

    cfg = load_config("cpu")
    ds = open_dataset(data)
    last = min(max(scans), len(ds))
    norm = make_normalizer(None, None, ds.poses[:last], cfg.data.max_range_m)
    s = cfg.sampling
    memory = ReplayMemory(s.replay_voxel_size_m, s.replay_points_per_voxel, s.replay_max_points)
    rng = np.random.default_rng(0)
    block_res = 8
    vbg = _new_grid(tsdf_voxel_m, block_res, block_count=20_000)
    nets = network_bytes()
    rows, all_points, keyframes = [], 0, 0
    marks = sorted({min(n, last) for n in scans})
    bar = tqdm(range(last), desc="memory growth", unit="scan", disable=not progress)
    for i in bar:
        if i % s.keyframe_every == 0:
            scan = ds[i]
            pts = usable_scan(scan, cfg.data)[0]
            if len(pts):
                _integrate_scan(vbg, pts.points, scan.pose, 256, 2, cfg.data.max_range_m, 4.0)
                pts = thinned(pts, s.keyframe_voxel_size_m)
                xyz = pts.points_world()
                xyz = xyz[norm.inside(xyz)].astype(np.float32)
                n = len(xyz)
                memory.insert({"xyz": xyz, "normal": np.zeros((n, 3), np.float32),
                               "label": np.zeros(n, np.uint8),
                               "near_instance": np.zeros(n, bool),
                               "keyframe": np.full(n, keyframes, np.int32)}, rng)
                all_points += n
            keyframes += 1
        if i + 1 in marks:
            rows.append({
                "scans": i + 1, "keyframes": keyframes,
                "tsdf_bytes": int(vbg.hashmap().size()) * block_res**3 * BYTES_PER_VOXEL,
                "replay_cpu_bytes": memory.nbytes, "replay_cpu_points": len(memory),
                "replay_unbounded_bytes": all_points * _bytes_per_point(),
                "replay_unbounded_points": all_points,
                **{f"model_{k}_bytes": v for k, v in nets.items()},
            })
    return {"data": str(data), "tsdf_voxel_m": tsdf_voxel_m, "rows": rows}

"""Map memory of the TSDF baseline against the number of scans, for the per-km^2 comparison.

    python benchmarks/tsdf_memory.py DATA --scans 1000 3000 [--config cpu] [--voxel-m 0.1]

Each count runs `panomap baseline tsdf`'s fusion (`baseline.tsdf.run_tsdf`, the same keyframes,
range limits and dynamic removal as `map` with that config) on the first N scans and prints one
JSON line: keyframes, allocated VoxelBlockGrid blocks and their bytes (float32 TSDF + weight, the
figure `baseline tsdf` reports as the map's memory), mesh size and wall time. Nothing is scored,
so a city needs no evaluation pass.
"""

from __future__ import annotations

import argparse
import json
import resource
from pathlib import Path

from panomap.baseline.tsdf import run_tsdf
from panomap.config import load_config
from panomap.io import open_dataset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--scans", type=int, nargs="+", required=True)
    ap.add_argument("--config", default="cpu")
    ap.add_argument("--voxel-m", type=float, default=0.1)
    a = ap.parse_args()
    cfg = load_config(a.config)
    dataset = open_dataset(a.data)
    for n in a.scans:
        data = cfg.data.model_copy(update={"max_scans": n})
        res = run_tsdf(dataset, data, cfg.sampling.keyframe_every, a.voxel_m, progress=False)
        print(json.dumps({"scans": n, "keyframes": res.num_keyframes, "blocks": res.num_blocks,
                          "block_bytes": res.block_bytes, "map_bytes": res.memory_bytes,
                          "mesh_vertices": len(res.vertices), "mesh_faces": len(res.faces),
                          "wall_s": round(res.seconds, 1),
                          "peak_rss_mb_so_far": resource.getrusage(
                              resource.RUSAGE_SELF).ru_maxrss / 1024}), flush=True)


if __name__ == "__main__":
    main()

"""How a drive splits into tiles, without training: tiles, keyframe-tile pairs, points per tile.

    python benchmarks/tiles_survey.py DATA --tiles 60 [--overlap-m 10] [--max-scans N]

This is the survey pass of `panomap map --tiles` alone (it reads each keyframe once, no
normals), so the cost of a tiled map can be estimated before training it: a tile costs
``keyframes x iterations_per_keyframe + final_iterations`` iterations plus one normal
estimate per keyframe it trains on.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path)
    ap.add_argument("--tiles", type=float, required=True)
    ap.add_argument("--overlap-m", type=float, default=10.0)
    ap.add_argument("--max-scans", type=int)
    ap.add_argument("--config", default="cpu")
    a = ap.parse_args()
    from panomap.config import load_config
    from panomap.io import open_dataset
    from panomap.scene.preprocess import keyframe_indices
    from panomap.tiles.runner import new_index
    from panomap.tiles.survey import survey

    cfg = load_config(a.config)
    cfg.tiles.size_m, cfg.tiles.overlap_m = a.tiles, a.overlap_m
    ds = open_dataset(a.data)
    index = new_index(cfg, a.data, "00", None, None)
    t0 = time.perf_counter()
    kf = keyframe_indices(len(ds), cfg.sampling.keyframe_every, a.max_scans)
    survey(index, ds, kf, cfg, progress=False)
    live = [e for e in index.tiles.values() if e.core_points >= cfg.tiles.min_points]
    per = np.array([len(e.keyframes) for e in live])
    lo = np.min([e.core_min_m for e in live], axis=0)
    hi = np.max([e.core_max_m for e in live], axis=0)
    print(json.dumps({
        "keyframes": len(kf), "tiles": len(live), "tile_keyframes": int(per.sum()),
        "keyframes_per_tile_mean": float(per.mean()), "keyframes_per_tile_max": int(per.max()),
        "tiles_per_keyframe_mean": float(per.sum() / len(kf)),
        "tiled_area_km2": len(live) * a.tiles**2 / 1e6,
        "grid_extent_m": (hi - lo).tolist(), "survey_s": time.perf_counter() - t0}, indent=1))


if __name__ == "__main__":
    main()

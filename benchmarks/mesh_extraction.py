"""Mesh extraction time, dense vs coarse-to-fine, on one trained run (BENCHMARKS.md).

    .venv/bin/python benchmarks/mesh_extraction.py RUN [--resolution-m 0.2] [--coarse-factor 8]

Both modes mesh the same grid (the paper's eqs. 16-17 over the map) with the same SceneMap; the
script reports SDF queries, wall time, triangles and how far apart the two surfaces are.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import torch

from panomap.config import MeshConfig
from panomap.eval.metrics import reconstruction_metrics
from panomap.mesh.extract import extract_mesh
from panomap.mesh.scene_mesh import grid_for_scene, map_mask
from panomap.tiles.load import load_map


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--resolution-m", type=float, default=0.2)
    ap.add_argument("--coarse-factor", type=int, default=8)
    ap.add_argument("--safety", type=float, default=1.5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--mask-distance-m", type=float, default=0.5,
                    help="Near-the-map mask of both modes; 0 = mesh everywhere.")
    ap.add_argument("--out", type=Path, default=None, help="Write the numbers as JSON here.")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    scene = load_map(args.run)
    cfg = MeshConfig(resolution_m=args.resolution_m, coarse_factor=args.coarse_factor,
                     refine_safety=args.safety, mask_distance_m=args.mask_distance_m or None)
    mask = map_mask(scene, cfg)
    grid = grid_for_scene(scene, cfg)
    rows: dict[str, dict] = {}
    all_seconds: dict[str, list[float]] = {}
    # CPU seconds (all threads of this process) as well: the wall time of a run on this shared
    # machine depends on what the other processes do meanwhile, its CPU time much less.
    all_cpu: dict[str, list[float]] = {}
    # coarse-to-fine runs before and after dense and keeps its faster time, so that a change in
    # the machine's load during the (long) dense run does not decide the ratio on its own.
    for name, c2f in (("coarse-to-fine", True), ("dense", False), ("coarse-to-fine", True)):
        t0, c0 = time.perf_counter(), time.process_time()
        r = extract_mesh(scene.sdf, grid, coarse_to_fine=c2f, coarse_factor=cfg.coarse_factor,
                         safety=cfg.refine_safety, chunk=cfg.query_chunk_points,
                         tile_cells=cfg.tile_cells, mask=mask)
        sec, cpu = time.perf_counter() - t0, time.process_time() - c0
        all_seconds.setdefault(name, []).append(sec)
        all_cpu.setdefault(name, []).append(cpu)
        if name in rows and rows[name]["seconds"] <= sec:
            continue
        rows[name] = {"seconds": sec, "queries": r.num_queries,
                      "triangles": len(r.faces), "vertices": len(r.vertices), "result": r}
    a, b = rows["coarse-to-fine"]["result"], rows["dense"]["result"]
    gap = reconstruction_metrics(a.vertices, b.vertices, threshold_m=1e-4)
    out = {
        "run": str(args.run), "resolution_m": args.resolution_m,
        "coarse_factor": args.coarse_factor, "safety": args.safety,
        "mask_distance_m": cfg.mask_distance_m,
        "grid_nodes": grid.shape, "grid_num_nodes": grid.num_nodes,
        "n_x": grid.n_x, "n_z": grid.n_z, "z_start": grid.z_start,
        **{f"{k}_{q}": v[q] for k, v in rows.items()
           for q in ("seconds", "queries", "triangles", "vertices")},
        "all_seconds": all_seconds, "all_cpu_seconds": all_cpu,
        "load_average_after": list(os.getloadavg()),
        "speedup": rows["dense"]["seconds"] / rows["coarse-to-fine"]["seconds"],
        "cpu_speedup": min(all_cpu["dense"]) / min(all_cpu["coarse-to-fine"]),
        "query_ratio": rows["dense"]["queries"] / rows["coarse-to-fine"]["queries"],
        "surface_gap_chamfer_l1_m": gap["chamfer_l1_m"],
        "vertices_identical_fraction": min(gap["precision"], gap["recall"]),
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text)
    print(f"dense / coarse-to-fine time: {out['speedup']:.1f}x (CPU {out['cpu_speedup']:.1f}x),"
          f" queries {out['query_ratio']:.1f}x,"
          f" triangles {len(b.faces)} vs {len(a.faces)}, gap {gap['chamfer_l1_m']:.2e} m")


if __name__ == "__main__":
    main()

"""Seams of a tiled map: F@0.1 m near tile borders vs in tile interiors, and mesh area per m^2.

    python benchmarks/tiles_seams.py TILED_RUN DATA/ground_truth [--untiled RUN]

Both runs need mesh/scene.ply (`panomap mesh`). Mesh samples and GT points are voxel-downsampled
to 5 cm (the PRBonn protocol); each is put in the "border" band when it lies within --band-m of a
border between two trained tiles, else in the "interior". Precision counts the band's mesh
samples within 0.1 m of the GT, recall the band's GT points within 0.1 m of the mesh (the
distances are taken against all points, so a surface just across the band edge still counts).
A surface duplicated in the overlaps shows as more mesh area per m^2 of ground (xy) in the band
than in the interior, and more than the untiled map has in the same band; a second sheet also
drops precision only a little, so the area ratio is the test for it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def border_distance(xy: np.ndarray, index) -> np.ndarray:
    """Distance to the nearest border between two trained tiles (inf where there is none)."""
    grid = index.tile_grid()
    live = {t for t, e in index.tiles.items() if e.trained_keyframes}
    cell = grid.cell(xy)
    out = np.full(len(xy), np.inf)
    for (i, j) in {tuple(c) for c in cell.tolist()}:
        if f"x{i}_y{j}" not in live:
            continue
        sel = np.flatnonzero((cell[:, 0] == i) & (cell[:, 1] == j))
        lo, hi = grid.core(i, j)
        p = xy[sel]
        for (di, dj), d in (((-1, 0), p[:, 0] - lo[0]), ((1, 0), hi[0] - p[:, 0]),
                            ((0, -1), p[:, 1] - lo[1]), ((0, 1), hi[1] - p[:, 1])):
            if f"x{i + di}_y{j + dj}" in live:
                out[sel] = np.minimum(out[sel], d)
    return out


def region_scores(mesh_path: Path, gt_xyz: np.ndarray, index, band_m: float, t_m: float,
                  n: int) -> dict:
    from panomap.eval.metrics import nearest_distances
    from panomap.eval.protocols import _voxel_down
    from panomap.mesh.sample import load_mesh, sample_mesh_points

    mesh = load_mesh(mesh_path)
    pred = _voxel_down(sample_mesh_points(mesh, n, seed=0), 0.05)
    gt = _voxel_down(gt_xyz, 0.05)
    acc, com = nearest_distances(pred, gt), nearest_distances(gt, pred)
    pb = border_distance(pred[:, :2], index) < band_m
    gb = border_distance(gt[:, :2], index) < band_m
    # Mesh area per m^2 of xy, by region: face centroids decide the region of a face.
    cent = mesh.triangles_center[:, :2]
    fb = border_distance(cent, index) < band_m
    lo, hi = gt[:, :2].min(axis=0), gt[:, :2].max(axis=0)
    cells = np.stack(np.meshgrid(np.arange(lo[0], hi[0], 0.5), np.arange(lo[1], hi[1], 0.5)),
                     -1).reshape(-1, 2)
    cb = border_distance(cells, index) < band_m
    out = {}
    for name, pm, gm, fm, cm in (("border", pb, gb, fb, cb), ("interior", ~pb, ~gb, ~fb, ~cb)):
        p, r = float(np.mean(acc[pm] < t_m)), float(np.mean(com[gm] < t_m))
        out[name] = {"precision": p, "recall": r, "fscore": 2 * p * r / max(p + r, 1e-12),
                     "mesh_samples": int(pm.sum()), "gt_points": int(gm.sum()),
                     "mesh_m2_per_m2": float(mesh.area_faces[fm].sum() / (cm.sum() * 0.25))}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("gt", type=Path)
    ap.add_argument("--untiled", type=Path, help="An untiled run of the same data, for reference.")
    ap.add_argument("--band-m", type=float, default=2.0)
    ap.add_argument("--threshold-m", type=float, default=0.1)
    ap.add_argument("--samples", type=int, default=1_000_000)
    a = ap.parse_args()
    from panomap.eval.ground_truth import load_gt_points
    from panomap.tiles.index import read_index

    index = read_index(a.run)
    gt_xyz, _ = load_gt_points(a.gt)
    res = {"tiled": region_scores(a.run / "mesh" / "scene.ply", gt_xyz, index, a.band_m,
                                  a.threshold_m, a.samples)}
    if a.untiled is not None:  # the same bands, on a map that has no borders
        res["untiled"] = region_scores(a.untiled / "mesh" / "scene.ply", gt_xyz, index,
                                       a.band_m, a.threshold_m, a.samples)
    print(json.dumps(res, indent=1))
    for k, r in res.items():
        b, i = r["border"], r["interior"]
        print(f"{k}: F@{a.threshold_m:g} border {100 * b['fscore']:.2f} % vs interior "
              f"{100 * i['fscore']:.2f} %; mesh m^2 per m^2 border {b['mesh_m2_per_m2']:.3f} vs "
              f"interior {i['mesh_m2_per_m2']:.3f}")


if __name__ == "__main__":
    main()

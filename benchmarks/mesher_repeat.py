"""Do Open3D's surface reconstructions repeat? Poisson and ball pivoting, as the instance
baselines call them, run N times on one fixed one-sided scan of a car-sized box.

    python benchmarks/mesher_repeat.py [--runs 4]

Prints, per method, the sha256 of each run's vertices + faces, raw and after
``canonical_mesh`` (the sort the TSDF baseline applies), and the spread of vertex count, face
count and area. Equal hashes after sorting mean only the order changed (fixable by sorting);
unequal ones mean the geometry itself changes from run to run.
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np
import trimesh

from panomap.baseline.tsdf import canonical_mesh
from panomap.instance.baselines import ball_pivoting_mesh, poisson_mesh

HALF = np.array([2.1, 0.9, 0.75])


class _Box:
    def contains(self, v: np.ndarray, margin: float) -> np.ndarray:
        return np.all(np.abs(v) < HALF + margin, axis=1)


def _sha(v: np.ndarray, f: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(v).tobytes() +
                          np.ascontiguousarray(f).tobytes()).hexdigest()[:12]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    a = ap.parse_args()
    box = trimesh.creation.box(extents=2 * HALF)
    pts = np.asarray(trimesh.sample.sample_surface(box, 6000, seed=1)[0])
    pts = pts[pts[:, 1] < 0.5]  # seen from one side (-y), as a parked car from the street
    origins = np.tile([0.0, -8.0, 1.0], (len(pts), 1))
    makers = {"poisson": lambda: poisson_mesh(pts, origins, _Box()),
              "ball pivoting": lambda: ball_pivoting_mesh(pts, origins)}
    for name, make in makers.items():
        meshes = [make() for _ in range(a.runs)]
        raw = [_sha(m.vertices, m.faces) for m in meshes]
        canon = [_sha(*canonical_mesh(np.asarray(m.vertices), np.asarray(m.faces)))
                 for m in meshes]
        print(f"{name}: raw {raw}; sorted {canon}; vertices "
              f"{sorted({len(m.vertices) for m in meshes})}, faces "
              f"{sorted({len(m.faces) for m in meshes})}, area "
              f"{min(m.area for m in meshes):.4f}-{max(m.area for m in meshes):.4f} m^2; "
              f"{'repeats' if len(set(canon)) == 1 else 'does NOT repeat'}")


if __name__ == "__main__":
    main()

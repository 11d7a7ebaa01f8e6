"""Where a car was observed, its points are the truth: the completion and the observations united.

The prior's surface is smooth and off by centimetres to decimetres wherever the car is a shape
it cannot express (a pickup's open bed, a truck's box), and marching cubes on a 6-9 cm grid
rounds it further; it can also hold surface where the sensor saw straight through (a bed the
prior filled). So the completion's faces within ``radius_m`` of an observed point, or of its
left-right mirror image about the car's fitted centre plane (cars are symmetric), give way to a
ball-pivoting mesh of those points (normals towards the sensor, or its mirror image), and faces
lying on a sensor ray more than ``carve_margin_m`` in front of that ray's hit are dropped. Where
nothing was seen, the prior's surface stays. The result is the union of two meshes, not one
closed surface. (Pulling the prior's vertices onto the points instead, keeping its topology,
gained less: ``benchmarks/prior_generalisation.py eval --union-m`` measures the union;
docs/benchmarks-log/instances.md has both.)
"""

from __future__ import annotations

import numpy as np

from panomap.instance.box import CarBox

MIRROR = np.array([1.0, -1.0, 1.0])


def mirrored(box: CarBox, pts: np.ndarray) -> np.ndarray:
    """World points reflected in the box's left-right centre plane."""
    return box.from_unit(box.to_unit(pts) * MIRROR)


def seen_through(query: np.ndarray, pts: np.ndarray, origins: np.ndarray, margin_m: float,
                 angle_deg: float = 0.5) -> np.ndarray:
    """Which query points lie in observed free space: a sensor saw a hit within ``angle_deg`` of
    their direction more than ``margin_m`` beyond them, so its ray passed through them."""
    from scipy.spatial import cKDTree

    out = np.zeros(len(query), dtype=bool)
    keys, group = np.unique(np.round(origins, 3), axis=0, return_inverse=True)
    tol = 2.0 * np.sin(np.radians(angle_deg) / 2.0)  # the chord between two unit vectors
    for g, o in enumerate(keys):
        rays = pts[group.ravel() == g] - o
        rng = np.linalg.norm(rays, axis=1)
        q = query - o
        q_rng = np.linalg.norm(q, axis=1)
        d, i = cKDTree(rays / rng[:, None]).query(q / q_rng[:, None], k=1,
                                                  distance_upper_bound=tol)
        hit = np.isfinite(d)
        out[hit] |= rng[i[hit]] > q_rng[hit] + margin_m
    return out


def union_mesh(mesh, pts: np.ndarray, origins: np.ndarray, box: CarBox, radius_m: float,
               carve_margin_m: float = 0.1, mirror: bool = True):
    """The observed surface (ball pivoting on the world points and, with ``mirror``, their
    mirror images) plus the faces of the world ``mesh`` farther than ``radius_m`` from all of
    those points and not in front of a hit on a sensor ray."""
    import trimesh
    from scipy.spatial import cKDTree

    from panomap.instance.baselines import ball_pivoting_mesh

    pts = np.asarray(pts, dtype=np.float64)
    origins = np.asarray(origins, dtype=np.float64)
    if mirror:
        pts, origins = (np.concatenate([pts, mirrored(box, pts)]),
                        np.concatenate([origins, mirrored(box, origins)]))
    seen = ball_pivoting_mesh(pts, origins)
    if seen is None:
        return mesh.copy()
    centres = mesh.triangles_center
    keep = cKDTree(pts).query(centres, k=1)[0] > radius_m
    keep &= ~seen_through(centres, pts, origins, carve_margin_m)
    kept = mesh.submesh([np.flatnonzero(keep)], append=True) if keep.any() else None
    return seen if kept is None else trimesh.util.concatenate([kept, seen])

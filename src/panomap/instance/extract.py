"""Car instances from a labelled sequence: their accumulated points, sensor origins and boxes.

The paper detects cars with SECOND, whose weights cannot be had here, so instances come from the
labels instead: car points (raw class 10) with the same instance id, accumulated over keyframes in
world coordinates, each with the sensor position it was seen from (for free-space samples).
A box is fitted to each car: the yaw of the footprint's minimum-area rectangle, the extent along
it, and the ground height from nearby ground points. Sparse cars see one side only, so a side
shorter than the minimum is grown *away from the sensor*, where the unseen part of the car is.
Boxes from a detector can be read instead (:mod:`panomap.instance.detections`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.config import InstanceConfig
from panomap.instance.box import CarBox

CAR_RAW = 10
# road, parking, sidewalk, other-ground, lane-marking, terrain
GROUND_RAW = (40, 44, 48, 49, 60, 72)


@dataclass
class CarObservation:
    instance_id: int
    points: np.ndarray  # (N, 3) world
    origins: np.ndarray  # (N, 3) world sensor position of each point
    box: CarBox | None = None


def accumulate_cars(dataset, keyframe_every: int = 3, max_scans: int | None = None,
                    progress: bool = True) -> tuple[dict[int, CarObservation], np.ndarray]:
    """Car points per instance id over the keyframes, and ground points (0.2 m voxels)."""
    from tqdm import tqdm

    cars: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    ground = []
    n = len(dataset) if max_scans is None else min(len(dataset), max_scans)
    for i in tqdm(range(0, n, keyframe_every), desc="instances", unit="scan", disable=not progress):
        scan = dataset[i]
        if not scan.has_labels or scan.instance is None:
            continue
        world = scan.points_world()
        is_car = (scan.semantic == CAR_RAW) & (scan.instance != 0)  # 0: no instance id
        for iid in np.unique(scan.instance[is_car]):
            sel = is_car & (scan.instance == iid)
            cars.setdefault(int(iid), []).append(
                (world[sel], np.broadcast_to(scan.pose[:3, 3], (int(sel.sum()), 3))))
        on_ground = np.isin(scan.semantic, GROUND_RAW)
        ground.append(np.unique(np.round(world[on_ground] / 0.2), axis=0) * 0.2)
    obs = {iid: CarObservation(iid, np.concatenate([p for p, _ in parts]),
                               np.concatenate([o for _, o in parts]))
           for iid, parts in sorted(cars.items())}
    ground_pts = np.unique(np.concatenate(ground), axis=0) if ground else np.zeros((0, 3))
    return obs, ground_pts


def footprint_yaw(xy: np.ndarray) -> float:
    """Yaw of the long side of the minimum-area rectangle around the points' convex hull."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # collinear or too few points: fall back to PCA
        centred = xy - xy.mean(axis=0)
        w, v = np.linalg.eigh(centred.T @ centred)
        return float(np.arctan2(v[1, -1], v[0, -1]))
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2)
    best, best_area, best_dims = 0.0, np.inf, (0.0, 0.0)
    for a in angles:
        c, s = np.cos(a), np.sin(a)
        local = hull @ np.array([[c, -s], [s, c]])
        dims = local.max(axis=0) - local.min(axis=0)
        if dims[0] * dims[1] < best_area:
            best, best_area, best_dims = float(a), float(dims[0] * dims[1]), tuple(dims)
    return best if best_dims[0] >= best_dims[1] else best + np.pi / 2


def _grow(lo: float, hi: float, minimum: float, sensor: float) -> tuple[float, float]:
    """Grow [lo, hi] to ``minimum`` on the side away from ``sensor`` (a coordinate on the axis)."""
    missing = minimum - (hi - lo)
    if missing <= 0:
        return lo, hi
    mid = (lo + hi) / 2.0
    if abs(sensor - mid) < 0.5 * (hi - lo):  # seen end-on or from above: grow both ways
        return lo - missing / 2.0, hi + missing / 2.0
    return (lo, hi + missing) if sensor < mid else (lo - missing, hi)


def fit_box(points: np.ndarray, origins: np.ndarray, ground_z: float | None,
            limits: InstanceConfig | None = None) -> CarBox:
    """An oriented box around a car's world points (see the module docstring); its smallest
    size is ``limits``' (the instance section; None = the defaults)."""
    limits = limits or InstanceConfig()
    yaw = footprint_yaw(points[:, :2])
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.array([[c, s], [-s, c]])  # rows: forward, left
    local = points[:, :2] @ axes.T
    sensor = origins.mean(axis=0)[:2] @ axes.T
    (x0, x1), (y0, y1) = (_grow(local[:, k].min(), local[:, k].max(), m, sensor[k])
                          for k, m in ((0, limits.min_length_m), (1, limits.min_width_m)))
    z0 = points[:, 2].min() if ground_z is None else min(ground_z, points[:, 2].min())
    z1 = max(points[:, 2].max(), z0 + limits.min_height_m)
    centre_xy = np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0]) @ axes
    return CarBox(np.array([centre_xy[0], centre_xy[1], (z0 + z1) / 2.0]),
                  np.array([x1 - x0, y1 - y0, z1 - z0]), float(yaw))


def ground_height(ground: np.ndarray, xy: np.ndarray, radius_m: float) -> float | None:
    """Median height of ground points within ``radius_m`` of ``xy`` (None when there are none)."""
    if len(ground) == 0:
        return None
    near = ground[np.linalg.norm(ground[:, :2] - xy, axis=1) < radius_m]
    return float(np.median(near[:, 2])) if len(near) else None


def extract_instances(dataset, min_points: int = 100, keyframe_every: int = 3,
                      limits: InstanceConfig | None = None, max_scans: int | None = None,
                      progress: bool = True) -> tuple[list[CarObservation], dict[int, int]]:
    """Cars with at least ``min_points`` points, boxed; and {instance id: points} of skipped.
    ``limits`` is the instance section (smallest box, ground radius; None = the defaults)."""
    limits = limits or InstanceConfig()
    obs, ground = accumulate_cars(dataset, keyframe_every, max_scans, progress)
    kept, skipped = [], {}
    for iid, car in obs.items():
        if len(car.points) < min_points:
            skipped[iid] = len(car.points)
            continue
        gz = ground_height(ground, car.points[:, :2].mean(axis=0), limits.ground_radius_m)
        car.box = fit_box(car.points, car.origins, gz, limits)
        kept.append(car)
    return kept, skipped

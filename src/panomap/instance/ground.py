"""Cars stand on the ground: what that tells the fit about their bottom and their height.

The box's floor is the ground. Nothing of a car is below it, so points a little below the floor,
across the footprint, are free space for the fit (a hinge, as for the sensor rays). Without them
the prior can sink a shape it does not know into the ground and leave its underside, a quarter
of a car's surface and never seen, far off (``benchmarks/prior_generalisation.py eval
--no-ground`` measures it; BENCHMARKS.md "Instances").

A vehicle can be taller than the sensor sees. A box fitted to a car's points ends at its
highest point. The HDL-64E's highest beam points 2 degrees up, so from 1.73 m and 5 m away
nothing above ~1.9 m is hit: a 2.7 m truck's box comes out 2.1 m tall, and its centre, where the
prior's unit cube is centred (shapes are centred on their bounding box in training), sits 0.3 m
too low. The completion then stands a low shape on the ground or floats a tall one, and the
cargo box's unseen top is wrong by decimetres.

The points say when this can happen: the highest of them lie on the sensor's top beam, and on a
vertical wall, so the surface goes on above it. (Where the highest hits curve into a roof, as on
a van, the top was all but seen: trying taller boxes there made vans worse, as
``benchmarks/prior_generalisation.py eval --no-height`` shows.) Such
a box becomes several boxes, each standing on the same floor and taller by one of ``extra_m``,
and the fit keeps the one with the lowest fit loss. (The points cannot choose: the extra height
is where nothing was seen, so it is the prior's term in the loss that decides.) The choice uses
only the observations and the prior.
"""

from __future__ import annotations

import numpy as np

from panomap.instance.box import CarBox
from panomap.scene.stream import estimate_normals

TOP_BEAM_TOLERANCE_DEG = 0.25  # beam spacing near the HDL-64E's top is ~0.4 deg
TOP_BAND_M = 0.1  # the highest hits: this far below the highest one
# A wall within 3 degrees of vertical. Measured medians of |n_z| over the top band: box trucks
# 0.02-0.04; vans, whose sides lean in towards the roof, 0.065-0.20 (`benchmarks/
# prior_generalisation.py censoring` measures them).
WALL_MAX_NZ = 0.05
NORMAL_NEIGHBOURS = 30
NORMAL_RADIUS_M = 0.5  # wide enough that the 30 nearest neighbours decide, as on dense car hits


def _top_band(pts: np.ndarray) -> np.ndarray:
    return pts[:, 2] >= pts[:, 2].max() - TOP_BAND_M


def top_band_abs_nz(pts: np.ndarray) -> float:
    """Median |n_z| of the normals of the highest hits: ~0 on a vertical wall."""
    pts = np.asarray(pts, dtype=np.float64)
    # Only |n_z| matters, so the helper's orientation towards the origin is irrelevant here.
    normals = estimate_normals(pts, NORMAL_NEIGHBOURS, NORMAL_RADIUS_M)
    return float(np.median(np.abs(normals[_top_band(pts), 2])))


def top_is_censored(pts: np.ndarray, origins: np.ndarray, top_elevation_deg: float) -> bool:
    """Whether the car's highest points were hit by the sensor's highest beam, on a vertical
    wall: the car goes on above what was seen."""
    pts = np.asarray(pts, dtype=np.float64)
    if len(pts) < 3:
        return False
    rel = pts - np.asarray(origins, dtype=np.float64)
    elevation = np.degrees(np.arctan2(rel[:, 2], np.linalg.norm(rel[:, :2], axis=1)))
    if elevation[_top_band(pts)].max() < top_elevation_deg - TOP_BEAM_TOLERANCE_DEG:
        return False
    return top_band_abs_nz(pts) < WALL_MAX_NZ


def ground_points(box: CarBox, depth_m: float, margin_m: float = 0.2,
                  spacing_m: float = 0.2) -> np.ndarray:
    """World points ``depth_m`` below the box's floor, on a grid over its footprint grown by
    ``margin_m``: no car is there."""
    half = box.size[:2] / 2.0 + margin_m
    xs, ys = (np.linspace(-h, h, max(2, int(np.ceil(2 * h / spacing_m)) + 1)) for h in half)
    gx, gy = np.meshgrid(xs, ys)
    gz = np.full(gx.size, -box.size[2] / 2.0 - depth_m)
    return box.from_box(np.stack([gx.ravel(), gy.ravel(), gz], axis=1))


def with_height(box: CarBox, height_m: float) -> CarBox:
    """``box`` made ``height_m`` tall, standing on the same floor."""
    floor = float(box.center[2] - box.size[2] / 2.0)
    centre = np.array([box.center[0], box.center[1], floor + height_m / 2.0])
    return CarBox(centre, np.array([box.size[0], box.size[1], height_m]), box.yaw)


def height_candidates(box: CarBox, pts: np.ndarray, origins: np.ndarray | None,
                      top_elevation_deg: float, extra_m: tuple[float, ...]) -> list[CarBox]:
    """The boxes to fit: ``box`` itself, and taller ones if its top may be cut off."""
    if origins is None or not extra_m or not top_is_censored(pts, origins, top_elevation_deg):
        return [box]
    heights = sorted({round(float(box.size[2]) + max(0.0, e), 6) for e in extra_m}
                     | {round(float(box.size[2]), 6)})
    return [with_height(box, h) for h in heights]

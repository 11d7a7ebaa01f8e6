"""Label-free removal of moving objects: a return is on a moving object when the rays of other
scans pass through where it was.

A static surface blocks every later ray towards it; a car that drove on leaves that space
empty, and a later scan's return along the same direction lies beyond it. Each scan becomes a
range image (the nearest return per ``az_deg`` x ``el_deg`` pixel, then the minimum over each
pixel's 3x3 neighbours, so a thin pole or the ground at a grazing angle, hit by a neighbouring
beam, is not taken for free space). A return of scan i is "seen through" by scan j when, in j's
frame, j's range image at its direction holds a range beyond the return's by more than
``margin_m`` plus ``margin_ratio`` of its range; it is moving when ``min_votes`` of the
``window`` scans before and after it see through it. Pixels with no return (the sky) are no
evidence. This is the visibility test of Removert (Kim & Kim, IROS 2020) on raw range images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter


@dataclass(frozen=True)
class FreeSpaceTest:
    az_deg: float = 0.5
    el_deg: float = 0.5
    margin_m: float = 0.5
    margin_ratio: float = 0.05
    window: int = 5
    min_votes: int = 2
    max_range_m: float = 50.0

    def shape(self) -> tuple[int, int]:
        return int(np.ceil(360.0 / self.az_deg)), int(np.ceil(180.0 / self.el_deg))

    def pixels(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Range, azimuth bin and elevation bin of sensor-frame ``pts`` (N, 3)."""
        r = np.linalg.norm(pts, axis=1)
        az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) + 180.0
        el = np.degrees(np.arcsin(np.clip(pts[:, 2] / np.maximum(r, 1e-9), -1, 1))) + 90.0
        w, h = self.shape()
        return (r, np.minimum((az / self.az_deg).astype(np.int64), w - 1),
                np.minimum((el / self.el_deg).astype(np.int64), h - 1))

    def range_image(self, pts: np.ndarray) -> np.ndarray:
        """The nearest return per pixel, eroded over 3x3 (inf: no return there)."""
        r, a, e = self.pixels(pts)
        img = np.full(self.shape(), np.inf)
        np.minimum.at(img, (a, e), r)
        return minimum_filter(img, size=3, mode="wrap")


def moving_masks(points: list[np.ndarray], poses: np.ndarray,
                 test: FreeSpaceTest = FreeSpaceTest()) -> list[np.ndarray]:
    """One (N_i,) bool mask per scan: its returns on moving objects. ``points`` are the scans
    in their sensor frames, ``poses`` (N, 4, 4) world from sensor."""
    poses = np.asarray(poses, np.float64)
    images = [test.range_image(p.astype(np.float64)) for p in points]
    out = []
    for i, pts in enumerate(points):
        world = pts.astype(np.float64) @ poses[i, :3, :3].T + poses[i, :3, 3]
        votes = np.zeros(len(pts), np.int32)
        lo, hi = max(0, i - test.window), min(len(points), i + test.window + 1)
        for j in range(lo, hi):
            if j == i:
                continue
            inv = np.linalg.inv(poses[j])
            local = world @ inv[:3, :3].T + inv[:3, 3]
            r, a, e = test.pixels(local)
            seen = images[j][a, e]
            votes += (np.isfinite(seen) & (r < test.max_range_m)
                      & (seen > r + test.margin_m + test.margin_ratio * r))
        out.append(votes >= test.min_votes)
    return out

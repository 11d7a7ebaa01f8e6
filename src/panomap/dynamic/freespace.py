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
    """The test's settings (``data.free_space_*`` in the config, which holds the defaults)."""

    az_deg: float
    el_deg: float
    margin_m: float
    margin_ratio: float
    window: int
    min_votes: int
    max_range_m: float

    @classmethod
    def from_config(cls, data) -> FreeSpaceTest:
        """From a :class:`panomap.config.DataConfig`."""
        return cls(data.free_space_pixel_deg, data.free_space_pixel_deg,
                   data.free_space_margin_m, data.free_space_margin_ratio,
                   data.free_space_window, data.free_space_votes, data.free_space_max_range_m)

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


def moving_mask(pts: np.ndarray, pose: np.ndarray, others: list[tuple[np.ndarray, np.ndarray]],
                test: FreeSpaceTest) -> np.ndarray:
    """(N,) bool: the returns of ``pts`` (sensor frame, posed by ``pose``) that enough of
    ``others`` (each a world-from-sensor pose and its :meth:`FreeSpaceTest.range_image`) see
    through."""
    world = pts.astype(np.float64) @ pose[:3, :3].T + pose[:3, 3]
    votes = np.zeros(len(pts), np.int32)
    for other_pose, image in others:
        inv = np.linalg.inv(other_pose)
        r, a, e = test.pixels(world @ inv[:3, :3].T + inv[:3, 3])
        seen = image[a, e]
        votes += (np.isfinite(seen) & (r < test.max_range_m)
                  & (seen > r + test.margin_m + test.margin_ratio * r))
    return votes >= test.min_votes


def moving_masks(points: list[np.ndarray], poses: np.ndarray,
                 test: FreeSpaceTest) -> list[np.ndarray]:
    """One (N_i,) bool mask per scan: its returns on moving objects, tested against the
    ``test.window`` scans on each side. ``points`` are the scans in their sensor frames,
    ``poses`` (N, 4, 4) world from sensor."""
    poses = np.asarray(poses, np.float64)
    images = [test.range_image(p.astype(np.float64)) for p in points]
    out = []
    for i, pts in enumerate(points):
        lo, hi = max(0, i - test.window), min(len(points), i + test.window + 1)
        others = [(poses[j], images[j]) for j in range(lo, hi) if j != i]
        out.append(moving_mask(pts, poses[i], others, test))
    return out

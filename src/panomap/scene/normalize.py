"""World metres <-> the unit cube [-1,1]^3 with ONE isotropic scale.

A single scale keeps SDF values metric up to a known factor (``half_extent_m``) and keeps the
eikonal constraint |grad F| = 1 valid; scaling the axes separately would break both.
The bounds G_min/G_max come from the config or from all poses plus the sensor's max range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.errors import ConfigError


@dataclass(frozen=True)
class Normalizer:
    """Maps the box [bounds_min_m, bounds_max_m] into [-1,1]^3 keeping its aspect ratio."""

    bounds_min_m: np.ndarray  # (3,) G_min, world metres
    bounds_max_m: np.ndarray  # (3,) G_max

    @property
    def center_m(self) -> np.ndarray:
        return (self.bounds_min_m + self.bounds_max_m) / 2.0

    @property
    def half_extent_m(self) -> float:
        """Metres per unit of the normalised cube: half the longest side of the box."""
        return float(np.max(self.bounds_max_m - self.bounds_min_m) / 2.0)

    def to_unit(self, xyz_m: np.ndarray) -> np.ndarray:
        return ((np.asarray(xyz_m, dtype=np.float64) - self.center_m) / self.half_extent_m).astype(
            np.float32
        )

    def to_world(self, xyz_unit: np.ndarray) -> np.ndarray:
        return np.asarray(xyz_unit, dtype=np.float64) * self.half_extent_m + self.center_m

    def inside(self, xyz_m: np.ndarray) -> np.ndarray:
        """True for points inside [G_min, G_max]; the rest are dropped (and counted) by callers."""
        xyz_m = np.asarray(xyz_m)
        return np.all((xyz_m >= self.bounds_min_m) & (xyz_m <= self.bounds_max_m), axis=1)

    def unit_box(self, lo_m: np.ndarray, hi_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The local bounds b_l, b_u of eq. (11) for a world box, clipped to [-1,1]."""
        lo = np.clip(self.to_unit(np.asarray(lo_m)[None])[0], -1.0, 1.0)
        hi = np.clip(self.to_unit(np.asarray(hi_m)[None])[0], -1.0, 1.0)
        return lo, hi

    def state_dict(self) -> dict:
        return {"bounds_min_m": self.bounds_min_m.tolist(),
                "bounds_max_m": self.bounds_max_m.tolist()}

    @classmethod
    def from_state_dict(cls, state: dict) -> Normalizer:
        lo, hi = state["bounds_min_m"], state["bounds_max_m"]
        return cls(np.asarray(lo, float), np.asarray(hi, float))


def bounds_from_poses(poses: np.ndarray, max_range_m: float) -> Normalizer:
    """G_min/G_max = the box of all sensor positions grown by the sensor's max range."""
    centres = np.asarray(poses)[:, :3, 3]
    return Normalizer(centres.min(axis=0) - max_range_m, centres.max(axis=0) + max_range_m)


def make_normalizer(
    bounds_min_m: tuple | None, bounds_max_m: tuple | None, poses: np.ndarray, max_range_m: float
) -> Normalizer:
    """The config's bounds when it gives both, else the bounds from the poses."""
    if (bounds_min_m is None) != (bounds_max_m is None):
        raise ConfigError("scene.bounds_min_m and scene.bounds_max_m must be given together.")
    if bounds_min_m is None:
        return bounds_from_poses(poses, max_range_m)
    lo, hi = np.asarray(bounds_min_m, float), np.asarray(bounds_max_m, float)
    if np.any(hi <= lo):
        raise ConfigError("scene.bounds_max_m must exceed scene.bounds_min_m on every axis.")
    return Normalizer(lo, hi)

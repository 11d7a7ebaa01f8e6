"""Oriented car boxes and the transforms between the world, the box frame and the unit cube.

A box has a centre (the middle of the car, half-way up), a size (length along its forward axis,
width, height) and a yaw about +z. The box frame is the car's canonical frame centred on the box:
``P_B = T_LB^-1 P_L`` with ``T_LB = [R_z(yaw) | centre]``. The unit-cube frame of the prior scales
the box frame isotropically so the box length spans ``UNIT_EXTENT`` (as in training).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.instance.sdf_samples import UNIT_EXTENT


@dataclass(frozen=True)
class CarBox:
    center: np.ndarray  # (3,) world metres, the box centre
    size: np.ndarray  # (3,) length, width, height in metres
    yaw: float  # radians about +z; forward = (cos yaw, sin yaw, 0)

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def world_from_box(self) -> np.ndarray:
        """T_LB as a 4x4 matrix."""
        T = np.eye(4)
        T[:3, :3] = self.rotation()
        T[:3, 3] = self.center
        return T

    def to_box(self, pts: np.ndarray) -> np.ndarray:
        """World points into the box frame (P_B = T_LB^-1 P_L)."""
        return (np.asarray(pts, dtype=np.float64) - self.center) @ self.rotation()

    def from_box(self, pts: np.ndarray) -> np.ndarray:
        return np.asarray(pts, dtype=np.float64) @ self.rotation().T + self.center

    @property
    def unit_scale(self) -> float:
        """Box-frame metres -> unit-cube units."""
        return UNIT_EXTENT / float(self.size[0])

    def to_unit(self, pts: np.ndarray) -> np.ndarray:
        return self.to_box(pts) * self.unit_scale

    def from_unit(self, pts: np.ndarray) -> np.ndarray:
        return self.from_box(np.asarray(pts, dtype=np.float64) / self.unit_scale)

    def contains(self, pts: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Which world points lie inside the box grown by ``margin_m`` on every side."""
        local = np.abs(self.to_box(pts))
        return np.all(local <= self.size / 2.0 + margin_m, axis=1)

    def flipped(self) -> CarBox:
        """The same box facing the other way (the 180-degree front/back ambiguity)."""
        yaw = float(np.arctan2(np.sin(self.yaw + np.pi), np.cos(self.yaw + np.pi)))
        return CarBox(self.center.copy(), self.size.copy(), yaw)

    def to_json(self) -> dict:
        return {"center_m": [float(v) for v in self.center],
                "size_m": [float(v) for v in self.size], "yaw_rad": float(self.yaw)}

"""The street grid and the height of the ground.

Roads run along x and along y. Seen across a road, the ground is split into zones by the distance
from its centreline: carriageway (one lane each way), parking strip, raised sidewalk, then the
block. The ground has a slope, a gentle swell and a road camber, because a flat plane is an
unrealistically easy case for scan registration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LANE_W = 3.25  # one lane; the carriageway is two lanes wide
PARK_W = 2.3
WALK_W = 3.0
PARK_OUTER = LANE_W + PARK_W
WALK_OUTER = PARK_OUTER + WALK_W
CURB_M = 0.15
CAMBER = 0.02  # 2 % cross slope, falling from the crown to the gutter
MARK_HALF_W = 0.075  # lane markings are 15 cm wide
EDGE_LINE = (LANE_W - 0.30, LANE_W - 0.15)
DASH_M, DASH_PERIOD_M = 3.0, 9.0

ROAD, PARK, WALK, BLOCK = 0, 1, 2, 3


def _road_positions(half: float, pitch: float, phase: float, jitter: float,
                    rng: np.random.Generator) -> np.ndarray:
    """Centrelines ``(k + phase) * pitch``, jittered; none near the boundary, so that every road
    runs between blocks on both sides."""
    k = int(np.ceil(half / pitch)) + 1
    base = (np.arange(-k, k + 1) + phase) * pitch
    base = base[np.abs(base) < half - WALK_OUTER - jitter]
    return np.sort(base + rng.uniform(-jitter, jitter, size=base.shape))


@dataclass
class RoadNetwork:
    half: float
    x_roads: np.ndarray  # x of the roads that run along y
    y_roads: np.ndarray  # y of the roads that run along x
    grad: np.ndarray  # (2,) overall slope
    swell: np.ndarray  # (4,) amplitude, wavelength, phase x, phase y
    noise: np.ndarray  # (3, 4) terrain ripples: amplitude, kx, ky, phase

    @staticmethod
    def generate(half: float, pitch: float, phase: float, jitter: float,
                 rng: np.random.Generator) -> RoadNetwork:
        xr = _road_positions(half, pitch, phase, jitter, rng)
        yr = _road_positions(half, pitch, phase, jitter, rng)
        grad = rng.uniform(-0.012, 0.012, size=2)
        swell = np.array([rng.uniform(0.2, 0.5), rng.uniform(120, 220), *rng.uniform(0, 6.28, 2)])
        angles = rng.uniform(0, np.pi, 3)
        k = 2 * np.pi / rng.uniform(3.0, 9.0, 3)
        noise = np.stack([np.full(3, 0.03), k * np.cos(angles), k * np.sin(angles),
                          rng.uniform(0, 6.28, 3)], axis=1)
        return RoadNetwork(half, xr, yr, grad, swell, noise)

    # ---- zones -------------------------------------------------------------------------
    @staticmethod
    def _offset(u: np.ndarray, roads: np.ndarray) -> np.ndarray:
        """Signed offset of ``u`` from the nearest centreline in ``roads``."""
        u = np.asarray(u, float)
        i = np.abs(u[..., None] - roads).argmin(axis=-1)
        return u - roads[i]

    def offset_x(self, x: np.ndarray) -> np.ndarray:
        return self._offset(x, self.x_roads)

    def offset_y(self, y: np.ndarray) -> np.ndarray:
        return self._offset(y, self.y_roads)

    @staticmethod
    def zone_of(offset: np.ndarray) -> np.ndarray:
        d = np.abs(offset)
        return np.select([d < LANE_W, d < PARK_OUTER, d < WALK_OUTER], [ROAD, PARK, WALK], BLOCK)

    @staticmethod
    def combined_zone(zx: np.ndarray, zy: np.ndarray) -> np.ndarray:
        """The zone from those across the x and the y roads: a parking strip exists only
        alongside a block, not in a crossing."""
        z = np.minimum(zx, zy)
        return np.where((z == PARK) & (np.maximum(zx, zy) != BLOCK), ROAD, z)

    def zone(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.combined_zone(self.zone_of(self.offset_x(x)), self.zone_of(self.offset_y(y)))

    # ---- heights -----------------------------------------------------------------------
    def road_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height of the carriageway surface (and of parking strips) at (x, y)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        amp, wave, px, py = self.swell
        k = 2 * np.pi / wave
        base = self.grad[0] * x + self.grad[1] * y + amp * np.sin(k * x + px) * np.sin(k * y + py)
        dx = np.minimum(np.abs(self.offset_x(x)), LANE_W)
        dy = np.minimum(np.abs(self.offset_y(y)), LANE_W)
        return base - CAMBER * (dx + dy)

    def terrain_ripple(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x, y = np.asarray(x, float), np.asarray(y, float)
        out = np.zeros(np.broadcast(x, y).shape)
        for amp, kx, ky, ph in self.noise:
            out = out + amp * np.sin(kx * x + ky * y + ph)
        return out

    def surface_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Height of the visible ground: raised by the curb on sidewalks and blocks."""
        zone = self.zone(x, y)
        raised = np.where(zone >= WALK, CURB_M, 0.0)
        ripple = np.where(zone == BLOCK, self.terrain_ripple(x, y), 0.0)
        return self.road_height(x, y) + raised + ripple

    def nodes(self) -> np.ndarray:
        """Crossings as a (len(x_roads), len(y_roads), 2) grid of xy."""
        gx, gy = np.meshgrid(self.x_roads, self.y_roads, indexing="ij")
        return np.stack([gx, gy], axis=-1)

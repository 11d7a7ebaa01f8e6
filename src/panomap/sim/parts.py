"""The city's data classes, shared by the layout (which fills them) and the furniture builders
(which read them): a block side facing a road, a parked car, and the layout itself.

They live apart from both so that ``layout`` and ``furniture`` need not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from panomap.sim.geometry import LabelledMesh
from panomap.sim.roads import WALK_OUTER, RoadNetwork


@dataclass
class Side:
    """A block side facing a road: points are p0 + s*t + (d - WALK_OUTER)*n, d from the road."""

    p0: np.ndarray
    t: np.ndarray  # along the side
    n: np.ndarray  # into the block
    length: float
    depth: float  # how far the block reaches inwards

    def at(self, s: float, d: float) -> np.ndarray:
        return self.p0 + s * self.t + (d - WALK_OUTER) * self.n


@dataclass
class ParkedCar:
    instance_id: int
    car_seed: int
    car_type: str
    center_m: tuple[float, float, float]  # box centre
    size_m: tuple[float, float, float]
    yaw_rad: float
    mesh: LabelledMesh


@dataclass
class Layout:
    net: RoadNetwork
    tile_m: float
    parts: dict[tuple[int, int], list[LabelledMesh]] = field(default_factory=dict)
    parked: list[ParkedCar] = field(default_factory=list)
    walks: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def tile_of(self, xy: np.ndarray) -> tuple[int, int]:
        k = np.floor((np.asarray(xy, float)[:2] + self.net.half) / self.tile_m).astype(int)
        return int(k[0]), int(k[1])

    def add(self, anchor: np.ndarray, mesh: LabelledMesh) -> None:
        self.parts.setdefault(self.tile_of(anchor), []).append(mesh)

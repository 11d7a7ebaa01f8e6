"""The static city, cut into square tiles so that a scan casts only against nearby geometry.

A tile's mesh is its ground plus every object anchored in it. Tiles are built on demand and kept
in a small cache; the raycasting scene is rebuilt only when the set of tiles around the sensor
changes, so a 1 km city is never one scene and memory stays bounded.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator

import numpy as np

from panomap.sim.geometry import LabelledMesh
from panomap.sim.ground import ground_mesh
from panomap.sim.lidar import MeshScene
from panomap.sim.parts import Layout


class City:
    def __init__(self, layout: Layout, ground_cell_m: float, cache_tiles: int = 48) -> None:
        self.layout = layout
        self.net = layout.net
        self.cell = ground_cell_m
        self.tile = layout.tile_m
        self.num_tiles = int(np.ceil(2 * self.net.half / self.tile - 1e-9))
        self._cache: OrderedDict[tuple[int, int], LabelledMesh] = OrderedDict()
        self._cache_size = cache_tiles
        self._scene_keys: tuple[tuple[int, int], ...] | None = None
        self._scene: MeshScene | None = None
        self.scene_builds = 0

    def tile_bounds(self, key: tuple[int, int]) -> tuple[float, float, float, float]:
        h = self.net.half
        x0, y0 = -h + key[0] * self.tile, -h + key[1] * self.tile
        return x0, min(x0 + self.tile, h), y0, min(y0 + self.tile, h)

    def tile_keys(self) -> list[tuple[int, int]]:
        return [(i, j) for i in range(self.num_tiles) for j in range(self.num_tiles)]

    def tile_mesh(self, key: tuple[int, int]) -> LabelledMesh:
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        x0, x1, y0, y1 = self.tile_bounds(key)
        mesh = LabelledMesh.concat([ground_mesh(self.net, x0, x1, y0, y1, self.cell),
                                    *self.layout.parts.get(key, [])])
        self._cache[key] = mesh
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return mesh

    def keys_near(self, xy: np.ndarray, radius: float) -> tuple[tuple[int, int], ...]:
        """Tiles whose rectangle comes within ``radius`` of ``xy``."""
        out = []
        for key in self.tile_keys():
            x0, x1, y0, y1 = self.tile_bounds(key)
            dx = max(x0 - xy[0], 0.0, xy[0] - x1)
            dy = max(y0 - xy[1], 0.0, xy[1] - y1)
            if dx * dx + dy * dy <= radius * radius:
                out.append(key)
        return tuple(out)

    def scene_at(self, xy: np.ndarray, radius: float) -> MeshScene:
        """The raycasting scene around ``xy``: the tiles within ``radius`` of anywhere in the
        sensor's own tile, so that it is rebuilt only when the sensor enters another tile."""
        h = self.net.half
        k = np.clip(np.floor((np.asarray(xy[:2]) + h) / self.tile), 0, self.num_tiles - 1)
        centre = -h + (k + 0.5) * self.tile
        keys = self.keys_near(centre, radius + self.tile / np.sqrt(2.0))
        if keys != self._scene_keys:
            self._scene = MeshScene([self.tile_mesh(k) for k in keys])
            self._scene_keys = keys
            self.scene_builds += 1
        return self._scene

    def iter_tiles(self) -> Iterator[tuple[tuple[int, int], LabelledMesh]]:
        for key in self.tile_keys():
            yield key, self.tile_mesh(key)

"""``MapQuery``: what every trained map answers, one model (``SceneMap``) or many
(``panomap.tiles.TiledSceneMap``). The stages above (meshing, evaluation, the viewer) ask a map
only this, so they need not know whether it is tiled; ``panomap.tiles.load_map`` picks."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class MapQuery(Protocol):
    """Queries in world metres: (N, 3) points in, one value (or row) per point out."""

    def sdf(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N,) signed distances in metres."""

    def semantics(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N,) uint8 train ids."""

    def semantic_probs(self, xyz_m: np.ndarray) -> np.ndarray:
        """(N, classes) probabilities."""

    def map_points(self) -> tuple[np.ndarray, np.ndarray]:
        """The map's kept points (M, 3) and their train ids (M,): the mesher's mask."""

    @property
    def bounds_min_m(self) -> np.ndarray:
        """The lower corner of the mapped box."""

    @property
    def bounds_max_m(self) -> np.ndarray:
        """The upper corner of the mapped box."""

    @property
    def model_bytes(self) -> int:
        """The bytes of the map's weights as saved."""

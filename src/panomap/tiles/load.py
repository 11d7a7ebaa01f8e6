"""``load_map``: a run's trained map, tiled or not. It sits above both kinds of map, so that
``panomap.scene`` loads one model and never reaches up into the tiles."""

from __future__ import annotations

from pathlib import Path

import torch

from panomap.scene.query import MapQuery
from panomap.scene.scene_map import SceneMap
from panomap.tiles.index import is_tiled_run


def load_map(run_dir: str | Path, device: torch.device | str | None = None) -> MapQuery:
    """``RUN/scene_model.safetensors`` as a :class:`SceneMap`, or, for a tiled run
    (``RUN/tiles.json``), a :class:`~panomap.tiles.tiled_map.TiledSceneMap` that answers the
    same queries with the tiles blended into one field. The device defaults to the CPU."""
    if is_tiled_run(run_dir):
        from panomap.tiles.tiled_map import TiledSceneMap

        return TiledSceneMap.load(run_dir, device)
    return SceneMap.load(run_dir, device)

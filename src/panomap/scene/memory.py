"""What a map costs, in two honest figures.

- **query map**: everything needed to query and mesh the map: the network weights as saved
  (grid features in ``model.save_dtype``) plus the map points the mesher's mask and the
  nearest-label colouring read.
- **mapping state**: the query map plus what continuing to map needs: the replay memory and the
  optimiser's moments.

Both count array bytes; the files add a few kB of headers, which ``test_scene_memory`` bounds.
"""

from __future__ import annotations

from panomap.scene.model import model_bytes


def map_memory(scene, stats: dict | None = None) -> dict:
    """The two figures for a :class:`panomap.scene.SceneMap` (``stats``: the training summary
    saved with it, which holds the replay memory's and optimiser's sizes)."""
    stats = stats or {}
    xyz, ids = scene.map_points()
    weights = model_bytes(scene.model)
    points = int(xyz.nbytes + ids.nbytes)
    query = weights + points
    replay = int(stats.get("replay_bytes", 0))
    optim = int(stats.get("optimizer_bytes", 0))
    return {
        "map_bytes": query,
        "what": "query map: weights as saved + the map points the mesher reads",
        "query_map_bytes": query,
        "model_bytes": weights,
        "map_points": int(len(xyz)),
        "map_points_bytes": points,
        "replay_bytes": replay,
        "optimizer_bytes": optim,
        "mapping_state_bytes": query + replay + optim,
    }

"""Tiled maps: a drive split into xy tiles, one scene model per tile, queried as one field.

- :mod:`panomap.tiles.grid`: the world-anchored tile grid and its blend weights.
- :mod:`panomap.tiles.survey`: which keyframes see which tile.
- :mod:`panomap.tiles.index`: ``RUN/tiles.json``, the map's table of contents.
- :mod:`panomap.tiles.train`: one tile trained by the ordinary Trainer.
- :mod:`panomap.tiles.runner`: the whole job, one tile at a time or on Ray
  (:mod:`panomap.tiles.ray_runner`, the ``panomap[ray]`` extra).
- :mod:`panomap.tiles.tiled_map`: :class:`TiledSceneMap`, a tiled run's map.
- :mod:`panomap.tiles.load`: ``load_map``, a run's map whether tiled or not.
"""

"""A scene map to a semantic mesh: grid from the map, marching cubes, class colours, PLY."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from panomap.config import MeshConfig
from panomap.device import compute_threads
from panomap.errors import DataError
from panomap.mesh.budget import check_grid_budget
from panomap.mesh.colour import (
    GEOMETRY_COLOURINGS,
    geometry_colors,
    label_colors,
    map_is_labelled,
    vertex_labels,
)
from panomap.mesh.confidence import keep_confident, mark_colours, vertex_confidence
from panomap.mesh.extract import MeshResult, extract_mesh
from panomap.mesh.grid import Grid, scene_grid
from panomap.mesh.mask import MapMask
from panomap.mesh.ply import write_semantic_ply


@dataclass
class SceneMesh:
    mesh: MeshResult
    labels: np.ndarray
    grid: Grid
    seconds: float  # extraction + colouring
    path: Path | None = None
    file_bytes: int = 0
    color_by: str = "nearest"  # what coloured it: a labelled rule, or height / normal
    confidence: np.ndarray | None = None  # (V,) per vertex, see panomap.mesh.confidence
    low_confidence_faces: int = 0  # below cfg.min_confidence: dropped or marked


def grid_for_scene(scene, cfg: MeshConfig) -> Grid:
    """The paper's grid over the map: G_min/G_max and Z_min/Z_max come from the map points.

    The paper defines both from "the map"; the scene box the network was trained in is larger
    (poses plus the sensor range), and the field there is unconstrained, so it is only a clip.
    """
    xyz, _ = scene.map_points()
    if len(xyz) == 0:
        raise DataError("the scene map holds no map points, so G_min/G_max are unknown.")
    pad = cfg.z_pad_cells * cfg.resolution_m
    lo = np.maximum(xyz.min(axis=0) - pad, scene.bounds_min_m)
    hi = np.minimum(xyz.max(axis=0) + pad, scene.bounds_max_m)
    grid = scene_grid(lo, hi, float(xyz[:, 2].min()), float(xyz[:, 2].max()),
                      cfg.resolution_m, pad_nodes=cfg.z_pad_cells)
    check_grid_budget(grid, cfg)  # before a tile is planned or the field queried
    return grid


def map_mask(scene, cfg: MeshConfig) -> MapMask | None:
    """The near-the-map cell mask of ``cfg.mask_distance_m`` (None = mesh everywhere)."""
    if cfg.mask_distance_m is None:
        return None
    return MapMask(scene.map_points()[0], cfg.mask_distance_m)


def mesh_scene(scene, cfg: MeshConfig, out_path: Path | None = None,
               progress: bool = True) -> SceneMesh:
    """Extract, colour (``cfg.color_by``) and optionally write the mesh of a SceneMap."""
    t0 = time.perf_counter()
    grid = grid_for_scene(scene, cfg)
    result = extract_mesh(scene.sdf, grid, coarse_to_fine=cfg.coarse_to_fine,
                          coarse_factor=cfg.coarse_factor, safety=cfg.refine_safety,
                          chunk=cfg.query_chunk_points, tile_cells=cfg.tile_cells,
                          progress=progress, mask=map_mask(scene, cfg))
    conf = vertex_confidence(result.vertices, scene.map_points()[0], cfg.confidence_radius_m,
                             cfg.confidence_full_points)
    # Dropped faces go before colouring: the height colours span the kept mesh's z range, and
    # no class query is spent on vertices that are not written.
    result, conf, n_low = _drop_unconfident(result, conf, cfg)
    color_by = cfg.color_by
    if color_by not in GEOMETRY_COLOURINGS and not map_is_labelled(scene):
        color_by = "height"  # unlabelled scans made this map: there is no class to colour by
    if color_by in GEOMETRY_COLOURINGS:
        labels = np.zeros(len(result.vertices), np.uint8)
        colors = geometry_colors(result.vertices, result.faces, color_by)
    else:
        labels = (vertex_labels(result.vertices, color_by, scene, cfg.query_chunk_points)
                  if len(result.vertices) else np.zeros(0, np.uint8))
        colors = label_colors(labels)
    if cfg.low_confidence == "mark" and cfg.min_confidence > 0:
        colors = mark_colours(colors, conf, cfg.min_confidence)
    sm = SceneMesh(result, labels, grid, time.perf_counter() - t0, color_by=color_by,
                   confidence=conf, low_confidence_faces=n_low)
    if out_path is not None:
        sm.path = Path(out_path)
        sm.file_bytes = write_semantic_ply(sm.path, result.vertices, result.faces, colors,
                                           labels, confidence=conf)
    return sm


def _drop_unconfident(result: MeshResult, conf: np.ndarray, cfg: MeshConfig):
    """The mesh and confidences without the faces below ``cfg.min_confidence`` when
    ``cfg.low_confidence`` is "drop" (all of them when it is "mark"), and how many faces were
    below it."""
    if cfg.min_confidence <= 0 or len(result.faces) == 0:
        return result, conf, 0
    v, f, used = keep_confident(result.vertices, result.faces, conf, cfg.min_confidence)
    n_low = int(len(result.faces) - len(f))
    if cfg.low_confidence == "mark":
        return result, conf, n_low
    return replace(result, vertices=v, faces=f), conf[used], n_low


def summary_table(sm: SceneMesh):
    """A rich table of what meshing made: sizes, the grid, queries, time."""
    from rich.table import Table

    g = sm.grid
    table = Table(title=f"mesh {sm.path}")
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in (
        ("vertices", f"{len(sm.mesh.vertices):,}"),
        ("triangles", f"{len(sm.mesh.faces):,}"),
        ("grid nodes (N_x+1, N_y+1, N_z+1)", f"{g.shape}"),
        ("N_x, N_z, Z_start (eqs. 16-17)", f"{g.n_x}, {g.n_z}, {g.z_start}"),
        ("SDF queries", f"{sm.mesh.num_queries:,} ({sm.mesh.num_queries / g.num_nodes:.1%})"),
        ("CPU threads", f"{compute_threads()}"),
        ("coloured by", sm.color_by),
        ("faces below the confidence threshold", f"{sm.low_confidence_faces:,}"),
        ("time (s)", f"{sm.seconds:.1f}"),
        ("file size (MB)", f"{sm.file_bytes / 1e6:.2f}"),
    ):
        table.add_row(k, v)
    return table

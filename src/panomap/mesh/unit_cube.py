"""The zero level of a function on the unit cube [-0.5, 0.5]^3 as a mesh (a car prior's code, a
SIREN fit): the scene mesher's coarse-to-fine marching cubes on a unit-cube grid."""

from __future__ import annotations

import numpy as np
import torch

from panomap.mesh.extract import extract_mesh
from panomap.mesh.grid import Grid


def mesh_unit_cube(sdf_fn, resolution: int = 64):
    """Marching cubes of sdf_fn(points) = 0 on ``resolution``^3 nodes over the unit cube; None
    when there is no crossing. ``sdf_fn`` maps a (N, 3) float32 tensor to (N,) values.

    This is the scene mesher's coarse-to-fine extraction on a unit-cube grid. Its pruning assumes
    a metric SDF, which training with the clamped loss (delta 0.1) only gives near the surface, so
    the coarse step is 4 nodes: its thresholds (0.17 at cell corners, 0.08 at cell centres, at
    64^3) then stay close to that band.
    """
    import trimesh

    step = 1.0 / (resolution - 1)
    grid = Grid(np.full(3, -0.5), step, (resolution,) * 3, resolution - 1, resolution - 1, 0)

    def field(xyz: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return sdf_fn(torch.from_numpy(xyz.astype(np.float32))).numpy()

    # Faces come out wound so their normals point outwards for an SDF that is negative inside
    # (skimage's 'descent'); the tests check the volume sign.
    res = extract_mesh(field, grid, coarse_factor=4, chunk=65536, progress=False)
    if len(res.faces) == 0:
        return None
    return trimesh.Trimesh(res.vertices, res.faces, process=True)

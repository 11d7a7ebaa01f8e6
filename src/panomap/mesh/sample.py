"""Reading a mesh for sampling, and points sampled uniformly by area on its surface (trimesh)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError


def load_mesh(mesh_or_path):
    """A trimesh.Trimesh from a Trimesh or a mesh file path."""
    import trimesh

    if isinstance(mesh_or_path, trimesh.Trimesh):
        return mesh_or_path
    path = Path(mesh_or_path)
    if not path.is_file():
        raise DataError(f"{path}: mesh file does not exist.")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except (ValueError, RuntimeError, OSError) as err:  # not a mesh trimesh can read
        raise DataError(f"{path}: cannot be read as a mesh ({err}).") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(f"{path}: holds no triangles to sample.")
    return mesh


def sample_mesh_points(mesh_or_path, n: int, seed: int = 0,
                       return_faces: bool = False):
    """``n`` points sampled uniformly by area on a mesh (with their face indices if asked)."""
    import trimesh

    mesh = load_mesh(mesh_or_path)
    if len(mesh.faces) == 0 or mesh.area <= 0:
        name = "the mesh" if mesh is mesh_or_path else str(mesh_or_path)
        raise DataError(f"{name}: has no area to sample points on.")
    pts, faces = trimesh.sample.sample_surface(mesh, int(n), seed=seed)
    pts = np.asarray(pts, dtype=np.float64)
    return (pts, np.asarray(faces)) if return_faces else pts

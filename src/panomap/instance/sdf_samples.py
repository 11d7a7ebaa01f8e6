"""SDF samples for the category prior, following DeepSDF's recipe, cached to disk.

Shapes are normalised into the unit cube [-0.5, 0.5]^3 of the canonical frame (forward +x, up +z):
centred on their bounding box and scaled isotropically so the longest side spans ``UNIT_EXTENT``,
which leaves a margin for the samples and the marching-cubes grid inside the cube.
Most samples are surface points perturbed with two variances; the rest are uniform in the cube.

Distances come from Open3D's ray-casting scene (exact point-to-triangle distance); the sign comes
from libigl's fast generalized winding number, which stays correct for meshes with holes or
self-intersections, where ray parity and inside/outside flood fills break (real ShapeNet cars).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write

UNIT_EXTENT = 0.9
# DeepSDF perturbs surface points with variances 0.0025 and 0.00025 in a unit sphere (radius 1);
# our cube has half the radius, so the standard deviations are halved.
NEAR_SIGMAS = (0.025, 0.0079)
UNIFORM_FRACTION = 0.1


def normalise_mesh(mesh) -> tuple[object, np.ndarray, float]:
    """A copy of ``mesh`` in the unit cube, with the centre and scale that took it there.

    ``normalised = (vertices - centre) * scale``.
    """
    lo, hi = mesh.bounds
    centre = (lo + hi) / 2.0
    scale = UNIT_EXTENT / float(np.max(hi - lo))
    out = mesh.copy()
    out.apply_translation(-centre)
    out.apply_scale(scale)
    return out, centre, scale


def signed_distance(mesh, points: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of ``points`` to ``mesh``, robust to holes."""
    import igl
    import open3d as o3d

    pts = np.ascontiguousarray(points, dtype=np.float64)
    verts = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(verts.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32))
    )
    dist = scene.compute_distance(o3d.core.Tensor(pts.astype(np.float32))).numpy()
    winding = igl.fast_winding_number(verts, faces, pts)
    return np.where(winding > 0.5, -dist, dist).astype(np.float32)


def sample_points(mesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """DeepSDF-style query points for a normalised mesh: near-surface (two sigmas) + uniform."""
    from panomap.mesh.sample import sample_mesh_points

    n_uniform = int(round(count * UNIFORM_FRACTION))
    n_near = count - n_uniform
    surface = sample_mesh_points(mesh, n_near, seed=int(rng.integers(2**31)))
    sigmas = np.where(np.arange(n_near) % 2 == 0, NEAR_SIGMAS[0], NEAR_SIGMAS[1])
    near = surface + rng.normal(size=(n_near, 3)) * sigmas[:, None]
    uniform = rng.uniform(-0.5, 0.5, size=(n_uniform, 3))
    return np.clip(np.concatenate([near, uniform]), -0.5, 0.5)


def sdf_samples(mesh, count: int, seed: int = 0) -> np.ndarray:
    """(count, 4) float32 rows ``x, y, z, sdf`` for an already normalised mesh."""
    rng = np.random.default_rng(seed)
    pts = sample_points(mesh, count, rng)
    sdf = signed_distance(mesh, pts)
    return np.concatenate([pts.astype(np.float32), sdf[:, None]], axis=1)


def _save_atomic(path: Path, samples: np.ndarray) -> None:
    atomic_write(path, lambda tmp: np.save(tmp, samples), suffix=".npy")


def _cached(path: Path, count: int) -> bool:
    """Whether ``path`` already holds ``count`` samples; an unreadable file is made again."""
    try:
        if not path.is_file():
            return False
        return np.load(path, mmap_mode="r", allow_pickle=False).shape == (count, 4)
    except (ValueError, OSError):
        return False


def build_cache(shapes: Iterable[tuple[str, object]], cache_dir: Path, count: int,
                progress: bool = True) -> list[Path]:
    """Write ``<name>.npy`` SDF samples for each (name, mesh) under ``cache_dir``.

    Existing files with the right number of samples are kept, so an interrupted build resumes;
    unreadable ones are written again.
    """
    from tqdm import tqdm

    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, (name, mesh) in enumerate(tqdm(shapes, desc="SDF samples", unit="shape",
                                          disable=not progress)):
        path = cache_dir / f"{name}.npy"
        if not _cached(path, count):
            normalised, _, _ = normalise_mesh(mesh)
            _save_atomic(path, sdf_samples(normalised, count, seed=i))
        paths.append(path)
    return paths


def load_cache(paths: list[Path]) -> np.ndarray:
    """All cached samples stacked into one (num_shapes, count, 4) float32 array."""
    # The cached files are float32 already: no second full-size copy.
    arrays = [np.load(p, allow_pickle=False) for p in paths]
    return np.stack(arrays).astype(np.float32, copy=False)

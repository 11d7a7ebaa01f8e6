"""Training shapes for the category prior: procedural cars, or a ShapeNetCore car folder.

Every shape is returned in the canonical car frame (forward +x, left +y, up +z, metres or
ShapeNet units); :mod:`panomap.instance.sdf_samples` normalises it to the unit cube.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from panomap.errors import DataError

SHAPENET_CAR_SYNSET = "02958343"
# ShapeNetCore's model_normalized.obj is y-up with the car's front towards -z; this rotation maps
# it onto ours (x = -z, y = -x, z = y), a proper rotation (det +1).
SHAPENET_TO_CANONICAL = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def synthetic_shapes(count: int, first_seed: int = 0) -> Iterator[tuple[str, object]]:
    """``count`` procedural cars under training seeds ``first_seed..``, as (name, mesh)."""
    from panomap.sim.cars import HELDOUT_SEED_BASE, make_car

    if first_seed + count > HELDOUT_SEED_BASE:
        raise DataError(
            f"training seeds must stay below HELDOUT_SEED_BASE={HELDOUT_SEED_BASE} "
            "so that the city's cars remain unseen."
        )
    for seed in range(first_seed, first_seed + count):
        car = make_car(seed)
        yield f"synthetic_{seed:06d}", car.mesh


def shapenet_model_paths(root: Path) -> list[Path]:
    """The ``<id>/models/model_normalized.obj`` files of a ShapeNetCore car folder."""
    root = Path(root)
    base = root / SHAPENET_CAR_SYNSET if (root / SHAPENET_CAR_SYNSET).is_dir() else root
    if not base.is_dir():
        raise DataError(f"{root}: is not a folder.")
    paths = sorted(base.glob("*/models/model_normalized.obj"))
    if not paths:
        raise DataError(
            f"{root}: holds no '<id>/models/model_normalized.obj' files (a ShapeNetCore "
            f"{SHAPENET_CAR_SYNSET} folder was expected)."
        )
    return paths


def load_shapenet_mesh(path: Path):
    """One ShapeNet model as a single trimesh in the canonical car frame (may not be watertight)."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    except Exception as err:  # trimesh raises many types for broken OBJ files
        raise DataError(
            f"{path}: could not be read as a mesh ({err.__class__.__name__})."
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(f"{path}: holds no triangles.")
    mesh = trimesh.Trimesh(mesh.vertices @ SHAPENET_TO_CANONICAL.T, mesh.faces, process=False)
    return mesh


def shapenet_shapes(root: Path, limit: int | None = None) -> Iterator[tuple[str, object]]:
    """ShapeNet cars from ``root`` as (model id, canonical mesh)."""
    for path in shapenet_model_paths(root)[:limit]:
        yield path.parent.parent.name, load_shapenet_mesh(path)


def training_shapes(cars: str, count: int) -> Iterator[tuple[str, object]]:
    """``synthetic`` procedural cars, or the ShapeNet folder at path ``cars``."""
    if cars == "synthetic":
        return synthetic_shapes(count)
    return shapenet_shapes(Path(cars), limit=count)

"""The exact ground truth written next to the sequence, in ``ground_truth/``:

- ``mesh.ply``: the static scene (parked cars included), per-face ``semantic_raw`` (the raw
  SemanticKITTI id) and ``instance``;
- ``points.ply``: noise-free static hits of the whole sequence, one per 5 cm voxel, with
  ``semantic_raw`` and ``instance``;
- ``instances.json`` and ``cars/<id>.ply``: every parked car's box, type, seed and placed mesh.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from panomap.io.atomic import atomic_write_text, open_new
from panomap.mesh.ply import FACE_INDICES, SEMANTIC_RAW, assemble_ply
from panomap.sim.geometry import LabelledMesh
from panomap.sim.parts import ParkedCar

_VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
_FACE = np.dtype([*FACE_INDICES, (SEMANTIC_RAW, "<u2"), ("instance", "<u2")])


def write_mesh_ply(path: Path, meshes: LabelledMesh | Iterable[LabelledMesh]) -> Path:
    """A binary PLY with float vertices and faces carrying ``semantic_raw`` and ``instance``.

    ``meshes`` may be an iterator (the city's tiles): vertices and faces are streamed to two body
    files, so only one tile is in memory. plyfile writes list properties one row at a time
    (minutes for a city), so plyfile makes the header and numpy writes the body in the same
    packed layout; plyfile reads the result back.
    """
    if isinstance(meshes, LabelledMesh):
        meshes = [meshes]
    path.parent.mkdir(parents=True, exist_ok=True)
    vbody, fbody = path.with_name(path.name + ".v"), path.with_name(path.name + ".f")
    nv = nf = 0
    with open_new(vbody) as fv, open_new(fbody) as ff:
        for mesh in meshes:
            v = np.empty(len(mesh.vertices), _VERTEX)
            for k, name in enumerate("xyz"):
                v[name] = mesh.vertices[:, k]
            f = np.empty(mesh.num_faces, _FACE)
            f["n"], f["v"] = 3, mesh.faces + nv
            f[SEMANTIC_RAW], f["instance"] = mesh.semantic, mesh.instance
            fv.write(v.tobytes())
            ff.write(f.tobytes())
            nv, nf = nv + len(v), nf + len(f)
    return assemble_ply(path, [("vertex", _VERTEX, nv), ("face", _FACE, nf)], [vbody, fbody])


def write_instances(gt_dir: Path, parked: list[ParkedCar]) -> Path:
    """``instances.json`` plus one world-placed mesh per parked car."""
    entries = []
    for car in parked:
        rel = f"cars/{car.instance_id}.ply"
        write_mesh_ply(gt_dir / rel, car.mesh)
        entries.append({
            "instance_id": car.instance_id, "semantic": 10,
            "center_m": [round(v, 6) for v in car.center_m],
            "size_m": [round(v, 6) for v in car.size_m],
            "yaw_rad": round(car.yaw_rad, 6), "car_type": car.car_type,
            "car_seed": car.car_seed, "mesh": rel,
        })
    return atomic_write_text(gt_dir / "instances.json", json.dumps(entries, indent=1) + "\n")

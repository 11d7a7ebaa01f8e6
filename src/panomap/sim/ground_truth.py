"""The exact ground truth written next to the sequence, in ``ground_truth/``:

- ``mesh.ply``: the static scene (parked cars included), per-face ``semantic`` and ``instance``;
- ``points.ply``: noise-free static hits of the whole sequence, one per 5 cm voxel, labelled;
- ``instances.json`` and ``cars/<id>.ply``: every parked car's box, type, seed and placed mesh.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from panomap.sim.geometry import LabelledMesh
from panomap.sim.layout import ParkedCar


def _atomic(path: Path, write) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)
    return path


def write_mesh_ply(path: Path, mesh: LabelledMesh) -> Path:
    """A binary PLY with float vertices and faces carrying ``semantic`` and ``instance``.

    plyfile writes list properties one row at a time (minutes for a city), so plyfile makes the
    header and numpy writes the body in the identical packed layout; plyfile reads it back.
    """
    from plyfile import PlyData, PlyElement

    vertex = np.empty(len(mesh.vertices), [("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    for k, name in enumerate("xyz"):
        vertex[name] = mesh.vertices[:, k]
    face = np.empty(mesh.num_faces, [("vertex_indices", "<i4", (3,)), ("semantic", "<u2"),
                                     ("instance", "<u2")])
    face["vertex_indices"] = mesh.faces
    face["semantic"] = mesh.semantic
    face["instance"] = mesh.instance
    header = PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")],
                     byte_order="<").header
    body = np.empty(mesh.num_faces, [("n", "u1"), *face.dtype.descr])
    body["n"] = 3
    for name in face.dtype.names:
        body[name] = face[name]

    def write(p: Path) -> None:
        with open(p, "wb") as f:
            f.write((header + "\n").encode("ascii"))
            f.write(vertex.tobytes())
            f.write(body.tobytes())

    return _atomic(path, write)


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
    text = json.dumps(entries, indent=1) + "\n"
    return _atomic(gt_dir / "instances.json", lambda p: p.write_text(text))

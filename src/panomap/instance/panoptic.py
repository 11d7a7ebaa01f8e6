"""The panoptic map: the scene mesh with every car's triangles replaced by its completed mesh.

Every face carries a class id (SemanticKITTI training id) and an instance id (0 for stuff), so a
viewer or a metric can tell the car instances apart. Scene triangles are dropped where their
centroid lies inside a car's box (grown a little, and above the ground so the road under the car
stays); the completed car mesh takes their place. A car given without a mesh (its completion did
not fit its points) keeps the scene's own faces instead: those of the car class inside its box
get its instance id, so it is still one instance of the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.instance.box import CarBox
from panomap.instance.extract import CAR_RAW
from panomap.io.labels import to_train_ids, train_colors
from panomap.mesh.ply import SEMANTIC_TRAIN, read_mesh, semantic_of, write_ply

CAR_TRAIN_ID = int(to_train_ids(np.array([CAR_RAW]))[0])


@dataclass
class PanopticMesh:
    vertices: np.ndarray  # (V, 3) float64
    faces: np.ndarray  # (F, 3) int64
    face_semantic: np.ndarray  # (F,) train ids
    face_instance: np.ndarray  # (F,) instance ids, 0 = stuff


def face_labels(faces: np.ndarray, vertex_semantic: np.ndarray) -> np.ndarray:
    """A face's class: the label two of its vertices agree on, else its first vertex's."""
    lab = vertex_semantic[faces]
    return np.where(lab[:, 1] == lab[:, 2], lab[:, 1], lab[:, 0])


def inside_car(centroids: np.ndarray, box: CarBox, margin_m: float = 0.2,
               ground_clear_m: float = 0.08) -> np.ndarray:
    """Which face centroids lie in the car's box grown by ``margin_m``, but above the ground."""
    local = box.to_box(centroids)
    half = box.size / 2.0
    horiz = np.all(np.abs(local[:, :2]) <= half[:2] + margin_m, axis=1)
    vert = (local[:, 2] > -half[2] + ground_clear_m) & (local[:, 2] < half[2] + margin_m)
    return horiz & vert


def merge_cars(vertices: np.ndarray, faces: np.ndarray, face_semantic: np.ndarray,
               cars: list[tuple[int, object, CarBox]], margin_m: float = 0.2,
               ground_clear_m: float = 0.08) -> PanopticMesh:
    """Scene mesh arrays plus (instance id, completed world trimesh or None, box) per car."""
    keep = np.ones(len(faces), dtype=bool)
    scene_instance = np.zeros(len(faces), dtype=np.int64)
    if len(faces):
        centroids = vertices[faces].mean(axis=1)
        for iid, mesh, box in cars:
            inside = inside_car(centroids, box, margin_m, ground_clear_m)
            if mesh is None:
                scene_instance[inside & (face_semantic == CAR_TRAIN_ID)] = int(iid)
            else:
                keep &= ~inside
    # Vertices of the dropped faces go too: the PLY would otherwise keep them, class 0, inside
    # the completed cars.
    used = np.zeros(len(vertices), dtype=bool)
    used[faces[keep].reshape(-1)] = True
    vs, fs = [vertices[used]], [(np.cumsum(used) - 1)[faces[keep]]]
    sem, inst = [face_semantic[keep]], [scene_instance[keep]]
    offset = int(used.sum())
    for iid, mesh, _ in cars:
        if mesh is None:
            continue
        vs.append(np.asarray(mesh.vertices, dtype=np.float64))
        fs.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        sem.append(np.full(len(mesh.faces), CAR_TRAIN_ID))
        inst.append(np.full(len(mesh.faces), int(iid)))
        offset += len(mesh.vertices)
    return PanopticMesh(np.concatenate(vs), np.concatenate(fs), np.concatenate(sem),
                        np.concatenate(inst))


def write_panoptic_ply(path: Path, mesh: PanopticMesh) -> int:
    """The panoptic mesh: vertex colour + ``semantic_train``; face ``semantic_train`` +
    ``instance`` (0 = stuff, else the car's instance id). Returns the file size."""
    # A vertex takes the class of (one of) its faces so colour-per-vertex viewers show classes.
    v_sem = np.zeros(len(mesh.vertices), dtype=np.int64)
    v_sem[mesh.faces.reshape(-1)] = np.repeat(mesh.face_semantic, 3)
    rgb = train_colors(v_sem)
    return write_ply(path, mesh.vertices, mesh.faces, vertex={
        "red": (rgb[:, 0], "u1"), "green": (rgb[:, 1], "u1"), "blue": (rgb[:, 2], "u1"),
        SEMANTIC_TRAIN: (v_sem, "u1")}, face={
        SEMANTIC_TRAIN: (mesh.face_semantic, "u1"), "instance": (mesh.face_instance, "u4")})


def read_panoptic_ply(path: Path) -> PanopticMesh:
    """The mesh written by :func:`write_panoptic_ply`."""
    path = Path(path)
    xyz, faces, _, f = read_mesh(path, "panoptic mesh file")
    if "instance" not in (f.dtype.names or ()):
        raise DataError(f"{path}: has no per-face 'instance' property.")
    return PanopticMesh(xyz, faces, semantic_of(f, SEMANTIC_TRAIN, path, "face"),
                        np.asarray(f["instance"], dtype=np.int64))

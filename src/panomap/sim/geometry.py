"""Triangle meshes that carry a raw SemanticKITTI label and an instance id on every face.

The whole static city is a handful of these (one per tile), so that Open3D casts against a few big
meshes and a hit's ``primitive_id`` indexes straight into the label arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass
class LabelledMesh:
    vertices: np.ndarray  # (V, 3) float64, world metres
    faces: np.ndarray  # (F, 3) int32
    semantic: np.ndarray  # (F,) uint16 raw SemanticKITTI id
    instance: np.ndarray  # (F,) uint16 instance id (0 for stuff)

    @property
    def num_faces(self) -> int:
        return int(self.faces.shape[0])

    @staticmethod
    def empty() -> LabelledMesh:
        return LabelledMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32),
                            np.zeros(0, np.uint16), np.zeros(0, np.uint16))

    @staticmethod
    def concat(parts: list[LabelledMesh]) -> LabelledMesh:
        parts = [p for p in parts if p.num_faces]
        if not parts:
            return LabelledMesh.empty()
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        faces = [p.faces + o for p, o in zip(parts, offsets, strict=True)]
        return LabelledMesh(
            np.concatenate([p.vertices for p in parts]),
            np.concatenate(faces).astype(np.int32),
            np.concatenate([p.semantic for p in parts]).astype(np.uint16),
            np.concatenate([p.instance for p in parts]).astype(np.uint16),
        )


def labelled(vertices: np.ndarray, faces: np.ndarray, semantic: int, instance: int = 0
             ) -> LabelledMesh:
    n = len(faces)
    return LabelledMesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int32),
                        np.full(n, semantic, np.uint16), np.full(n, instance, np.uint16))


def rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


UNIT_BOX_V = np.array([[x, y, z] for z in (0, 1) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], float)
# Outward-facing triangles of the unit box (corners indexed x + 2y + 4z).
UNIT_BOX_F = np.array([
    [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
    [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],
], np.int32)


def box(center_xy: tuple[float, float], z0: float, size: tuple[float, float, float],
        semantic: int, yaw: float = 0.0, instance: int = 0) -> LabelledMesh:
    """A box standing on height ``z0``, ``size`` = (along x, along y, height) before ``yaw``."""
    v = UNIT_BOX_V * np.asarray(size, float)
    v = v @ rot_z(yaw).T + np.array([center_xy[0], center_xy[1], z0])
    return labelled(v, UNIT_BOX_F, semantic, instance)


@lru_cache(maxsize=8)
def _unit_cylinder(segments: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    v = np.concatenate([np.c_[ring, np.zeros(segments)], np.c_[ring, np.ones(segments)],
                        [[0, 0, 0], [0, 0, 1]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    bottom, top = 2 * segments, 2 * segments + 1
    f = np.concatenate([
        np.stack([i, j, segments + j], 1), np.stack([i, segments + j, segments + i], 1),
        np.stack([np.full(segments, bottom), j, i], 1),
        np.stack([np.full(segments, top), segments + i, segments + j], 1),
    ])
    return v, f.astype(np.int32)


def cylinder(base: tuple[float, float, float], radius: float, height: float, semantic: int,
             segments: int = 10, instance: int = 0) -> LabelledMesh:
    """An upright closed cylinder whose bottom centre is ``base``."""
    v, f = _unit_cylinder(segments)
    v = v * np.array([radius, radius, height]) + np.asarray(base, float)
    return labelled(v, f, semantic, instance)


@lru_cache(maxsize=4)
def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(s.vertices), np.asarray(s.faces, np.int32)


def blob(center: tuple[float, float, float], radii: tuple[float, float, float], semantic: int,
         rng: np.random.Generator, roughness: float = 0.15, subdivisions: int = 2,
         instance: int = 0) -> LabelledMesh:
    """An irregular ellipsoid (tree crown, bush): a sphere with its radius jittered per vertex."""
    v, f = _unit_sphere(subdivisions)
    scale = 1.0 + roughness * rng.uniform(-1.0, 1.0, size=(len(v), 1))
    v = v * scale * np.asarray(radii, float) + np.asarray(center, float)
    return labelled(v, f, semantic, instance)


def place(vertices: np.ndarray, faces: np.ndarray, xy: tuple[float, float], z: float,
          yaw: float, semantic: int, instance: int) -> LabelledMesh:
    """A mesh given in its own frame (forward +x, up +z), turned by ``yaw`` and moved to (xy, z)."""
    v = np.asarray(vertices, float) @ rot_z(yaw).T + np.array([xy[0], xy[1], z])
    return labelled(v, faces, semantic, instance)

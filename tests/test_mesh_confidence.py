"""Per-vertex confidence: the map-point count it is made of, the faces a threshold drops or
marks, the PLY property, and the mesher writing it for a real run."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.errors import DataError
from panomap.mesh.confidence import (
    face_confidence,
    keep_confident,
    mark_colours,
    vertex_confidence,
)
from panomap.mesh.ply import read_semantic_ply, write_semantic_ply


def _grid_plane(step: float = 0.25, half: float = 5.0) -> np.ndarray:
    g = np.arange(-half, half + step / 2, step)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)


def test_confidence_counts_the_map_points_within_the_radius():
    plane = _grid_plane()
    line = plane[np.abs(plane[:, 1]) < 1e-9]  # one ring: the points along y = 0
    v = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    # Within 0.55 m of the origin on a 25 cm lattice: the 13 nodes with i^2 + j^2 <= 4.
    np.testing.assert_allclose(vertex_confidence(v, plane, 0.55, 26), [13 / 26, 0.0])
    np.testing.assert_allclose(vertex_confidence(v, plane, 0.55, 12), [1.0, 0.0])  # clipped
    np.testing.assert_allclose(vertex_confidence(v, line, 0.55, 13), [5 / 13, 0.0])
    assert vertex_confidence(v, np.zeros((0, 3)), 0.5, 12).tolist() == [0.0, 0.0]


def test_threshold_keeps_the_confident_faces_and_reindexes():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 2, 0]], np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3], [2, 3, 4]])
    conf = np.array([1.0, 1.0, 1.0, 0.0, 0.1], np.float32)
    np.testing.assert_allclose(face_confidence(f, conf), [1.0, 2 / 3, 1.1 / 3], rtol=1e-6)
    kv, kf, used = keep_confident(v, f, conf, 0.6)
    assert used.tolist() == [0, 1, 2, 3] and kf.tolist() == [[0, 1, 2], [0, 2, 3]]
    np.testing.assert_array_equal(kv, v[:4])
    _, kf, used = keep_confident(v, f, conf, 0.9)
    assert used.tolist() == [0, 1, 2] and kf.tolist() == [[0, 1, 2]]
    assert len(keep_confident(v, f, conf, 0.0)[1]) == 3
    colours = np.full((5, 3), 200, np.uint8)
    marked = mark_colours(colours, conf, 0.5)
    assert (marked[:3] == 200).all() and (marked[3:] != 200).all()


def test_confidence_round_trips_through_the_ply_and_bad_values_are_one_sentence(tmp_path):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float64)
    f = np.array([[0, 1, 2]])
    c, s = np.zeros((3, 3), np.uint8), np.zeros(3, np.uint8)
    write_semantic_ply(tmp_path / "a.ply", v, f, c, s, confidence=np.array([0, 0.5, 1]))
    assert read_semantic_ply(tmp_path / "a.ply")["confidence"].tolist() == [0, 0.5, 1]
    write_semantic_ply(tmp_path / "b.ply", v, f, c, s)  # a mesh from before: no property
    assert read_semantic_ply(tmp_path / "b.ply")["confidence"] is None
    write_semantic_ply(tmp_path / "c.ply", v, f, c, s, confidence=np.array([0, np.nan, 1]))
    with pytest.raises(DataError, match=r"c\.ply: .*confidences outside"):
        read_semantic_ply(tmp_path / "c.ply")


def test_the_mesher_writes_drops_and_marks_by_confidence(viewer_run, tmp_path):
    from panomap.mesh.scene_mesh import mesh_scene
    from panomap.run import Run
    from panomap.scene import SceneMap

    cfg = Run.open(viewer_run).config.mesh
    scene = SceneMap.load(viewer_run)
    assert cfg.min_confidence > 0 and cfg.low_confidence == "drop"  # the default drops
    cfg = cfg.model_copy(update={"min_confidence": 0.0})
    full = mesh_scene(scene, cfg, tmp_path / "all.ply", progress=False)
    conf = read_semantic_ply(tmp_path / "all.ply")["confidence"]
    np.testing.assert_array_equal(conf, full.confidence)
    assert 0.0 < conf.mean() < 1.0 and full.low_confidence_faces == 0
    level = float(np.median(face_confidence(full.mesh.faces, conf)))
    n_low = int((face_confidence(full.mesh.faces, conf) < level).sum())
    assert 0 < n_low < len(full.mesh.faces)
    drop = mesh_scene(scene, cfg.model_copy(update={"min_confidence": level}),
                      tmp_path / "drop.ply", progress=False)
    assert drop.low_confidence_faces == n_low == len(full.mesh.faces) - len(drop.mesh.faces)
    assert face_confidence(drop.mesh.faces, drop.confidence).min() >= level
    mark = mesh_scene(scene, cfg.model_copy(update={"min_confidence": level,
                                                    "low_confidence": "mark"}),
                      tmp_path / "mark.ply", progress=False)
    m, a = read_semantic_ply(tmp_path / "mark.ply"), read_semantic_ply(tmp_path / "all.ply")
    assert len(m["faces"]) == len(a["faces"]) and mark.low_confidence_faces == n_low
    low = conf < level
    assert (m["colors"][~low] == a["colors"][~low]).all()
    assert (m["colors"][low] != a["colors"][low]).any(axis=1).mean() > 0.9

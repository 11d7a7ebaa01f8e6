"""The semantic PLY reads back, with colours and class ids, in plyfile, Open3D and trimesh."""

from __future__ import annotations

import numpy as np
import open3d as o3d
import trimesh

from panomap.io.labels import train_colors
from panomap.mesh.colour import nearest_labels
from panomap.mesh.ply import read_semantic_ply, write_semantic_ply


def test_ply_round_trip_keeps_colours_and_class_ids(tmp_path):
    box = trimesh.creation.box(extents=(2, 2, 2))
    verts, faces = np.asarray(box.vertices), np.asarray(box.faces)
    # Label the top vertices 'building' (13) and the bottom ones 'road' (9) via nearest map point.
    map_xyz = np.array([[0, 0, 5.0], [0, 0, -5.0]])
    ids = nearest_labels(verts, map_xyz, np.array([13, 9]))
    assert set(ids[verts[:, 2] > 0]) == {13} and set(ids[verts[:, 2] < 0]) == {9}
    path = tmp_path / "mesh" / "scene.ply"
    size = write_semantic_ply(path, verts, faces, train_colors(ids), ids)
    assert size == path.stat().st_size > 0

    back = read_semantic_ply(path)
    np.testing.assert_allclose(back["vertices"], verts, atol=1e-6)
    np.testing.assert_array_equal(back["faces"], faces)
    np.testing.assert_array_equal(back["semantic"], ids)
    np.testing.assert_array_equal(back["colors"], train_colors(ids))

    o3 = o3d.io.read_triangle_mesh(str(path))
    assert len(o3.triangles) == len(faces) and o3.has_vertex_colors()
    np.testing.assert_allclose(np.asarray(o3.vertex_colors) * 255, train_colors(ids), atol=0.5)
    tm = trimesh.load(path, process=False)
    np.testing.assert_array_equal(tm.visual.vertex_colors[:, :3], train_colors(ids))


def test_nearest_colouring_ignores_unlabelled_map_points():
    # The unlabelled point (train id 0) is the nearest to the vertex, but only labelled ones count.
    map_xyz = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 3.0]])
    ids = nearest_labels(np.zeros((1, 3)), map_xyz, np.array([0, 15]))
    assert ids.tolist() == [15]


def test_unreadable_ply_is_a_data_error_naming_the_file(tmp_path):
    import pytest

    from panomap.errors import DataError
    from panomap.eval.ground_truth import load_gt_points

    bad = tmp_path / "bad.ply"
    bad.write_text("not a ply\n")
    for read in (read_semantic_ply, load_gt_points):
        with pytest.raises(DataError, match="bad.ply: cannot be read"):
            read(bad)
    no_faces = tmp_path / "points.ply"
    no_faces.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                        "property float y\nproperty float z\nend_header\n0 0 0\n")
    with pytest.raises(DataError, match="no 'face' element"):
        read_semantic_ply(no_faces)


def test_the_class_property_names_its_id_space(tmp_path, tiny_city):
    from plyfile import PlyData

    from panomap.instance.panoptic import PanopticMesh, read_panoptic_ply, write_panoptic_ply

    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    write_semantic_ply(tmp_path / "s.ply", tri, [[0, 1, 2]], train_colors(np.full(3, 9)),
                       np.full(3, 9))
    assert "semantic_train" in PlyData.read(str(tmp_path / "s.ply"))["vertex"].data.dtype.names
    pan = PanopticMesh(tri, np.array([[0, 1, 2]]), np.array([1]), np.array([7]))
    write_panoptic_ply(tmp_path / "p.ply", pan)
    back = read_panoptic_ply(tmp_path / "p.ply")
    assert back.face_semantic.tolist() == [1] and back.face_instance.tolist() == [7]
    assert len(o3d.io.read_triangle_mesh(str(tmp_path / "p.ply")).triangles) == 1
    gt = tiny_city / "ground_truth"
    assert "semantic_raw" in PlyData.read(str(gt / "points.ply"))["vertex"].data.dtype.names
    assert "semantic_raw" in PlyData.read(str(gt / "mesh.ply"))["face"].data.dtype.names

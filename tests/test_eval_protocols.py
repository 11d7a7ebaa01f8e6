"""Paper and PRBonn protocols on meshes with known answers, and mIoU on a known confusion."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from panomap.eval.protocols import crop_to_box, paper_protocol, prbonn_protocol
from panomap.eval.semantic import miou
from panomap.mesh.sample import sample_mesh_points


def _plane(z: float = 0.0, size: float = 10.0) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=(size, size, 0.001))
    m.apply_translation((0, 0, z))
    return m


def test_paper_protocol_of_a_mesh_against_its_own_surface_is_perfect():
    m = _plane()
    gt = sample_mesh_points(m, 50_000, seed=3)
    r = paper_protocol(np.asarray(m.vertices), np.asarray(m.faces), gt, 0.5, n=50_000)
    assert r["fscore"] > 0.999 and r["chamfer_l1_m"] < 0.05


def test_paper_protocol_of_a_lifted_plane_gives_the_offset():
    gt = sample_mesh_points(_plane(0.0), 50_000, seed=3)
    m = _plane(0.3)
    r = paper_protocol(np.asarray(m.vertices), np.asarray(m.faces), gt, 0.5, n=50_000)
    assert r["chamfer_sq_m2"] == pytest.approx(2 * 0.3**2, rel=0.05)
    assert r["fscore"] > 0.99
    r = paper_protocol(np.asarray(m.vertices), np.asarray(m.faces), gt, 0.2, n=50_000)
    assert r["precision"] < 0.01 and r["recall"] < 0.01


def test_prbonn_drops_far_accuracy_outliers_and_clamps_completeness():
    gt = sample_mesh_points(_plane(0.0), 40_000, seed=1)
    far = _plane(1.5)  # 1.5 m above the ground truth: beyond the 0.5 m truncation
    both = trimesh.util.concatenate([_plane(0.0), far])
    gt_box = gt.copy()
    gt_box[0, 2] = 3.0  # grow the GT box in z so that the far plane is not cropped away
    r = prbonn_protocol(np.asarray(both.vertices), np.asarray(both.faces), gt_box,
                        thresholds_m=(0.1,), n=200_000)
    # The far plane is half the mesh, yet it never counts against precision.
    assert r["by_threshold"]["0.1"]["precision"] > 0.99
    r2 = prbonn_protocol(np.asarray(far.vertices), np.asarray(far.faces), gt_box, (0.1,),
                         n=50_000)
    assert r2["completeness_m"] == pytest.approx(0.5)  # every GT point clamped to truncation
    assert r2["by_threshold"]["0.1"]["recall"] == 0.0


def test_crop_keeps_triangles_with_all_vertices_inside():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5.0]])
    f = np.array([[0, 1, 2], [1, 2, 3]])
    _, kept = crop_to_box(v, f, np.array([-1, -1, -1.0]), np.array([2, 2, 2.0]))
    np.testing.assert_array_equal(kept, [[0, 1, 2]])


def test_miou_on_a_known_confusion():
    # road (9): 8 points, 6 right, 2 called sidewalk (11); sidewalk: 4 points, all right.
    gt = np.array([9] * 8 + [11] * 4 + [0] * 5)
    pred = np.array([9] * 6 + [11] * 2 + [11] * 4 + [13] * 5)
    r = miou(gt, pred)
    assert r["per_class"]["road"] == pytest.approx(6 / 8)
    assert r["per_class"]["sidewalk"] == pytest.approx(4 / 6)
    assert r["miou"] == pytest.approx((6 / 8 + 4 / 6) / 2)
    assert "building" not in r["per_class"]  # ignored GT points (0) are left out
    assert r["num_points"] == 12

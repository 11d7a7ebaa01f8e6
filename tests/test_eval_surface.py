"""Protocol surface on an analytic case whose answers are known to the point, the skip on data
without a ground-truth mesh, and reading the GT mesh's classes."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.config import EvalConfig
from panomap.errors import DataError
from panomap.eval.evaluate import evaluate_map
from panomap.eval.ground_truth import NO_GT_MESH, load_gt_mesh
from panomap.eval.surface import GTMesh, mesh_to_gt_distance, surface_protocol
from panomap.eval.table import print_results
from panomap.mesh.ply import SEMANTIC_RAW, write_ply

ROAD_RAW, BUILDING_RAW = 40, 50  # train ids 9 (road) and 13 (building)


def _quad(x0: float, x1: float, z: float, base: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The rectangle [x0, x1] x [0, 1] at height z as two triangles."""
    v = np.array([[x0, 0, z], [x1, 0, z], [x1, 1, z], [x0, 1, z]], np.float64)
    return v, np.array([[0, 1, 2], [0, 2, 3]]) + base


def _gt() -> GTMesh:
    # A road [0, 2] x [0, 1] and, 1 m away, a building face [3, 4] x [0, 1], both at z = 0.
    rv, rf = _quad(0.0, 2.0, 0.0)
    bv, bf = _quad(3.0, 4.0, 0.0, base=4)
    return GTMesh.from_raw(np.vstack([rv, bv]), np.vstack([rf, bf]),
                           np.array([ROAD_RAW] * 2 + [BUILDING_RAW] * 2))


def _prediction() -> tuple[np.ndarray, np.ndarray]:
    # The road's first half 3 cm too high; the whole building 15 cm too high.
    rv, rf = _quad(0.0, 1.0, 0.03)
    bv, bf = _quad(3.0, 4.0, 0.15, base=4)
    return np.vstack([rv, bv]), np.vstack([rf, bf])


def _hit_points() -> tuple[np.ndarray, np.ndarray]:
    """A 10 cm grid on the GT road (200 points, half beyond the predicted road) and on the
    building (100 points), with their train ids."""
    ys = np.arange(10) * 0.1 + 0.05
    road = np.array([[x, y, 0.0] for x in np.arange(20) * 0.1 + 0.05 for y in ys])
    building = np.array([[x, y, 0.0] for x in np.arange(10) * 0.1 + 3.05 for y in ys])
    return np.vstack([road, building]), np.array([9] * len(road) + [13] * len(building))


def test_surface_protocol_on_shifted_planes_gives_the_exact_numbers():
    v, f = _prediction()
    xyz, ids = _hit_points()
    r = surface_protocol(v, f, _gt(), xyz, ids, (0.05, 0.1, 0.2), n=20_000, seed=0)
    cls = r["per_class"]
    share = cls["road"]["mesh_share"]
    assert share + cls["building"]["mesh_share"] == pytest.approx(1.0)
    assert share == pytest.approx(0.5, abs=0.02)  # equal areas, sampled by area
    bt = r["by_threshold"]
    # Precision: every road sample is 3 cm off, every building sample 15 cm.
    assert bt["0.05"]["precision"] == bt["0.1"]["precision"] == pytest.approx(share, abs=1e-12)
    assert bt["0.2"]["precision"] == 1.0
    assert r["accuracy_m"] == pytest.approx(0.03 * share + 0.15 * (1 - share), abs=1e-6)
    assert {t: cls["building"]["by_threshold"][t]["precision"] for t in bt} == {
        "0.05": 0.0, "0.1": 0.0, "0.2": 1.0}
    assert all(cls["road"]["by_threshold"][t]["precision"] == 1.0 for t in bt)
    # Recall over the 300 hit points: 100 road points under the prediction (3 cm), a column
    # 5 cm past its edge (sqrt(0.05^2 + 0.03^2) = 5.8 cm), one 15 cm past (15.3 cm), and the
    # 100 building points 15 cm below it.
    assert bt["0.05"]["recall"] == pytest.approx(100 / 300, abs=1e-12)
    assert bt["0.1"]["recall"] == pytest.approx(110 / 300, abs=1e-12)
    assert bt["0.2"]["recall"] == pytest.approx(220 / 300, abs=1e-12)
    assert cls["road"]["by_threshold"]["0.2"]["recall"] == pytest.approx(120 / 200, abs=1e-12)
    assert cls["building"]["by_threshold"]["0.05"]["recall"] == 0.0
    p, rc = bt["0.1"]["precision"], bt["0.1"]["recall"]
    assert bt["0.1"]["fscore"] == pytest.approx(2 * p * rc / (p + rc))


def test_distances_keep_their_precision_far_from_the_origin():
    # UTM-like coordinates: a float32 cast of 5e5 m alone would round to 3 cm.
    shift = np.array([512_345.0, 5_412_345.0, 100.0])
    gt = _gt()
    far = GTMesh(gt.vertices + shift, gt.faces, gt.face_train_ids)
    d = mesh_to_gt_distance(np.array([[0.5, 0.5, 0.03], [1.5, 0.5, -0.07]]) + shift, far)
    np.testing.assert_allclose(d, [0.03, 0.07], atol=1e-4)


def test_without_a_gt_mesh_the_protocol_is_skipped_in_one_line(tmp_path, capsys):
    v, f = _prediction()
    xyz, ids = _hit_points()
    assert load_gt_mesh(tmp_path) is None  # real data: a points.ply at most
    cfg = EvalConfig(num_sample_points=2000)
    out = evaluate_map(v, f, xyz, ids, None, cfg, {}, "none")
    assert out["surface"] is None and out["surface_note"] == NO_GT_MESH
    assert out["paper"]["num_pred"] == 2000  # the other protocols still ran
    print_results({"panomap": out}, "test")
    assert capsys.readouterr().out.count("protocol surface is skipped") == 1
    with_mesh = evaluate_map(v, f, xyz, ids, None, cfg, {}, "none", gt_mesh=_gt())
    assert with_mesh["surface_note"] is None
    assert set(with_mesh["surface"]["by_threshold"]) == {"0.05", "0.1", "0.2"}


def test_gt_mesh_classes_are_read_and_bad_ones_are_one_sentence(tmp_path):
    gt = _gt()
    write_ply(tmp_path / "mesh.ply", gt.vertices, gt.faces,
              face={SEMANTIC_RAW: (np.array([ROAD_RAW, ROAD_RAW, BUILDING_RAW, 70]), "u2")})
    m = load_gt_mesh(tmp_path)
    assert m.face_train_ids.tolist() == [9, 9, 13, 15] and m.has_classes
    write_ply(tmp_path / "mesh.ply", gt.vertices, gt.faces,
              face={SEMANTIC_RAW: (np.array([ROAD_RAW, 999, 7777, 40]), "u2")})
    with pytest.raises(DataError, match=r"mesh\.ply: .*999"):
        load_gt_mesh(tmp_path)
    write_ply(tmp_path / "mesh.ply", gt.vertices, gt.faces)  # no classes: P/R/F only
    plain = load_gt_mesh(tmp_path)
    assert not plain.has_classes
    v, f = _prediction()
    xyz, ids = _hit_points()
    assert surface_protocol(v, f, plain, xyz, ids, n=1000)["per_class"] is None


def test_confidence_levels_score_only_the_faces_kept(capsys):
    v, f = _prediction()
    xyz, ids = _hit_points()
    conf = np.array([1.0] * 4 + [0.0] * 4)  # the road sure, the building not
    cfg = EvalConfig(num_sample_points=5000, surface_confidence_levels=(0.5,))
    out = evaluate_map(v, f, xyz, ids, None, cfg, {}, "none", gt_mesh=_gt(), confidence=conf)
    kept = out["surface"]["by_confidence"]["0.5"]
    assert kept["face_share"] == 0.5
    bt = kept["by_threshold"]
    assert bt["0.05"]["precision"] == 1.0  # only the road, 3 cm off, is left
    assert bt["0.05"]["recall"] == pytest.approx(100 / 300, abs=1e-12)
    # The building's hits are now 2 m from any face: only the road's 120 stay within 0.2 m.
    assert bt["0.2"]["recall"] == pytest.approx(120 / 300, abs=1e-12)
    assert set(kept["per_class"]) == {"road", "building"}  # building hits, no building samples
    print_results({"panomap": out}, "test")
    assert "by vertex confidence" in capsys.readouterr().out


def test_eval_refuses_a_broken_gt_mesh_in_one_sentence(viewer_run, tiny_city, tmp_path, capsys):
    from panomap.cli import main

    gt = tmp_path / "ground_truth"
    gt.mkdir()
    (gt / "points.ply").write_bytes((tiny_city / "ground_truth" / "points.ply").read_bytes())
    (gt / "mesh.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n")
    with pytest.raises(SystemExit) as exc:
        main(["eval", str(viewer_run), "--gt", str(gt)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "mesh.ply" in err and "Traceback" not in err

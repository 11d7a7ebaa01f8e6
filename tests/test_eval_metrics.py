"""Reconstruction metrics on cases whose answer is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from panomap.errors import DataError
from panomap.eval.metrics import reconstruction_metrics
from panomap.mesh.sample import sample_mesh_points


def _cloud(n: int = 2000, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-5, 5, size=(n, 3))


def test_identical_sets_give_zero_chamfer_and_full_fscore():
    pts = _cloud()
    m = reconstruction_metrics(pts, pts.copy(), threshold_m=0.1)
    assert m["chamfer_sq_m2"] == 0.0
    assert m["chamfer_l1_m"] == 0.0
    assert m["precision"] == m["recall"] == m["fscore"] == 1.0


def test_known_offset_gives_known_chamfer():
    # A grid shifted by less than half its spacing: every NN distance is exactly the shift.
    g = np.stack(np.meshgrid(*[np.arange(10.0)] * 3, indexing="ij"), -1).reshape(-1, 3)
    d = 0.3
    m = reconstruction_metrics(g + [0.0, 0.0, d], g, threshold_m=0.5)
    assert m["chamfer_sq_m2"] == pytest.approx(2 * d**2)
    assert m["chamfer_l1_m"] == pytest.approx(d)
    assert m["fscore"] == 1.0
    assert reconstruction_metrics(g + [0, 0, d], g, threshold_m=0.2)["fscore"] == 0.0


def test_precision_and_recall_swap_when_sets_swap():
    gt = _cloud(3000, seed=1)
    pred = np.concatenate([gt[:1500] + 0.01, _cloud(500, seed=2) + 20.0])  # half, plus outliers
    a = reconstruction_metrics(pred, gt, threshold_m=0.05)
    b = reconstruction_metrics(gt, pred, threshold_m=0.05)
    assert a["precision"] == pytest.approx(b["recall"])
    assert a["recall"] == pytest.approx(b["precision"])
    assert a["precision"] == pytest.approx(0.75)
    assert a["recall"] < 0.6
    assert a["fscore"] == pytest.approx(b["fscore"])


def test_sample_mesh_points_is_area_weighted_and_on_surface():
    # A unit cube: each of the six faces gets 1/6 of the samples.
    box = trimesh.creation.box(extents=(1, 1, 1))
    pts = sample_mesh_points(box, 6000, seed=0)
    assert pts.shape == (6000, 3)
    on_face = np.isclose(np.abs(pts).max(axis=1), 0.5)
    assert on_face.all()
    top = np.isclose(pts[:, 2], 0.5).mean()
    assert top == pytest.approx(1 / 6, abs=0.02)
    again = sample_mesh_points(box, 6000, seed=0)
    np.testing.assert_array_equal(pts, again)


def test_bad_inputs_raise_data_errors(tmp_path):
    with pytest.raises(DataError):
        reconstruction_metrics(np.zeros((0, 3)), _cloud(), 0.5)
    with pytest.raises(DataError):
        sample_mesh_points(tmp_path / "missing.ply", 10)


def test_unreadable_mesh_is_a_data_error_naming_the_file(tmp_path):
    bad = tmp_path / "car.ply"
    bad.write_text("hello\n")
    with pytest.raises(DataError, match="car.ply: cannot be read as a mesh"):
        sample_mesh_points(bad, 10)

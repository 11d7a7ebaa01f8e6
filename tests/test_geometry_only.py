"""Scans without labels: map trains geometry only (no semantic loss), the mesh is coloured by
height or by normal with every vertex class 0, and eval scores the geometry and no mIoU."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import QUICK
from typer.testing import CliRunner

from panomap.cli import app
from panomap.mesh.colour import height_colors
from panomap.mesh.ply import read_semantic_ply


def cli(*argv: str) -> str:
    res = CliRunner().invoke(app, list(argv))
    assert res.exit_code == 0, res.output
    return res.output


@pytest.fixture(scope="module")
def unlabelled_run(tiny_city, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("unlabelled")
    data = root / "city"
    shutil.copytree(tiny_city, data, ignore=shutil.ignore_patterns("labels"))
    cfg = root / "quick.yaml"
    cfg.write_text(yaml.safe_dump(QUICK))
    # Free-space removal off: the few vertices an 8-iteration map meshes hinge on its exact
    # points (tests/test_dynamic_freespace.py tests the removal).
    out = cli("map", str(data), "--config", str(cfg), "--set", "data.free_space_removal=false",
              "--out", str(root / "run"), "-q")
    assert "sem=0" in out  # the semantic head got no loss
    return root / "run"


def test_mesh_of_unlabelled_map_is_coloured_by_height(unlabelled_run):
    out = cli("mesh", str(unlabelled_run))
    assert "height" in out
    mesh = read_semantic_ply(unlabelled_run / "mesh" / "scene.ply")
    assert len(mesh["vertices"]) > 0 and np.all(mesh["semantic"] == 0)
    rgb, z = mesh["colors"], np.asarray(mesh["vertices"], np.float64)[:, 2]
    np.testing.assert_array_equal(rgb, height_colors(mesh["vertices"]))
    # The lowest and the highest vertices get different colours.
    assert not np.array_equal(rgb[np.argmin(z)], rgb[np.argmax(z)])


def test_mesh_coloured_by_normal(unlabelled_run, tmp_path):
    out = cli("mesh", str(unlabelled_run), "--color-by", "normal")
    assert "normal" in out
    rgb = read_semantic_ply(unlabelled_run / "mesh" / "scene.ply")["colors"].astype(float)
    n = rgb / 127.5 - 1.0
    # Each colour is a unit normal, to the rounding of 8-bit channels.
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=0.02)


def test_eval_reports_geometry_only(unlabelled_run):
    cli("mesh", str(unlabelled_run))
    out = cli("eval", str(unlabelled_run), "--set", "eval.num_sample_points=20000")
    assert "geometry only" in out
    metrics = json.loads((unlabelled_run / "metrics.json").read_text())
    assert metrics["semantic"]["miou"] is None
    assert metrics["semantic_nearest_map_point"]["miou"] is None
    assert 0.0 <= metrics["paper"]["fscore"] <= 1.0

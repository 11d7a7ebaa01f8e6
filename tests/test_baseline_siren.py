"""The SIREN scene baseline: SIREN's setting on panomap's own model, trained, meshed and scored."""

from __future__ import annotations

import json

import pytest

from panomap.baseline.siren import sdf_network_bytes, siren_config
from panomap.bench.siren import run_siren_baseline
from panomap.config import load_config, with_overrides
from panomap.run import Run
from panomap.scene import SceneMap


def test_siren_config_is_sirens_setting_in_metres():
    base = load_config("cpu")
    cfg = siren_config(base, half_extent_m=100.0, num_keyframes=10)
    assert (cfg.model.activation, cfg.model.encoding) == ("sine", "none")
    assert (cfg.model.hidden_dim, cfg.model.num_hidden_layers) == (256, 4)
    s = cfg.sampling
    assert (s.off_surface_global, s.off_surface_local, s.off_surface_near) == (1.0, 0.0, 0.0)
    assert s.instance_points_per_iter == 0
    # SIREN: |f| x 3e3 and exp(-1e2 |f|) x 1e2 in cube units, means over the whole batch.
    assert cfg.loss.surface_weight == pytest.approx(0.5 * 3e3 / 100.0)
    assert cfg.loss.off_surface_alpha_per_m == pytest.approx(1.0)
    assert cfg.loss.normal_weight == pytest.approx(50.0)
    assert cfg.loss.eikonal_weight == pytest.approx(50.0)
    assert cfg.loss.semantic_weight == 0.0
    # Same points and budget: the replay memory is the base's; 1 step per keyframe, the rest
    # of the base's 8 x 10 + 240 steps over all points at the end.
    assert s.replay_points_per_voxel == base.sampling.replay_points_per_voxel
    assert cfg.train.iterations_per_keyframe == 1
    assert cfg.train.final_iterations == 8 * 10 + 240 - 10


def test_siren_baseline_trains_meshes_scores_and_resumes(tiny_city, tmp_path):
    base = with_overrides(load_config("cpu"), "test", sampling={
        "surface_points_per_iter": 512, "instance_points_per_iter": 0,
        "off_surface_points_per_iter": 512}, loss={"eikonal_points_per_iter": 256},
        train={"iterations_per_keyframe": 2, "final_iterations": 6, "num_threads": 1},
        eval={"num_sample_points": 5000}, mesh={"resolution_m": 0.4})
    out = tmp_path / "siren"
    res = run_siren_baseline(tiny_city, base, out, progress=False)
    assert (out / "mesh" / "scene.ply").is_file()
    assert json.loads((out / "metrics.json").read_text())["method"] == "siren"
    assert res["iterations"] == 4 + (2 * 4 + 6 - 4)  # 4 keyframes of 10 scans
    scene = SceneMap.load(out)
    # SIREN's map is its SDF network; the unused 1-wide semantic stub is not counted.
    assert res["memory"]["map_bytes"] == sdf_network_bytes(scene.model) < scene.model_bytes
    assert res["paper"] is None or 0.0 <= res["paper"]["fscore"] <= 1.0
    assert "miou" in res["semantic"]
    model_file = Run(out).scene_model
    stamp = model_file.stat().st_mtime_ns
    again = run_siren_baseline(tiny_city, base, out, progress=False, resume=True)
    assert model_file.stat().st_mtime_ns == stamp  # not trained again
    assert again["memory"] == res["memory"]

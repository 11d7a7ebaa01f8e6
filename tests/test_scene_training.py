"""Training for real on the ray-cast street: accuracy, sign, kill-and-resume, no CUDA calls."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from helpers import StreetDataset, small_config, surface_truth, write_street

from panomap.config import Config, dump_config
from panomap.scene import SceneMap
from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME, load_state
from panomap.scene.trainer import Trainer

PANOMAP = [sys.executable, "-m", "panomap.cli"]


def quality(run: Path) -> dict:
    m = SceneMap.load(run)
    p, lab = surface_truth()
    front = p[lab == 13] - np.array([1.0, 0.0, 0.0])
    return {"median_abs_sdf_m": float(np.median(np.abs(m.sdf(p)))),
            "front_sdf_m": m.sdf(front), "semantic_acc": float((m.semantics(p) == lab).mean())}


def small_grid_config() -> Config:
    """The default (hash grid + ray samples) on the street, with small batches."""
    cfg = Config()
    cfg.data.min_range_m = 0.5
    cfg.scene.bounds_min_m, cfg.scene.bounds_max_m = (-30.0, -20.0, -5.0), (30.0, 20.0, 15.0)
    s = cfg.sampling
    s.keyframe_every, s.surface_points_per_iter, s.instance_points_per_iter = 1, 1024, 64
    t = cfg.train
    t.iterations_per_keyframe, t.final_iterations = 40, 100
    t.device, t.num_threads, t.checkpoint_every_keyframes = "cpu", 1, 1
    return cfg


def test_default_hash_grid_fits_held_out_surface_and_sign(tmp_path) -> None:
    Trainer(small_grid_config(), StreetDataset(num_scans=4), tmp_path, torch.device("cpu")).run(
        False)
    q = quality(tmp_path)
    assert q["median_abs_sdf_m"] < 0.05
    assert np.mean(q["front_sdf_m"] > 0) > 0.95 and 0.3 < np.median(q["front_sdf_m"]) < 1.5
    assert q["semantic_acc"] > 0.9


@pytest.fixture(scope="module")
def trained_street(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("street_run")
    Trainer(small_config(), StreetDataset(num_scans=4), run, torch.device("cpu")).run(False)
    return run


def test_small_model_fits_held_out_surface_and_sign(trained_street):
    q = quality(trained_street)
    assert q["median_abs_sdf_m"] < 0.10
    # 1 m in front of the wall (the sensor's side) the SDF is positive and roughly 1 m.
    assert np.mean(q["front_sdf_m"] > 0) > 0.95 and 0.3 < np.median(q["front_sdf_m"]) < 1.5
    assert q["semantic_acc"] > 0.9
    assert (trained_street / CHECKPOINT_NAME).is_file()


def _write_run_config(tmp: Path, cfg: Config) -> Path:
    path = tmp / "street.yaml"
    dump_config(cfg, path)
    return path


def test_kill_and_resume_matches_an_uninterrupted_run(tmp_path):
    data = write_street(tmp_path / "data", num_scans=5)
    cfg = small_config(iterations=30, final=60)
    cfg_path = _write_run_config(tmp_path, cfg)
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    full, killed = tmp_path / "full", tmp_path / "killed"
    common = ["map", str(data), "--config", str(cfg_path), "--device", "cpu", "-q"]
    subprocess.run([*PANOMAP, *common, "--out", str(full)], check=True, env=env,
                   capture_output=True)
    proc = subprocess.Popen([*PANOMAP, *common, "--out", str(killed)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = killed / CHECKPOINT_NAME
    while not ckpt.exists() and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(0.5)
    assert proc.poll() is None, "the run ended before it could be killed; make it longer"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / SCENE_MODEL_NAME).exists()
    stopped_at = load_state(ckpt)["next_keyframe"]
    assert 1 <= stopped_at < 5
    subprocess.run([*PANOMAP, "map", str(data), "--out", str(killed), "--resume", "--device", "cpu",
                    "-q"], check=True, env=env, capture_output=True)
    a, b = quality(full), quality(killed)
    assert a["median_abs_sdf_m"] < 0.15
    assert abs(a["median_abs_sdf_m"] - b["median_abs_sdf_m"]) < 0.01
    assert abs(a["semantic_acc"] - b["semantic_acc"]) < 0.02
    assert yaml.safe_load((killed / "config.yaml").read_text())["train"]["final_iterations"] == 60


def test_no_cuda_call_on_a_cpu_only_machine(tmp_path, monkeypatch):
    import torch._dynamo  # noqa: F401  (Adam imports it lazily; it indexes torch.cuda's functions)

    def boom(name):
        def call(*args, **kwargs):
            raise AssertionError(f"torch.cuda.{name} was called")
        return call

    for name in ("is_available", "device_count", "current_device", "synchronize", "init",
                 "_lazy_init", "get_rng_state", "set_rng_state", "get_rng_state_all"):
        monkeypatch.setattr(torch.cuda, name, boom(name))
    from panomap.cli import main

    data = write_street(tmp_path / "data", num_scans=2, beams=8, azimuths=90)
    cfg = small_config(iterations=3, final=2)
    cfg.train.device = "cpu"
    cfg_path = _write_run_config(tmp_path, cfg)
    with pytest.raises(SystemExit) as done:  # typer's standalone mode exits 0 on success
        main(["map", str(data), "--config", str(cfg_path), "--out", str(tmp_path / "run"), "-q"])
    assert done.value.code == 0
    assert SceneMap.load(tmp_path / "run").sdf(np.zeros((3, 3))).shape == (3,)


def test_resume_refuses_a_new_config(tmp_path):
    from typer.testing import CliRunner

    from panomap.cli import app

    res = CliRunner().invoke(app, ["map", str(tmp_path), "--out", str(tmp_path), "--resume",
                                   "--config", "cpu"])
    assert res.exit_code != 0 and "--resume" in str(res.exception)

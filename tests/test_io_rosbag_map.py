"""End to end: SemanticKITTI -> `panomap convert` -> ROS 2 bag / MCAP -> `panomap map` gives the
map that mapping the SemanticKITTI sequence directly gives (same seed, one thread)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from typer.testing import CliRunner

from panomap.cli import app
from panomap.scene.checkpoint import SCENE_MODEL_NAME, load_state

QUICK = {
    "data": {"max_scans": 3},
    "model": {"num_frequencies": 16, "hidden_dim": 32, "num_hidden_layers": 2,
              "semantic_hidden_dim": 16, "semantic_num_hidden_layers": 1},
    "sampling": {"keyframe_every": 2, "surface_points_per_iter": 1024,
                 "instance_points_per_iter": 64, "off_surface_points_per_iter": 1024},
    "loss": {"eikonal_points_per_iter": 256},
    "train": {"iterations_per_keyframe": 3, "final_iterations": 2, "device": "cpu",
              "num_threads": 1, "seed": 3},
}


def cli(*argv: str) -> None:
    res = CliRunner().invoke(app, list(argv))
    assert res.exit_code == 0, res.output


def map_run(data: Path, run: Path, cfg: Path, *extra: str) -> dict:
    cli("map", str(data), "--config", str(cfg), "--out", str(run), "-q", *extra)
    blob = load_state(run / SCENE_MODEL_NAME)
    for key in ("map_xyz_m", "map_train_ids"):
        blob[key] = np.asarray(blob[key])
    return blob


@pytest.fixture(scope="module")
def quick_cfg(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "quick.yaml"
    path.write_text(yaml.safe_dump(QUICK))
    return path


@pytest.fixture(scope="module")
def direct(tiny_city, quick_cfg, tmp_path_factory) -> dict:
    return map_run(tiny_city, tmp_path_factory.mktemp("direct") / "run", quick_cfg)


@pytest.mark.parametrize("suffix", ["", ".mcap"])
def test_semantic_kitti_to_recording_to_map_is_the_same_map(tiny_city, quick_cfg, direct,
                                                            tmp_path, suffix):
    bag = tmp_path / f"city{suffix}"
    cli("convert", str(tiny_city), str(bag), "-q")  # all scans: the bounds come from all poses
    via = map_run(bag, tmp_path / "run", quick_cfg, "--topic", "/points")
    assert via["normalizer"] == direct["normalizer"]
    np.testing.assert_array_equal(via["map_train_ids"], direct["map_train_ids"])
    # /tf holds a quaternion, so a few map points differ from KITTI's in the last float32 bit
    # (KITTI's text rotations are orthonormal only to ~1e-10): one float32 step at most.
    one_step = float(np.spacing(np.float32(np.abs(direct["map_xyz_m"]).max())))
    np.testing.assert_allclose(via["map_xyz_m"], direct["map_xyz_m"], rtol=0, atol=one_step)
    # The trained weights then agree to the last bit or two (measured: at most 2e-9, with all
    # of the SDF network bit for bit); mapping the same scans twice gives equal bits.
    for name, weight in direct["state_dict"].items():
        torch.testing.assert_close(via["state_dict"][name], weight, rtol=0, atol=1e-7,
                                   msg=lambda m, name=name: f"{name}: {m}")

"""End to end: SemanticKITTI -> `panomap convert` -> ROS 2 bag / MCAP -> `panomap map` gives the
map that mapping the SemanticKITTI sequence directly gives (same seed, one thread): the saved
scene models are byte-identical."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from helpers import QUICK
from typer.testing import CliRunner

from panomap.cli import app
from panomap.io import open_dataset
from panomap.scene.checkpoint import SCENE_MODEL_NAME, load_state


def cli(*argv: str) -> None:
    res = CliRunner().invoke(app, list(argv))
    assert res.exit_code == 0, res.output


def map_run(data: Path, run: Path, cfg: Path, *extra: str) -> Path:
    cli("map", str(data), "--config", str(cfg), "--out", str(run), "-q", *extra)
    return run / SCENE_MODEL_NAME


@pytest.fixture(scope="module")
def quick_cfg(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "quick.yaml"
    path.write_text(yaml.safe_dump(QUICK))
    return path


@pytest.fixture(scope="module")
def direct(tiny_city, quick_cfg, tmp_path_factory) -> Path:
    return map_run(tiny_city, tmp_path_factory.mktemp("direct") / "run", quick_cfg)


@pytest.mark.parametrize("suffix", ["", ".mcap"])
def test_semantic_kitti_to_recording_to_map_is_the_same_map(tiny_city, quick_cfg, direct,
                                                            tmp_path, suffix):
    bag = tmp_path / f"city{suffix}"
    cli("convert", str(tiny_city), str(bag), "-q")  # all scans: the bounds come from all poses
    kitti, rec = open_dataset(tiny_city), open_dataset(bag)
    # What the map is made from comes back bit for bit: poses (/tf holds the quaternion the
    # KITTI reader built each rotation from), stamps (times.txt to the nanosecond) and scans.
    assert np.array_equal(rec.poses, kitti.poses)
    assert np.array_equal(rec.times, kitti.times)
    via = map_run(bag, tmp_path / "run", quick_cfg, "--topic", "/points")
    if via.read_bytes() != direct.read_bytes():  # say where, then fail
        a, b = load_state(direct), load_state(via)
        differ = [k for k, v in a["state_dict"].items() if not torch.equal(v, b["state_dict"][k])]
        pytest.fail(f"the scene models differ; weights that differ: {differ or 'none'}; "
                    f"map points equal: {np.array_equal(a['map_xyz_m'], b['map_xyz_m'])}")

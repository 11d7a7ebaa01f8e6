"""Issue 30's items 7-8: inputs that were padded with garbage, read silently, or ended in a
traceback, each now one sentence naming the file (exit 2 from the CLI)."""

from __future__ import annotations

import copy
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import StreetDataset

from panomap.config import load_config
from panomap.errors import ConfigError, DataError
from panomap.io.folder import read_scan_file
from panomap.scene.checkpoint import CHECKPOINT_NAME, load_state, save_state

PANOMAP = [sys.executable, "-m", "panomap.cli"]
PCD_HEAD = ("VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
            "WIDTH 5\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 5\nDATA ascii\n")


def _cli(*args: str) -> str:
    res = subprocess.run([*PANOMAP, *args], capture_output=True, text=True, timeout=300)
    err = " ".join(res.stderr.split())
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in err and err.startswith("error: "), err
    return err


# ---- PCD ascii -----------------------------------------------------------------------------
@pytest.mark.parametrize("rows, why", [
    ("1 2 3 4\n" * 3, "declares 5 points but its data holds 3 rows"),  # was padded with garbage
    ("1 2 3 4\n" * 6, "declares 5 points but its data holds 6 rows"),
    ("1 2 3 4\n" * 4 + "1 2 3\n", "data row 5 holds 3 values, not the 4"),
    ("1 2 3 4\n" * 4 + "abc 2 3 4\n", "its data holds 'abc', which is not a number"),  # was 0
])
def test_an_ascii_pcd_whose_rows_are_not_what_its_header_declares(tmp_path, rows, why):
    path = tmp_path / "000000.pcd"
    path.write_text(PCD_HEAD + rows)
    with pytest.raises(DataError, match=f"000000.pcd: .*{why}"):
        read_scan_file(path)
    path.write_text(PCD_HEAD + "1 2 3 4\n" * 4 + "1.5e0 -2 +3 4\n")
    assert read_scan_file(path)[0].shape == (5, 3)  # a well-formed file still reads


# ---- PLY list properties -------------------------------------------------------------------
def test_a_scan_ply_with_a_list_property(tmp_path):
    path = tmp_path / "000000.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                    "property float z\nproperty list uchar int intensity\nend_header\n"
                    "1 2 3 2 1 1\n4 5 6 2 2 2\n")
    with pytest.raises(DataError, match="000000.ply: the PLY vertex property 'intensity' is a"):
        read_scan_file(path)


@pytest.mark.parametrize("listed", ["x", "red", "semantic_train"])
def test_a_mesh_ply_with_a_list_property(tmp_path, listed):
    from panomap.mesh.ply import read_semantic_ply

    props = ["x", "y", "z", "red", "green", "blue", "semantic_train"]
    types = {"x": "float", "y": "float", "z": "float"}
    head = "".join(f"property list uchar {types.get(p, 'uchar')} {p}\n" if p == listed else
                   f"property {types.get(p, 'uchar')} {p}\n" for p in props)
    row = " ".join("1 1" if p == listed else "1" for p in props)
    path = tmp_path / "scene.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\n" + head + "element face 1\n"
                    "property list uchar int vertex_indices\nend_header\n"
                    + f"{row}\n" * 3 + "3 0 1 2\n")
    with pytest.raises(DataError, match=f"scene.ply: .*property '{listed}' is a list"):
        read_semantic_ply(path)


def test_a_mesh_with_a_class_id_past_the_classes_is_refused_by_render(viewer_run, tmp_path):
    from panomap.mesh.ply import read_semantic_ply, write_semantic_ply

    run = tmp_path / "run"
    shutil.copytree(viewer_run, run)
    m = read_semantic_ply(run / "mesh" / "scene.ply")
    m["semantic"][:10] = 200  # was an IndexError in the colour table
    write_semantic_ply(run / "mesh" / "scene.ply", m["vertices"], m["faces"], m["colors"],
                       m["semantic"])
    err = _cli("render", str(run))
    assert "scene.ply: holds the per-vertex class id 200, outside the 20 train classes" in err


# ---- the viewer's export -------------------------------------------------------------------
@pytest.mark.parametrize("name, text, why", [
    ("loss.json", '{"iteration": [1, 2], "total": "x"}', "is not a loss history"),
    ("loss.json", '{"iteration": [1, 2], "total": [1]}', "is not a loss history"),
    ("loss.json", '{"iteration": [1, 2], "total": ["a", 2]}', "is not a loss history"),
    ("loss.json", "[1, 2]", "is not a loss history"),
    ("instances/instances.json", '{"cars": [{"instance_id": "x"}]}', "instances list"),
    ("instances/instances.json", '{"cars": [5]}', "instances list"),
])
def test_view_export_of_a_malformed_json(viewer_run, tmp_path, name, text, why):
    run = tmp_path / "run"
    shutil.copytree(viewer_run, run)
    (run / name).write_text(text)
    err = _cli("view", str(run), "--export", str(tmp_path / "page.html"))
    assert f"{Path(name).name}: " in err and why in err, err
    assert not (tmp_path / "page.html").exists()


def test_view_export_of_a_car_whose_fit_loss_is_text(viewer_run, tmp_path):
    import json

    run = tmp_path / "run"
    shutil.copytree(viewer_run, run)
    path = run / "instances" / "instances.json"
    doc = json.loads(path.read_text())
    doc["cars"][0]["fit_loss"] = "x"
    path.write_text(json.dumps(doc))
    err = _cli("view", str(run), "--export", str(tmp_path / "page.html"))
    assert "instances.json: car" in err and "is not a number" in err, err


# ---- configs -------------------------------------------------------------------------------
@pytest.mark.parametrize("text, why", [
    ("train:\n  learning_rate: 0.1\n  learning_rate: 0.2\n", "the key 'learning_rate' appears "
                                                             "twice at line 3"),
    ("train: {seed: 1}\ntrain: {seed: 2}\n", "the key 'train' appears twice"),
    ("train:\n  seed: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested deeper than 32"),
    ("x: " + "{a: " * 5000 + "1" + "}" * 5000 + "\n", "nested deeper than 32"),
])
def test_a_config_with_duplicate_keys_or_deep_nesting(tmp_path, text, why):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=f"bad.yaml: is not valid YAML \\({why}"):
        load_config(path)


def test_map_refuses_a_config_with_a_duplicate_key_in_one_sentence(tmp_path, kitti_copy):
    path = tmp_path / "dup.yaml"
    path.write_text("train:\n  seed: 1\n  seed: 2\n")
    err = _cli("map", str(kitti_copy), "--config", str(path), "--out", str(tmp_path / "run"))
    assert "dup.yaml: is not valid YAML (the key 'seed' appears twice" in err


# ---- KITTI sequence files ------------------------------------------------------------------
def _seq(root: Path) -> Path:
    return root / "sequences" / "00"


def test_a_pose_a_1e30_m_away_is_refused_by_info_and_map(kitti_copy, tmp_path):
    poses = _seq(kitti_copy) / "poses.txt"
    lines = poses.read_text().splitlines()
    lines[1] = "1 0 0 1e30 0 1 0 0 0 0 1 0"
    poses.write_text("\n".join(lines) + "\n")
    for cmd in (["info", str(kitti_copy)], ["map", str(kitti_copy), "--out", str(tmp_path / "r")]):
        err = _cli(*cmd)
        assert "poses.txt: the pose of scan 1 is 1e+30 m from the origin" in err, err


def test_a_scan_bin_that_is_a_folder(kitti_copy):
    scan = _seq(kitti_copy) / "velodyne" / "000001.bin"
    scan.unlink()
    scan.mkdir()
    err = _cli("info", str(kitti_copy))
    assert "000001.bin: is not a file" in err, err


@pytest.mark.parametrize("tr", ["5 0 0 0 0 5 0 0 0 0 5 0", "1 0 0 0 0 1 0 0 0 0 -1 0",
                                "1 0.5 0 0 0 1 0 0 0 0 1 0"])
def test_a_calib_whose_tr_is_not_rigid(kitti_copy, tr):
    calib = _seq(kitti_copy) / "calib.txt"
    lines = [f"Tr: {tr}" if ln.startswith("Tr:") else ln
             for ln in calib.read_text().splitlines()]
    calib.write_text("\n".join(lines) + "\n")
    err = _cli("info", str(kitti_copy))
    assert "calib.txt: Tr's rotation part is not a rotation" in err, err


# ---- checkpoint fields on --resume ---------------------------------------------------------
def _from_start(s: dict) -> None:
    s["next_keyframe"], s["final_done"] = 0, 0


CHECKPOINT_EDITS = {
    "next_keyframe past the stream": (lambda s: s.update(next_keyframe=10**9),
                                      "next_keyframe 1000000000"),
    "next_keyframe a text": (lambda s: s.update(next_keyframe="3"), "next_keyframe '3'"),
    "next_keyframe a fraction": (lambda s: s.update(next_keyframe=1.5), "next_keyframe 1.5"),
    "final_done negative": (lambda s: s.update(final_done=-1), "is a damaged panomap checkpoint"),
    "stats a text": (lambda s: s["stats"].update(iterations="x"), "training counters"),
    "labels past the classes": (
        lambda s: (_from_start(s), s["memory"].update(label=np.full_like(s["memory"]["label"],
                                                                         200))),
        "labels outside the model's 20 classes"),
    "Adam moment of another shape": (
        lambda s: (_from_start(s), s["optimizer"]["state"][0].update(exp_avg=torch.zeros(2))),
        "optimiser state 'exp_avg' does not fit"),
    "learning rate a text": (
        lambda s: (_from_start(s), s["optimizer"]["param_groups"][0].update(lr="x")),
        "learning rate 'x'"),
    "weights of another dtype": (
        lambda s: s["model"].update({k: v.to(torch.int64) for k, v in s["model"].items()}),
        "is torch.int64, not torch.float32"),
}


@pytest.mark.parametrize("edit", CHECKPOINT_EDITS, ids=list(CHECKPOINT_EDITS))
def test_a_crafted_checkpoint_on_resume_is_one_sentence(street_run, tmp_path, edit):
    from panomap.run import Run
    from panomap.scene.trainer import Trainer

    change, why = CHECKPOINT_EDITS[edit]
    run = tmp_path / "run"
    shutil.copytree(street_run, run)
    state = copy.deepcopy(load_state(run / CHECKPOINT_NAME))
    change(state)
    save_state(state, run / CHECKPOINT_NAME)
    trainer = Trainer(Run.open(run).config, StreetDataset(num_scans=2, beams=8, azimuths=90),
                      run, torch.device("cpu"))
    with pytest.raises(DataError, match=f"{CHECKPOINT_NAME}: .*{why}") as err:
        trainer.load_checkpoint(run / CHECKPOINT_NAME, force=True)
    assert "\n" not in str(err.value)
    assert trainer.next_keyframe == 0 and trainer.stats["iterations"] == 0  # nothing replaced

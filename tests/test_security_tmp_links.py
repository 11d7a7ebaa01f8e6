"""A shared run folder must not make panomap write outside it: links planted at every temp name
a writer ever used, at the final names, or anywhere inside the folder leave their targets
byte-identical."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import mapped_street

from panomap.errors import DataError
from panomap.io.atomic import atomic_write, atomic_write_text, open_new
from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME, load_state

PANOMAP = [sys.executable, "-m", "panomap.cli"]
VICTIM_TEXT = b"echo the victim's own text\n"


def _temp_names(path: Path) -> list[Path]:
    """Every temp name a writer of ``path`` could be guessed to use: the fixed ones panomap used
    before (``x.tmp``, ``x.tmp.ply``, ``.x.tmp``) and a private folder's, for this PID."""
    names = [f"{path.name}.tmp", f"{path.name}.tmp{path.suffix}", f".{path.name}.tmp",
             f".{path.name}.{os.getpid()}.tmp"]
    return [path.with_name(n) for n in names]


def _plant(paths: list[Path], victim: Path) -> list[Path]:
    planted = []
    for target in paths:
        for link in _temp_names(target):
            if not link.exists() and not link.is_symlink():
                link.parent.mkdir(parents=True, exist_ok=True)
                link.symlink_to(victim)
                planted.append(link)
    return planted


@pytest.mark.parametrize("same_name", [False, True])
def test_a_link_at_any_temp_name_is_never_followed(tmp_path, same_name):
    victim = tmp_path / "victim"
    victim.write_bytes(VICTIM_TEXT)
    out = tmp_path / "run" / "scene.ply"
    planted = _plant([out], victim)
    atomic_write(out, lambda tmp: tmp.write_bytes(b"new"), suffix=".ply", same_name=same_name)
    assert out.read_bytes() == b"new" and not out.is_symlink()
    assert victim.read_bytes() == VICTIM_TEXT
    assert all(p.is_symlink() for p in planted)  # left alone: neither followed nor removed
    leftovers = [p for p in out.parent.iterdir() if p not in planted and p != out]
    assert leftovers == []  # the private temp folder is gone


def test_a_final_name_that_is_a_link_is_refused_and_its_target_kept(tmp_path):
    victim = tmp_path / "victim"
    victim.write_bytes(VICTIM_TEXT)
    out = tmp_path / "run.json"
    out.symlink_to(victim)
    with pytest.raises(DataError, match="run.json: is a link to .*victim"):
        atomic_write_text(out, "{}")
    assert victim.read_bytes() == VICTIM_TEXT and out.is_symlink()


def test_a_scratch_body_file_replaces_a_planted_link_instead_of_following_it(tmp_path):
    victim = tmp_path / "victim"
    victim.write_bytes(VICTIM_TEXT)
    body = tmp_path / "points.ply.body"
    body.symlink_to(victim)
    with open_new(body) as fh:
        fh.write(b"body")
    assert body.read_bytes() == b"body" and not body.is_symlink()
    assert victim.read_bytes() == VICTIM_TEXT


def test_a_killed_writers_temp_folder_is_removed_by_the_next_write(tmp_path):
    out = tmp_path / "metrics.json"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / f".metrics.json.{dead}.abc123.tmp"
    stale.mkdir()
    (stale / "metrics.json").write_text("half")
    atomic_write_text(out, "{}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


@pytest.fixture(scope="module")
def mapped(tmp_path_factory) -> tuple[Path, Path]:
    """(data, run): a tiny street mapped and meshed with 2 + 2 iterations."""
    return mapped_street(tmp_path_factory.mktemp("tmp_links"))


def _outputs(run: Path) -> list[Path]:
    """Every file a stage writes into the run, present or not yet."""
    names = ["config.yaml", "run.json", CHECKPOINT_NAME, SCENE_MODEL_NAME, "map_summary.json",
             "loss.json", "loss.png", "metrics.json", "mesh/scene.ply", "mesh/panoptic.ply",
             "instances/instances.json", "view.html"]
    return [run / n for n in names]


@pytest.mark.parametrize("stage", ["mesh", "map --resume", "view --export", "convert-legacy"])
def test_a_run_folder_with_links_at_every_temp_name_leaves_the_target_untouched(
        mapped, tmp_path, stage):
    data, src = mapped
    run = tmp_path / "run"
    shutil.copytree(src, run)
    victim = tmp_path / "victim"
    victim.write_bytes(VICTIM_TEXT)
    if stage == "convert-legacy":  # an old, untrusted folder: the pickle files beside
        for new, old in ((CHECKPOINT_NAME, "checkpoint.pt"), (SCENE_MODEL_NAME, "scene_model.pt")):
            blob = load_state(run / new)
            blob["format"] = 1
            torch.save(blob, run / old)
            (run / new).unlink()
    planted = _plant(_outputs(run), victim)
    argv = {"mesh": ["mesh", str(run), "-q"],
            "map --resume": ["map", str(data), "--out", str(run), "--resume", "--force", "-q"],
            "view --export": ["view", str(run), "--export", str(run / "view.html")],
            "convert-legacy": ["convert-legacy", str(run)]}[stage]
    res = subprocess.run([*PANOMAP, *argv], capture_output=True, text=True)
    assert victim.read_bytes() == VICTIM_TEXT
    # The planted links are links inside the run folder, which panomap refuses in one sentence.
    assert res.returncode == 2, res.stderr
    assert "is a link to" in res.stderr and "Traceback" not in res.stderr
    for link in planted:  # now remove them: the stage runs and still never touches the target
        link.unlink()
    res = subprocess.run([*PANOMAP, *argv], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert victim.read_bytes() == VICTIM_TEXT


def test_a_link_anywhere_in_the_run_is_refused_even_where_no_stage_writes(mapped, tmp_path):
    _, src = mapped
    run = tmp_path / "run"
    shutil.copytree(src, run)
    (run / "notes").mkdir()
    (run / "notes" / "x").symlink_to(Path.home())
    res = subprocess.run([*PANOMAP, "mesh", str(run), "-q"], capture_output=True, text=True)
    assert res.returncode == 2 and "notes/x: is a link to" in res.stderr, res.stderr


def test_instances_with_links_at_its_temp_names_leaves_the_target_untouched(viewer_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(viewer_run, run)
    victim = tmp_path / "victim"
    victim.write_bytes(VICTIM_TEXT)
    outputs = [run / "instances", run / "mesh" / "panoptic.ply", run / "instances.json",
               *sorted((run / "instances").rglob("*"))]
    planted = _plant(outputs, victim)
    argv = [*PANOMAP, "instances", str(run), "--set", "instance.fit_iterations=4", "-q"]
    res = subprocess.run(argv, capture_output=True, text=True)
    assert res.returncode == 2 and "is a link to" in res.stderr, res.stderr
    assert victim.read_bytes() == VICTIM_TEXT
    for link in planted:
        link.unlink()
    res = subprocess.run(argv, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert victim.read_bytes() == VICTIM_TEXT

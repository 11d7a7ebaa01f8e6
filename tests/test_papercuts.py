"""Issue 30's first-hour papercuts: Ctrl-C of `map` checkpoints and says how to go on (and the
resume ends with the bytes of an uninterrupted run), a refused `map` leaves no half-made run
folder, and `--resume` on a finished run says so instead of replaying it."""

from __future__ import annotations

import filecmp
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import small_config, write_street

from panomap.config import dump_config
from panomap.scene.checkpoint import CHECKPOINT_NAME, SCENE_MODEL_NAME, load_state

PANOMAP = [sys.executable, "-m", "panomap.cli"]
KEYFRAMES = 6


@pytest.fixture(scope="module")
def street(tmp_path_factory) -> tuple[Path, Path, Path]:
    """(data, config, reference run): the street mapped once without interruption."""
    tmp = tmp_path_factory.mktemp("papercuts")
    data = write_street(tmp / "data", num_scans=KEYFRAMES, beams=8, azimuths=90)
    cfg = small_config(iterations=4, final=60)
    cfg.train.checkpoint_every_keyframes = 2
    dump_config(cfg, tmp / "street.yaml")
    ref = tmp / "reference"
    res = subprocess.run([*PANOMAP, "map", str(data), "--config", str(tmp / "street.yaml"),
                          "--out", str(ref), "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return data, tmp / "street.yaml", ref


def _position(run: Path) -> tuple[int, int] | None:
    try:
        state = load_state(run / CHECKPOINT_NAME)
    except Exception:  # not written yet, or being replaced this instant
        return None
    return state["next_keyframe"], state["final_done"]


@pytest.mark.parametrize("phase", ["keyframes", "final pass"])
def test_ctrl_c_checkpoints_says_how_to_resume_and_the_resume_matches(street, tmp_path, phase):
    data, cfg, ref = street
    run = tmp_path / "run"
    proc = subprocess.Popen([*PANOMAP, "map", str(data), "--config", str(cfg), "--out",
                             str(run), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    # The first periodic checkpoint (keyframes), or one of the final pass.
    want = (lambda p: p[0] >= 2) if phase == "keyframes" else (lambda p: p[0] == KEYFRAMES)
    deadline = time.monotonic() + 300
    while (pos := _position(run)) is None or not want(pos):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    err = " ".join(err.split())
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    hint = re.search(r"continue with `(panomap map .* --resume)`", err)
    assert hint and f"{run}: interrupted " in err, err
    nk, done = _position(run)
    if phase == "keyframes":
        assert f"after keyframe {nk} of {KEYFRAMES}" in err and nk < KEYFRAMES, err
    else:
        assert f"at final-pass iteration {done} of 60" in err and 0 < done < 60, err
    # Nothing trained was lost: the checkpoint holds every step the loss history recorded.
    import json

    steps = len(json.loads((run / "loss.json").read_text())["iteration"])
    assert load_state(run / CHECKPOINT_NAME)["stats"]["iterations"] == steps
    words = hint.group(1).split()
    assert words[:2] == ["panomap", "map"]
    res = subprocess.run([*PANOMAP, *words[1:], "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert filecmp.cmp(run / SCENE_MODEL_NAME, ref / SCENE_MODEL_NAME, shallow=False)


def test_resume_of_a_finished_run_says_so_and_writes_nothing(street, tmp_path):
    import shutil

    data, _, ref = street
    run = tmp_path / "run"
    shutil.copytree(ref, run)
    # run.json is rewritten as it was (the data's record); nothing trained is written again.
    trained = (CHECKPOINT_NAME, SCENE_MODEL_NAME, "map_summary.json", "loss.json")

    def files() -> dict:
        return {p.name: (p.read_bytes(), p.stat().st_mtime_ns if p.name in trained else 0)
                for p in run.iterdir() if p.is_file() and p.name != ".panomap.lock"}

    before = files()
    res = subprocess.run([*PANOMAP, "map", str(data), "--out", str(run), "--resume"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "already complete" in " ".join(res.stdout.split()), res.stdout
    assert files() == before


@pytest.mark.parametrize("extra", [["--odometry", "kissicp"], ["--resume"],
                                   ["--set", "train.seed=x"]])
def test_a_refused_map_leaves_no_run_folder_behind(street, tmp_path, extra):
    data, cfg, _ = street
    run = tmp_path / "new_run"
    argv = ["map", str(data), "--out", str(run), *extra]
    if "--resume" not in extra:
        argv += ["--config", str(cfg)]
    res = subprocess.run([*PANOMAP, *argv, "-q"], capture_output=True, text=True)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert not run.exists(), sorted(p.name for p in run.iterdir())
    if extra[0] == "--odometry":  # the corrected command then runs
        res = subprocess.run([*PANOMAP, "map", str(data), "--out", str(run), "--config",
                              str(cfg), "--max-scans", "2", "-q"], capture_output=True,
                             text=True)
        assert res.returncode == 0, res.stderr

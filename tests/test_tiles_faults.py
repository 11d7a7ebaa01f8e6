"""Faults in a tiled map: a Ray worker killed mid-tile is retried, a job killed with -9 resumes
without retraining its finished tiles, and --workers without Ray is one sentence."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import BORDER_TILES, cli, tiled_config

from panomap.tiles.index import read_index
from panomap.tiles.train import TileJob, train_tile

PANOMAP = [sys.executable, "-m", "panomap.cli"]


def die_once_mid_tile(job: TileJob) -> dict:
    """Train the tile, but the first attempt at x0_y0 SIGKILLs its own worker process as soon as
    the trainer has checkpointed a keyframe (the marker file remembers the attempt)."""
    marker = Path(job.tile_dir) / "killed_once"
    Path(job.tile_dir).mkdir(parents=True, exist_ok=True)
    (Path(job.tile_dir) / "worker_nice").write_text(str(os.nice(0)))
    if job.tid == "x0_y0" and not marker.exists():
        Path(job.tile_dir).mkdir(parents=True, exist_ok=True)
        marker.touch()

        def kill_when_checkpointed() -> None:
            while not (Path(job.tile_dir) / "checkpoint.safetensors").exists():
                time.sleep(0.02)
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=kill_when_checkpointed, daemon=True).start()
    return train_tile(job)


def test_a_ray_worker_killed_mid_tile_is_retried(tiny_city, tmp_path):
    ray = pytest.importorskip("ray", reason="the ray extra is part of make setup")
    from panomap.config import load_config
    from panomap.tiles.runner import map_tiled

    # Ray ships the task function by reference unless told otherwise; this module is not
    # importable in the workers, so send it by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cfg = load_config(tiled_config(tmp_path / "fast.yaml", train={"final_iterations": 20}))
    cfg.tiles.size_m, cfg.tiles.max_retries = 40.0, 2
    run = tmp_path / "run"
    run.mkdir()
    s = map_tiled(cfg, tiny_city, run, "cpu", workers=2, progress=False,
                  train_fn=die_once_mid_tile)
    index = read_index(run)
    assert (run / "tiles" / "x0_y0" / "killed_once").is_file()
    assert all(index.tiles[t].done for t in BORDER_TILES)
    assert s["tiles_trained"] == 2 and s["workers"] == 2
    # The retry picked the tile up from the checkpoint the killed worker left behind.
    assert s["per_tile"]["x0_y0"]["resumed_at_keyframe"] >= 1
    assert s["per_tile"]["x-1_y0"]["resumed_at_keyframe"] == 0
    # Ray's default would start the workers 15 nice levels below this process.
    for t in BORDER_TILES:
        assert int((run / "tiles" / t / "worker_nice").read_text()) == os.nice(0)


def test_a_job_killed_with_sigkill_resumes_without_retraining_finished_tiles(tiny_city, tmp_path):
    cfg = tiled_config(tmp_path / "fast.yaml", train={"final_iterations": 40})
    run, store = tmp_path / "run", tmp_path / "store"  # tile folders in a storage path
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([*PANOMAP, "map", str(tiny_city), "--config", str(cfg), "--tiles",
                             "40", "--out", str(run), "--storage", str(store), "-q"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first_done = store / BORDER_TILES[0] / "tile.json"  # tiles train in id order here
    while not first_done.exists() and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the job ended before it could be killed; make it longer"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    model = store / BORDER_TILES[0] / "scene_model.safetensors"
    stamp = model.stat().st_mtime_ns
    assert not read_index(run).tiles[BORDER_TILES[1]].done
    cli("map", tiny_city, "--out", run, "--resume", "-q")
    s = json.loads((run / "map_summary.json").read_text())
    assert s["tiles_trained"] == 1 and s["tiles_skipped_done"] == 1
    assert list(s["per_tile"]) == [BORDER_TILES[1]]
    assert model.stat().st_mtime_ns == stamp  # the finished tile was not touched
    assert all(read_index(run).tiles[t].done for t in BORDER_TILES)
    assert not (run / "tiles").exists()
    assert (store / BORDER_TILES[1] / "scene_model.safetensors").is_file()


def test_workers_without_ray_is_one_sentence_naming_the_extra(tmp_path, monkeypatch, capsys):
    from panomap.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(SystemExit) as exit_:
        main(["map", str(tmp_path), "--tiles", "40", "--workers", "2", "--out",
              str(tmp_path / "run")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "panomap[ray]" in err and err.count(".") <= 3 and "Traceback" not in err
    assert len(err.splitlines()) <= 2  # one sentence (rich may wrap it)
    assert not (tmp_path / "run").exists()  # refused before any work


def test_ray_gets_the_longest_tiles_first():
    from panomap.tiles.ray_runner import submission_order

    def job(tid: str, n: int) -> TileJob:
        return TileJob(tid=tid, config={}, data_root="", sequence="00", dataloader=None,
                       keyframes=tuple(range(n)), box_min_m=(0, 0, 0), box_max_m=(1, 1, 1),
                       tile_dir="", device="cpu")

    jobs = [job("a", 20), job("b", 34), job("c", 5), job("d", 28)]
    assert [j.tid for j in submission_order(jobs)] == ["b", "d", "a", "c"]

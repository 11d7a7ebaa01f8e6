"""A tiled map from start to end: survey, train the tiles that have new keyframes, index them.

One process trains one tile at a time, so the memory of a map of any size is that of its largest
tile (its model plus a replay memory capped at ``sampling.replay_max_points``): a finished tile
lives only on disk. With ``workers`` the tiles are Ray tasks instead (see
:mod:`panomap.tiles.ray_runner`). Every finished tile is recorded in ``RUN/tiles.json`` at once,
so a job killed at any moment continues with ``--resume`` and never retrains a finished tile;
a tile that was cut off mid-way continues from its own checkpoint.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from pathlib import Path

from panomap.config import Config
from panomap.errors import ConfigError
from panomap.io import open_dataset
from panomap.scene.checkpoint import SCENE_MODEL_NAME
from panomap.scene.preprocess import keyframe_indices
from panomap.tiles.index import (
    TileIndex,
    is_tiled_run,
    read_index,
    read_tile_done,
    write_index,
)
from panomap.tiles.survey import freeze_box, survey
from panomap.tiles.train import TileJob, train_tile


def new_index(cfg: Config, data: Path, sequence: str, dataloader: str | None,
              storage: Path | None) -> TileIndex:
    t = cfg.tiles
    if t.size_m is None:
        raise ConfigError("a tiled map needs tiles.size_m (--tiles SIZE_M).")
    return TileIndex(
        grid={"size_m": t.size_m, "overlap_m": t.overlap_m, "origin_m": list(t.origin_m)},
        data={"root": str(Path(data).resolve()), "sequence": sequence, "dataloader": dataloader},
        storage=str(Path(storage).resolve()) if storage is not None else "tiles",
    )


def reconcile(index: TileIndex, run_dir: Path) -> None:
    """Take finished tiles from their own markers: the job may have died after a tile finished
    and before the index was rewritten."""
    for tid, e in index.tiles.items():
        done = read_tile_done(index.tile_dir(run_dir, tid))
        model = index.tile_dir(run_dir, tid) / SCENE_MODEL_NAME
        if done is not None and model.is_file() and e.box_min_m is not None:
            e.trained_keyframes = min(int(done.get("keyframes_seen", 0)), len(e.keyframes))


def make_jobs(index: TileIndex, run_dir: Path, cfg: Config, device: str) -> list[TileJob]:
    grid, cfg_dict = index.tile_grid(), cfg.model_dump(mode="json")
    jobs = []
    for tid in index.pending(cfg.tiles.min_points):
        e = index.tiles[tid]
        freeze_box(e, grid, tid, cfg.tiles.z_margin_m)
        jobs.append(TileJob(
            tid=tid, config=cfg_dict, data_root=index.data["root"],
            sequence=index.data["sequence"], dataloader=index.data["dataloader"],
            keyframes=tuple(e.keyframes), box_min_m=e.box_min_m, box_max_m=e.box_max_m,
            tile_dir=str(index.tile_dir(run_dir, tid)), device=device))
    return jobs


def map_tiled(
    cfg: Config, data: Path, run_dir: Path, device: str, sequence: str = "00",
    dataloader: str | None = None, resume: bool = False, workers: int | None = None,
    ray_address: str | None = None, storage: Path | None = None, progress: bool = True,
    train_fn: Callable[[TileJob], dict] = train_tile,
) -> dict:
    """Map ``data`` into the tiled run ``run_dir``; returns the summary (also map_summary.json).

    ``resume`` continues the run's own index; keyframes that the data holds beyond those already
    surveyed (the drive went on, or a larger ``data.max_scans``) update their tiles.
    """
    t0 = time.perf_counter()
    run_dir = Path(run_dir)
    if resume and is_tiled_run(run_dir):
        index = read_index(run_dir)
        dataloader = index.data["dataloader"]
        sequence = index.data["sequence"]
        reconcile(index, run_dir)
    else:
        index = new_index(cfg, data, sequence, dataloader, storage)
    dataset = open_dataset(Path(index.data["root"]), sequence=sequence, dataloader=dataloader)
    kf = keyframe_indices(len(dataset), cfg.sampling.keyframe_every, cfg.data.max_scans)
    new = survey(index, dataset, kf, cfg, progress)
    jobs = make_jobs(index, run_dir, cfg, device)
    write_index(run_dir, index)
    trained: list[dict] = []

    def on_done(job: TileJob, summary: dict) -> None:
        e = index.tiles[job.tid]
        e.trained_keyframes = int(summary["keyframes_seen"])
        e.attempts += 1
        write_index(run_dir, index)
        trained.append(summary)

    if workers is None:
        from tqdm import tqdm

        for job in tqdm(jobs, desc="tiles", unit="tile", disable=not progress,
                        dynamic_ncols=True):
            on_done(job, train_fn(job))
            gc.collect()  # the tile's trainer is gone; hand its arrays back before the next
    else:
        from panomap.tiles.ray_runner import run_on_ray

        run_on_ray(jobs, workers, on_done, ray_address, cfg.tiles.max_retries, train_fn,
                   progress)
    return run_summary(index, trained, new, time.perf_counter() - t0, workers,
                       cfg.tiles.min_points)


def run_summary(index: TileIndex, trained: list[dict], new_keyframes: int, wall_s: float,
                workers: int | None, min_points: int) -> dict:
    tot = {k: sum(s[k] for s in trained) for k in ("iterations", "train_s", "replay_points",
                                                  "replay_bytes")}
    live = [t for t, e in index.tiles.items() if e.core_points >= min_points]
    return {
        "tiles": len(live),
        "tiles_trained": len(trained),
        "tiles_skipped_done": len(live) - len(trained),
        "tiles_too_thin": len(index.tiles) - len(live),
        "keyframes": len(index.surveyed),
        "keyframes_new": new_keyframes,
        "tile_keyframes": sum(len(index.tiles[t].keyframes) for t in live),
        "workers": workers or 0,
        "wall_s": wall_s,
        "per_tile": {s["tile"]: {k: s[k] for k in ("keyframes_seen", "iterations", "train_s",
                                                     "resumed_at_keyframe", "model_bytes",
                                                     "replay_points")} for s in trained},
        **tot,
        "model_bytes": sum(s["model_bytes"] for s in trained),
    }

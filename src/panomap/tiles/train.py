"""Train one tile: the ordinary :class:`~panomap.scene.trainer.Trainer` on a view of the drive.

A tile is a scene model of whatever kind the run's ``model`` section selects, normalised to the
tile's box, trained on the keyframes that see it (in stream order, so the replay rules are the
untiled ones) and cropped to the box by the trainer's own out-of-bounds filter. Everything a job
needs is in :class:`TileJob` (plain values), so the same function runs in this process or as a
Ray task on another machine that sees the same files.

A tile folder holds the trainer's ``checkpoint.safetensors`` and ``scene_model.safetensors``
and, last, ``tile.json``
(how many keyframes the exported model has seen). A job started on a folder with a checkpoint
continues from it: a retried Ray task resumes mid-tile, and keyframes that arrived later for a
finished tile update its model with the same replay memory, then consolidate once more.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panomap.config import Config, config_from_dict
from panomap.io.base import Dataset, Scan
from panomap.tiles.index import TILE_DONE_NAME


@dataclass(frozen=True)
class TileJob:
    tid: str
    config: dict  # the run's full config (model_dump(mode="json"))
    data_root: str
    sequence: str
    dataloader: str | None
    keyframes: tuple[int, ...]  # scan indices
    box_min_m: tuple[float, float, float]
    box_max_m: tuple[float, float, float]
    tile_dir: str
    device: str


class TileScans:
    """The keyframe scans of one tile as a :class:`~panomap.io.base.Dataset` of its own."""

    def __init__(self, base: Dataset, scan_indices: tuple[int, ...]):
        self.base, self.scan_indices = base, list(scan_indices)
        self.name = base.name

    def __len__(self) -> int:
        return len(self.scan_indices)

    def __getitem__(self, k: int) -> Scan:
        return self.base[self.scan_indices[k]]  # keeps the scan's own index

    @property
    def poses(self) -> np.ndarray:
        return self.base.poses[self.scan_indices]

    @property
    def root(self) -> Path:
        return self.base.root

    def num_labelled(self) -> int:
        return self.base.num_labelled()


def tile_config(run_cfg: Config, box_min_m, box_max_m) -> Config:
    """The run's config for one tile: its box as the scene bounds; every scan of the view is a
    keyframe (the run chose them), and the view is never cut short again."""
    data = run_cfg.model_dump(mode="json")
    data["scene"] = {"bounds_min_m": list(box_min_m), "bounds_max_m": list(box_max_m)}
    data["sampling"]["keyframe_every"] = 1
    data["data"]["max_scans"] = None
    data["tiles"]["size_m"] = None
    return config_from_dict(data, "tile config")


def train_tile(job: TileJob, progress: bool = False) -> dict:
    """Train (or continue, or update) one tile; returns its summary (also in ``tile.json``)."""
    import torch

    from panomap.io import open_dataset
    from panomap.io.atomic import atomic_write_text
    from panomap.scene.checkpoint import CHECKPOINT_NAME
    from panomap.scene.trainer import Trainer

    run_cfg = config_from_dict(job.config, "run config")
    cfg = tile_config(run_cfg, job.box_min_m, job.box_max_m)
    tile_dir = Path(job.tile_dir)
    tile_dir.mkdir(parents=True, exist_ok=True)
    dataset = TileScans(open_dataset(Path(job.data_root), sequence=job.sequence,
                                     dataloader=job.dataloader), job.keyframes)
    trainer = Trainer(cfg, dataset, tile_dir, torch.device(job.device))
    resumed_at = 0
    if (tile_dir / CHECKPOINT_NAME).is_file():
        trainer.load_checkpoint(tile_dir / CHECKPOINT_NAME)
        resumed_at = trainer.next_keyframe
        if resumed_at < len(dataset) and trainer.final_done >= cfg.train.final_iterations:
            trainer.final_done = 0  # new keyframes for a finished tile: consolidate again
    summary = trainer.run(progress=progress)
    summary.update(tile=job.tid, keyframes_seen=len(dataset), resumed_at_keyframe=resumed_at,
                   pid=os.getpid())
    atomic_write_text(tile_dir / TILE_DONE_NAME, json.dumps(summary, indent=1, default=float))
    return summary

"""``map --odometry kiss-icp``: estimate the poses into the run folder, then map with them.

The trajectory goes to RUN/poses_kitti.txt and RUN/poses_tum.txt, and the map is trained on the
poses as read back from RUN/poses_kitti.txt, which is what every later stage reads (run.json
records ``"poses": "kiss-icp"``; see :meth:`panomap.run.Run.dataset`). A resumed run whose folder
already holds the trajectory reuses it, so resuming never re-estimates (and so never
moves) the poses the checkpoint was trained on. When the data carry poses of their own, the
estimate starts at their first pose (KISS-ICP's own first pose is the identity), which puts the
map in the data's world frame and lets it be scored against that frame's ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.config import Config
from panomap.errors import DataError, PanomapError
from panomap.odometry.kiss import estimate_poses, read_trajectory, write_trajectory
from panomap.odometry.scans import PosedScans, open_unposed

METHODS = ("kiss-icp",)


def first_pose(data: Path, sequence: str, dataloader: str | None, options: dict) -> np.ndarray:
    """The data's own first pose, or the identity when they have none."""
    from panomap.io import open_dataset

    try:
        return open_dataset(data, sequence=sequence, dataloader=dataloader, **options).poses[0]
    except PanomapError:  # no poses (the usual case here): the unposed reader says what is wrong
        return np.eye(4)


def odometry_dataset(run_dir: Path, data: Path, cfg: Config, method: str = "kiss-icp",
                     sequence: str = "00", dataloader: str | None = None,
                     options: dict | None = None, progress: bool = True,
                     reuse: bool = False) -> PosedScans:
    """The scans of ``data`` posed by ``method``, the trajectory written to ``run_dir``; with
    ``reuse`` (a resumed run) the trajectory already there is read instead of estimated."""
    if method not in METHODS:
        from panomap.errors import ConfigError

        raise ConfigError(f"--odometry {method}: unknown; choose {', '.join(METHODS)}.")
    options = options or {}
    scans = open_unposed(Path(data), sequence, dataloader, **options)
    count = len(scans) if cfg.data.max_scans is None else min(cfg.data.max_scans, len(scans))
    from panomap.run import Run

    kitti = Run(run_dir).poses_kitti
    if reuse and kitti.is_file():
        poses = read_trajectory(run_dir)
        if len(poses) != count:
            raise DataError(f"{kitti}: holds {len(poses)} poses for the {count} scans mapped; "
                            "remove it to estimate them again.")
        return PosedScans(scans, poses)
    anchor = first_pose(Path(data), sequence, dataloader, options)
    poses = anchor @ estimate_poses(scans, cfg.odometry, count, progress)
    write_trajectory(run_dir, poses, getattr(scans, "times", None))
    # The poses as the file holds them (10 digits), the very bits later stages will read.
    return PosedScans(scans, read_trajectory(run_dir))

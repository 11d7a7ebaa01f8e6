"""``map --odometry kiss-icp``: estimate the poses into the run folder, then map with them.

The trajectory goes to RUN/poses_kitti.txt and RUN/poses_tum.txt, its per-scan quality,
warnings and (when the data carry poses) ATE / RPE to RUN/odometry_quality.json and its plot to
RUN/odometry.png, and the map is
trained on the poses as read back from RUN/poses_kitti.txt, which is what every later stage
reads (run.json records ``"poses": "kiss-icp"``; see :meth:`panomap.run.Run.dataset`). A resumed
run whose folder already holds the trajectory reuses it, so resuming never re-estimates (and so
never moves) the poses the checkpoint was trained on. When the data carry poses of their own, the
estimate starts at their first pose (KISS-ICP's own first pose is the identity), which puts the
map in the data's world frame and lets it be scored against that frame's ground truth.

:mod:`panomap.odometry` turns scans into poses; this module owns where a run keeps them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from panomap.errors import ConfigError, DataError, PanomapError
from panomap.io import open_dataset
from panomap.io.poses import orthonormal_poses, read_kitti_poses, write_kitti_poses, write_tum_poses
from panomap.odometry.kiss import SCAN_PERIOD_S, estimate_poses
from panomap.odometry.metrics import reference_errors
from panomap.odometry.quality import quality_report
from panomap.odometry.scans import PosedScans
from panomap.viz.trajectory import plot_trajectory

if TYPE_CHECKING:
    from panomap.run.folder import RunFolder

METHODS = ("kiss-icp",)


def write_trajectory(folder: RunFolder, poses: np.ndarray,
                     times: np.ndarray | None) -> list[Path]:
    """``poses_kitti.txt`` (3x4 rows) and ``poses_tum.txt`` (t x y z qx qy qz qw) in the run."""
    t = times[: len(poses)] if times is not None else np.arange(len(poses)) * SCAN_PERIOD_S
    write_kitti_poses(folder.poses_kitti, poses)
    write_tum_poses(folder.poses_tum, t, poses)
    return [folder.poses_kitti, folder.poses_tum]


def read_trajectory(folder: RunFolder) -> np.ndarray:
    """The poses a run's map used after ``map --odometry``: RUN/poses_kitti.txt as every text-pose
    reader reads a KITTI file (rotations made orthonormal). Training reads them back this way
    too, so the map, a resume and every later stage use the same bits."""
    path = folder.poses_kitti
    if not path.is_file():
        raise DataError(f"{path}: does not exist, though the run's run.json says its map used "
                        "estimated poses; map the run again with --odometry kiss-icp.")
    return orthonormal_poses(read_kitti_poses(path), path)[0]


def reference_poses(data: Path, sequence: str = "00", dataloader: str | None = None,
                    options: dict | None = None) -> np.ndarray | None:
    """The data's own poses (a reference trajectory: the simulator's, a dataset's poses.txt),
    or None when they have none."""
    try:
        poses = open_dataset(data, sequence=sequence, dataloader=dataloader,
                             **(options or {})).poses
    except PanomapError:  # no poses (the usual case here): the unposed reader says what is wrong
        return None
    # Poses that never move are a reader's placeholder, not a trajectory to be scored against.
    return None if np.allclose(poses, poses[:1]) else poses


def quality_and_reference(steps: list, cfg, poses: np.ndarray,
                          reference: np.ndarray | None) -> dict:
    """RUN/odometry_quality.json: the per-scan quality, its warnings and, when the data carry a
    reference trajectory, ATE and RPE against it (evo's conventions)."""
    report = {"method": "kiss-icp", **quality_report(steps, cfg.odometry)}
    if reference is not None and len(reference) >= len(poses):
        report["reference"] = reference_errors(poses, reference[: len(poses)])
    return report


def odometry_dataset(folder: RunFolder, data: Path, method: str = "kiss-icp",
                     sequence: str = "00", dataloader: str | None = None,
                     options: dict | None = None, progress: bool = True,
                     reuse: bool = False) -> PosedScans:
    """The scans of ``data`` posed by ``method``, the trajectory written to the run folder (its
    config's odometry section and ``data.max_scans`` apply); with ``reuse`` (a resumed run) the
    trajectory already there is read instead of estimated."""
    if method not in METHODS:
        raise ConfigError(f"--odometry {method}: unknown; choose {', '.join(METHODS)}.")
    cfg = folder.config
    options = options or {}
    scans = open_dataset(Path(data), sequence, dataloader, require_poses=False, **options)
    count = len(scans) if cfg.data.max_scans is None else min(cfg.data.max_scans, len(scans))
    if reuse and folder.poses_kitti.is_file():
        poses = read_trajectory(folder)
        if len(poses) != count:
            raise DataError(f"{folder.poses_kitti}: holds {len(poses)} poses for the {count} "
                            "scans mapped; remove it to estimate them again.")
        return PosedScans(scans, poses)
    reference = reference_poses(Path(data), sequence, dataloader, options)
    anchor = reference[0] if reference is not None else np.eye(4)
    steps: list = []
    poses = anchor @ estimate_poses(scans, cfg.odometry, count, progress, quality=steps)
    write_trajectory(folder, poses, getattr(scans, "times", None))
    report = quality_and_reference(steps, cfg, poses, reference)
    folder.write_json(folder.odometry_quality, report)
    ref = report.get("reference")
    plot_trajectory(poses, folder.odometry_png,
                    reference[: len(poses)] if ref is not None else None,
                    ref["reference_from_estimate"] if ref is not None else None,
                    tuple(report["flagged_scans"]),
                    f"{method}: {folder.root.name}")
    # The poses as the file holds them (10 digits), the very bits later stages will read.
    return PosedScans(scans, read_trajectory(folder))


def map_alignment(folder: RunFolder) -> dict | None:
    """How ``eval`` puts a map made on estimated poses into the ground truth's frame: the SE(3)
    Umeyama fit of the trajectory to the data's own poses (RUN/odometry_quality.json, or the
    data read again for a run from before that file). None for a map on the data's poses.
    Refused in one sentence where there is no reference trajectory: the scores would compare
    two frames (a map from the first scan's frame against a world-frame ground truth)."""
    if folder.odometry is None:
        return None
    q = folder.read_json(folder.odometry_quality) if folder.odometry_quality.is_file() else {}
    ref = q.get("reference") if isinstance(q, dict) else None
    if ref is None and folder.data_path is not None:
        info = folder._data_info()
        gt = reference_poses(folder.data_path, info.get("sequence") or "00",
                             info.get("dataloader"), info.get("options", {}))
        est = read_trajectory(folder)
        ref = reference_errors(est, gt[: len(est)]) if gt is not None and len(gt) >= len(
            est) else None
    if ref is None:
        raise DataError(f"{folder.root}: its map was made on poses from {folder.odometry} and "
                        "its data carry no reference trajectory to align them to, so it cannot "
                        "be scored in the ground truth's frame; map scans that come with poses "
                        "(--odometry only aligns to them) to evaluate odometry.")
    return {"gt_from_map": np.asarray(ref["reference_from_estimate"], np.float64),
            "how": ref["alignment"], "ate_rmse_m": ref["ate_rmse_m"]}

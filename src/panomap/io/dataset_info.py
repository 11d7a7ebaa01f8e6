"""What ``panomap info`` says about a dataset: read with or without poses, every format.

:func:`describe_dataset` opens the data as odometry would (``require_poses=False``), so a
capture, a packet bag or a folder of bare scans is described too; whether the data has poses of
its own, and if not why, is a separate question answered by opening it again with them (cheap:
the readers are lazy; a sensor recording has none by construction).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from panomap.io.base import CaptureReader, Dataset, NoCompleteFrames, NoPoses, Scan
from panomap.io.registry import open_dataset

PANOMAP_FIELDS = ("x", "y", "z", "remission")


@dataclass
class DatasetInfo:
    dataset: Dataset
    indices: np.ndarray  # the scans read for the statistics
    counts: list[int]  # points of each scan read
    lo: np.ndarray  # point bounds of the scans read, in the poses' world (or sensor) frame
    hi: np.ndarray
    poses: np.ndarray | None  # the data's own poses, None when it has none
    no_poses_because: str = ""
    first_labelled: Scan | None = None
    all_partial: bool = False  # every frame partial: opened with them kept, to describe them

    @property
    def format(self) -> str:
        return type(self.dataset).name

    @property
    def sensor(self) -> str | None:
        return getattr(self.dataset, "sensor", None)

    @property
    def fields(self) -> tuple[str, ...]:
        own = getattr(self.dataset, "fields", None)
        if own:
            return tuple(own)
        records = getattr(self.dataset, "records", None)  # a PointCloud2 topic's fields
        return tuple(records[0].fields) if records and records[0].fields else PANOMAP_FIELDS

    @property
    def time_span_s(self) -> tuple[float, float] | None:
        times = getattr(self.dataset, "times", None)
        if times is None or len(times) == 0:
            return None
        return float(np.min(times)), float(np.max(times))

    @property
    def dropped_frames(self) -> int:
        return int(getattr(self.dataset, "dropped_frames", 0))


def describe_dataset(path: Path | str, sequence: str = "00", dataloader: str | None = None,
                     max_scans: int | None = None, sample: int = 200, progress=None,
                     **options) -> DatasetInfo:
    """Open ``path`` without requiring poses and read up to ``sample`` evenly spaced scans of
    the first ``max_scans`` for the statistics; ``options`` go to :func:`open_dataset`.
    ``progress`` wraps the iteration (a tqdm, say)."""
    all_partial = False
    try:
        ds = open_dataset(path, sequence=sequence, dataloader=dataloader, require_poses=False,
                          **options)
    except NoCompleteFrames:  # describe the partial frames (`map` refuses them)
        all_partial, options = True, options | {"keep_partial_frames": True}
        ds = open_dataset(path, sequence=sequence, dataloader=dataloader, require_poses=False,
                          **options)
    poses, why = own_poses(path, ds, sequence, dataloader, options)
    n = len(ds) if max_scans is None else min(len(ds), max_scans)
    # A long sequence is sampled evenly, so that `info` on a 4541-scan KITTI sequence does not
    # read 9 GB; each scan read is validated (NaN, labels) and adds to the bounds.
    indices = np.unique(np.linspace(0, n - 1, min(n, sample)).astype(int))
    counts, lo, hi, first_labelled = [], np.full(3, np.inf), np.full(3, -np.inf), None
    for i in (progress(indices) if progress else indices):
        scan = ds[int(i)]
        if poses is not None:
            scan.pose = poses[int(i)]
        counts.append(len(scan))
        if len(scan):
            world = scan.points_world()
            lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
        if first_labelled is None and scan.has_labels:
            first_labelled = scan
    return DatasetInfo(ds, indices, counts, lo, hi, poses, why, first_labelled, all_partial)


def own_poses(path, ds: Dataset, sequence: str, dataloader: str | None,
              options: dict) -> tuple[np.ndarray | None, str]:
    """The data's own poses, or None and the sentence saying why there are none. Poses that
    are there but wrong (a pose file of the wrong length, a stamp outside /tf) are an error."""
    if isinstance(ds, CaptureReader):
        return None, "a sensor recording holds none"
    try:
        return open_dataset(path, sequence=sequence, dataloader=dataloader, **options).poses, ""
    except NoPoses as err:  # the sentence without its leading "PATH: ", which info names
        why = str(err).rstrip(".")
        return None, why.split(": ", 1)[1] if why.startswith(f"{path}: ") else why

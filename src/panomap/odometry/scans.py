"""Scans with estimated poses as a :class:`Dataset`: ``PosedScans`` pairs the scans that
``panomap.io.open_dataset(..., require_poses=False)`` reads (every format, whatever poses it has
or lacks) with the poses KISS-ICP estimated.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io.base import Scan, ScanReader


class PosedScans(ScanReader):
    """The first ``len(poses)`` of ``scans`` with ``poses`` (N, 4, 4): what the trainer maps."""

    name: ClassVar[str] = "odometry"

    def __init__(self, scans, poses: np.ndarray) -> None:
        if len(poses) > len(scans):
            raise DataError(f"{scans.root}: {len(poses)} poses for {len(scans)} scans.")
        self.scans, self._poses = scans, np.asarray(poses, np.float64)
        self.times = getattr(scans, "times", None)

    def __len__(self) -> int:
        return len(self._poses)

    def __getitem__(self, index: int) -> Scan:
        scan = self.scans[self._checked_index(index)]
        scan.pose = self._poses[scan.index].copy()
        return scan

    @property
    def root(self) -> Path:
        return self.scans.root

    def num_labelled(self) -> int:
        return self.scans.num_labelled()

    def num_points(self, index: int) -> int:
        return len(self[index])

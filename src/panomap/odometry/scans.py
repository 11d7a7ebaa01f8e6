"""Scans with estimated poses as a :class:`Dataset`: ``PosedScans`` pairs the scans that
``panomap.io.open_dataset(..., require_poses=False)`` reads (every format, whatever poses it has
or lacks) with the poses KISS-ICP estimated.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io.base import Scan, WrappedScans


class PosedScans(WrappedScans):
    """The first ``len(poses)`` of ``scans`` with ``poses`` (N, 4, 4): what the trainer maps."""

    name: ClassVar[str] = "odometry"

    def __init__(self, scans, poses: np.ndarray) -> None:
        if len(poses) > len(scans):
            raise DataError(f"{scans.root}: {len(poses)} poses for {len(scans)} scans.")
        super().__init__(scans)
        self._poses = np.asarray(poses, np.float64)

    def __len__(self) -> int:
        return len(self._poses)

    def __getitem__(self, index: int) -> Scan:
        scan = self.scans[self._checked_index(index)]
        scan.pose = self._poses[scan.index].copy()
        return scan


"""Unlabelled scans with their moving objects taken out: ``FreeSpaceFiltered``, the dataset
``map`` trains on when the scans carry no labels (``data.free_space_removal``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from panomap.dynamic.freespace import FreeSpaceTest, moving_mask
from panomap.io.base import Scan, WrappedScans


class FreeSpaceFiltered(WrappedScans):
    """``scans`` (posed) less the returns the free-space test finds moving; ``removed`` counts
    them per scan read. The scans of one window and their range images are kept, and scans are
    read in increasing order, so a capture that can only stream forward is read once."""

    name: ClassVar[str] = "free-space"

    def __init__(self, scans, test: FreeSpaceTest) -> None:
        super().__init__(scans)
        self.test = test
        self.removed: dict[int, int] = {}
        # The scans of the last window and their range images: the next keyframe's window
        # overlaps it, and re-reading a scan behind a capture's stream would restart it.
        self._window: dict[int, tuple[Scan, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.scans)

    @property
    def poses(self) -> np.ndarray:
        return self.scans.poses

    def __getitem__(self, index: int) -> Scan:
        i = self._checked_index(index)
        lo, hi = max(0, i - self.test.window), min(len(self), i + self.test.window + 1)
        self._window = {j: v for j, v in self._window.items() if lo <= j < hi}
        for j in range(lo, hi):  # increasing order: a streamed capture goes forward only
            if j not in self._window:
                s = self.scans[j]
                self._window[j] = (s, self.test.range_image(s.points.astype(np.float64)))
        scan = self._window[i][0]
        others = [(self._window[j][0].pose, self._window[j][1]) for j in range(lo, hi)
                  if j != i]
        moving = moving_mask(scan.points, scan.pose, others, self.test)
        self.removed[i] = int(moving.sum())
        return scan.select(~moving)

    def removed_points(self) -> int:
        """Returns removed, over every scan read so far."""
        return sum(self.removed.values())


def without_moving_objects(dataset, data_cfg):
    """``dataset`` itself when it carries labels (they name the moving objects) or
    ``data.free_space_removal`` / ``data.remove_dynamic`` is off; else wrapped in
    :class:`FreeSpaceFiltered`."""
    if (not data_cfg.remove_dynamic or not data_cfg.free_space_removal
            or dataset.num_labelled() > 0):
        return dataset
    return FreeSpaceFiltered(dataset, FreeSpaceTest.from_config(data_cfg))

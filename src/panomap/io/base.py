"""What every dataset format gives panomap: a lazy, indexable sequence of posed scans.

Adding a format means adding one module in ``panomap.io`` with a class that follows
:class:`Dataset` and registering it in ``panomap.io.registry``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np


@dataclass
class Scan:
    """One LiDAR scan in its sensor frame, with its world-from-LiDAR pose."""

    index: int
    points: np.ndarray  # (N, 3) float32, sensor frame, metres
    remission: np.ndarray  # (N,) float32
    pose: np.ndarray  # (4, 4) float64, world from LiDAR
    semantic: np.ndarray | None = None  # (N,) uint16 raw SemanticKITTI ids
    instance: np.ndarray | None = None  # (N,) uint16 instance ids
    path: Path | None = None

    @property
    def has_labels(self) -> bool:
        return self.semantic is not None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def points_world(self) -> np.ndarray:
        """The points in world coordinates, float64."""
        p = self.points.astype(np.float64)
        return p @ self.pose[:3, :3].T + self.pose[:3, 3]

    def select(self, mask: np.ndarray) -> Scan:
        """A copy that keeps only the points where ``mask`` is true."""
        return Scan(
            index=self.index,
            points=self.points[mask],
            remission=self.remission[mask],
            pose=self.pose,
            semantic=None if self.semantic is None else self.semantic[mask],
            instance=None if self.instance is None else self.instance[mask],
            path=self.path,
        )


@runtime_checkable
class Dataset(Protocol):
    """A lazy sequence of scans: indexing reads one scan from disk, never the whole sequence."""

    name: ClassVar[str]

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> Scan: ...

    @property
    def poses(self) -> np.ndarray:
        """All (len, 4, 4) world-from-LiDAR poses, read up front (they are small)."""
        ...

    @property
    def root(self) -> Path: ...

    def num_labelled(self) -> int:
        """How many scans carry labels, without reading them."""
        ...


class ScanFiles:
    """Plumbing shared by the file-backed datasets: one scan file per index, poses read up front.

    Subclasses set ``scan_paths``, ``_poses`` and ``_root`` and implement ``__getitem__``.
    """

    scan_paths: list[Path]
    _poses: np.ndarray
    _root: Path

    def __len__(self) -> int:
        return len(self.scan_paths)

    def __getitem__(self, index: int) -> Scan:
        raise NotImplementedError

    def _checked_index(self, index: int) -> int:
        """``index`` as a non-negative position; negative indices count from the end."""
        if not -len(self) <= index < len(self):
            raise IndexError(f"scan {index} out of range for {len(self)} scans")
        return index % len(self)

    def __iter__(self) -> Iterator[Scan]:
        return (self[i] for i in range(len(self)))

    @property
    def poses(self) -> np.ndarray:
        return self._poses

    @property
    def root(self) -> Path:
        return self._root

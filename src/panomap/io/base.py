"""What every dataset format gives panomap: a lazy, indexable sequence of posed scans.

Adding a format means adding one module in ``panomap.io`` with a class that follows
:class:`Dataset` and registering it in ``panomap.io.registry``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from panomap.errors import DataError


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


class ScanReader:
    """Plumbing shared by every reader: index checks, iteration, the poses and the root.

    Subclasses set ``_poses`` and ``_root`` and implement ``__len__``, ``__getitem__`` and
    ``num_labelled``.
    """

    _poses: np.ndarray
    _root: Path

    def __len__(self) -> int:
        raise NotImplementedError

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


class CaptureReader(ScanReader):
    """A sensor capture (pcap) read front to back: no poses of its own (every pose the identity)
    and no labels. Scan ``i`` is found by streaming; going back restarts the stream.

    Subclasses implement ``_frames()``, yielding (time_s, frame), and call ``_index_frames``.
    """

    times: np.ndarray

    def _frames(self) -> Iterator[tuple[float, Any]]:
        raise NotImplementedError

    def _index_frames(self, sensor: str, require_poses: bool, empty: str) -> None:
        """Refuse to be mapped without poses, then read every frame's time once."""
        if require_poses:
            raise DataError(f"{self._root}: {sensor} capture holds no poses; map it with "
                            "--odometry kiss-icp.")
        self._iter: Iterator | None = None
        self._next = 0
        self.times = np.array([t for t, _ in self._frames()])
        if len(self.times) == 0:
            raise DataError(f"{self._root}: holds no complete {empty}.")
        self._poses = np.tile(np.eye(4), (len(self.times), 1, 1))

    def _frame(self, index: int, what: str) -> Any:
        """Frame ``index`` (checked) of the stream, which is restarted only to go back."""
        if self._iter is None or index < self._next:
            self._iter, self._next = self._frames(), 0
        for _, frame in self._iter:
            self._next += 1
            if self._next - 1 == index:
                return frame
        raise DataError(f"{self._root}: {what} {index} could not be read again.")

    def __len__(self) -> int:
        return len(self.times)

    def num_labelled(self) -> int:
        return 0


class ScanFiles(ScanReader):
    """A reader with one scan file per index: subclasses also set ``scan_paths``."""

    scan_paths: list[Path]

    def __len__(self) -> int:
        return len(self.scan_paths)

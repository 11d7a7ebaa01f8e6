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



class WrappedScans(ScanReader):
    """Another reader's scans, changed on the way (other poses, points taken out): its root,
    its labels and its times pass through. Subclasses implement ``__len__`` and
    ``__getitem__``."""

    def __init__(self, scans) -> None:
        self.scans = scans
        self.times = getattr(scans, "times", None)

    @property
    def root(self) -> Path:
        return self.scans.root

    def num_labelled(self) -> int:
        return self.scans.num_labelled()

    def num_points(self, index: int) -> int:
        return len(self[index])

class NoPoses(DataError):
    """The data has no poses at all (not bad ones): ``info`` describes it anyway and points at
    ``--odometry kiss-icp``."""


class NoCompleteFrames(DataError):
    """A recording whose every frame is partial (``info`` describes it with them kept)."""


class CaptureReader(ScanReader):
    """A sensor recording (pcap, OSF, packet bag) read front to back: no poses of its own (every
    pose the identity) and no labels. Scan ``i`` is found by streaming; going back restarts the
    stream.

    Subclasses implement ``_frames()``, yielding (time_s, frame, share of a rotation covered),
    set ``sensor`` and ``fields`` (for ``info``) and call ``_index_frames``. A frame covering less
    than ``min_share`` of a rotation (a capture that starts or stops mid-turn, a few packets) is
    partial: it is dropped, and counted in ``dropped_frames``, unless ``keep_partial``.
    """

    times: np.ndarray
    sensor: str = "?"
    fields: tuple[str, ...] = ()
    dropped_frames: int = 0

    def _frames(self) -> Iterator[tuple[float, Any, float]]:
        raise NotImplementedError

    def _index_frames(self, sensor: str, require_poses: bool, empty: str,
                      min_share: float | None = None, keep_partial: bool = False) -> None:
        """Refuse to be mapped without poses, then read every frame's time and coverage once."""
        if require_poses:
            raise NoPoses(f"{self._root}: {sensor} holds no poses; map it with "
                          "--odometry kiss-icp.")
        # The share is the config's data.min_frame_rotation_share, passed in by whoever opens
        # the recording (io cannot import the config, which imports io); None filters nothing,
        # as before there was a share (a run.json written then records none).
        share = 0.0 if min_share is None else float(min_share)
        self._iter: Iterator | None = None
        self._next = 0
        kept, times, self.dropped_frames = [], [], 0
        for position, (t, _, covered) in enumerate(self._frames()):
            if covered < share and not keep_partial:
                self.dropped_frames += 1
                continue
            kept.append(position)
            times.append(t)
        self._kept = kept  # scan index -> position of its frame in the stream
        self.times = np.array(times, dtype=np.float64)
        if len(self.times) == 0:
            what = (f" ({self.dropped_frames} partial, each covering less than {share:.0%} of a "
                    "rotation; --keep-partial-frames keeps them)" if self.dropped_frames else "")
            error = NoCompleteFrames if self.dropped_frames else DataError
            raise error(f"{self._root}: holds no complete {empty}{what}.")
        self._poses = np.tile(np.eye(4), (len(self.times), 1, 1))

    def _frame(self, index: int, what: str) -> Any:
        """Frame ``index`` (checked) of the stream, which is restarted only to go back."""
        position = self._kept[index]
        if self._iter is None or position < self._next:
            self._iter, self._next = self._frames(), 0
        for _, frame, _ in self._iter:
            self._next += 1
            if self._next - 1 == position:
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

"""Scans without poses, and the same scans with estimated poses as a :class:`Dataset`.

``UnposedScans`` reads the scan files of a SemanticKITTI sequence or a scan folder and ignores
any poses file (there may be none: KITTI's test sequences 11-21 have none); a recording is
opened with ``require_poses=False``. ``PosedScans`` pairs them with the poses KISS-ICP estimated.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io import checks
from panomap.io.base import Scan, ScanFiles, ScanReader
from panomap.io.folder import SCAN_SUFFIXES, _scan_dir, read_scan_file
from panomap.io.semantic_kitti import find_sequence_dir, looks_like_semantic_kitti


class UnposedScans(ScanFiles):
    """The scans of a SemanticKITTI sequence or a folder, every pose the identity."""

    name: ClassVar[str] = "unposed"

    def __init__(self, root: Path | str, sequence: str | int = "00") -> None:
        self._root = Path(root)
        if not self._root.exists():
            raise DataError(f"{self._root}: no such file or folder.")
        if looks_like_semantic_kitti(self._root):
            seq_dir = find_sequence_dir(self._root, sequence)
            scan_dir, label_dir = seq_dir / "velodyne", seq_dir / "labels"
            times = seq_dir / "times.txt"
        elif self._root.is_dir():
            scan_dir, label_dir, times = _scan_dir(self._root), self._root / "labels", None
        else:
            raise DataError(f"{self._root}: is not a SemanticKITTI sequence or a folder of scans.")
        self.scan_paths = sorted(p for p in scan_dir.iterdir() if p.suffix in SCAN_SUFFIXES)
        if not self.scan_paths:
            raise DataError(f"{scan_dir}: holds no {'/'.join(SCAN_SUFFIXES)} scans.")
        self.label_paths = [label_dir / (p.stem + ".label") for p in self.scan_paths]
        self._poses = np.tile(np.eye(4), (len(self.scan_paths), 1, 1))
        self.times = None
        if times is not None and times.is_file():
            t = np.loadtxt(times, dtype=np.float64, ndmin=1)
            self.times = t if len(t) == len(self.scan_paths) else None

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        path = self.scan_paths[index]
        points, remission, semantic, instance = read_scan_file(path)
        if self.label_paths[index].is_file():
            semantic, instance = checks.read_label(self.label_paths[index], path, len(points))
        return Scan(index, points, remission, np.eye(4), semantic, instance, path)

    def num_labelled(self) -> int:
        return sum(p.is_file() for p in self.label_paths)


def open_unposed(path: Path, sequence: str = "00", dataloader: str | None = None, **options):
    """The scans of ``path`` whatever poses it has or lacks."""
    from panomap.io.ouster import OusterCapture, is_ouster_capture
    from panomap.io.registry import dataloader_class
    from panomap.io.rosbag import RosbagDataset, is_bag
    from panomap.io.velodyne import VelodyneCapture

    if dataloader == OusterCapture.name or (dataloader is None and is_ouster_capture(path)):
        return OusterCapture(Path(path), sequence, require_poses=False)
    if dataloader == VelodyneCapture.name or (dataloader is None and VelodyneCapture.detect(path)):
        return VelodyneCapture(Path(path), sequence, require_poses=False)
    name = dataloader or ("rosbag" if is_bag(Path(path)) else None)
    if name is not None and dataloader_class(name) is RosbagDataset:
        return RosbagDataset(Path(path), sequence, require_poses=False,
                             **{k: v for k, v in options.items() if v is not None})
    return UnposedScans(path, sequence)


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

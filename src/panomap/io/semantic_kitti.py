"""The SemanticKITTI layout: ``sequences/XX/{velodyne/*.bin, labels/*.label, poses.txt, calib.txt,
times.txt}``.

Poses and file sizes are read up front (small and cheap, and a truncated file is reported before
any work starts); points and labels are read only when a scan is indexed.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io import checks
from panomap.io.atomic import atomic_write_text
from panomap.io.base import NoPoses, Scan, ScanFiles
from panomap.io.poses import (
    camera_from_lidar_poses,
    identity_poses,
    lidar_from_camera_poses,
    orthonormal_poses,
    read_calib,
    read_kitti_poses,
    write_calib_file,
    write_kitti_poses,
)


def sequence_name(sequence: str | int) -> str:
    """``7``, ``"7"`` and ``"07"`` all name folder ``07``."""
    text = str(sequence)
    return f"{int(text):02d}" if text.isdigit() else text


def find_sequence_dir(root: Path, sequence: str | int = "00") -> Path:
    """The sequence folder under ``root``: a dataset root, its ``sequences/`` or the folder."""
    root = Path(root)
    if (root / "velodyne").is_dir():
        return root
    seqs = root if root.name == "sequences" else root / "sequences"
    if not seqs.is_dir():
        raise DataError(f"{root}: has no sequences/ folder, so it is not a SemanticKITTI dataset.")
    seq_dir = seqs / sequence_name(sequence)
    if not seq_dir.is_dir():
        found = sorted(p.name for p in seqs.iterdir() if p.is_dir())
        have = ", ".join(found) if found else "none"
        raise DataError(f"{seq_dir}: no such sequence folder (sequences found: {have}).")
    return seq_dir


def looks_like_semantic_kitti(path: Path) -> bool:
    path = Path(path)
    return (path / "sequences").is_dir() or (path / "velodyne").is_dir() or (
        path.name == "sequences" and path.is_dir()
    )


class SemanticKittiSequence(ScanFiles):
    """One SemanticKITTI sequence, read lazily: ``len()``, and ``seq[i]`` gives a :class:`Scan`."""

    name: ClassVar[str] = "semantic_kitti"

    def __init__(self, root: Path | str, sequence: str | int = "00", *,
                 require_poses: bool = True) -> None:
        """``require_poses=False``: the scans alone, every pose the identity, whatever poses
        file there is or is not (odometry estimates the poses; KITTI's test sequences have
        none)."""
        self.seq_dir = find_sequence_dir(Path(root), sequence)
        self._root = Path(root)
        velodyne = self.seq_dir / "velodyne"
        if not velodyne.is_dir():
            raise DataError(f"{velodyne}: the scan folder is missing.")
        self.scan_paths = sorted(velodyne.glob("*.bin"))
        if not self.scan_paths:
            raise DataError(f"{velodyne}: holds no .bin scans.")
        # Cheap checks on sizes: empty or truncated scans, label counts that cannot match.
        self._num_points = [checks.bin_point_count(p) for p in self.scan_paths]
        self.label_paths: list[Path | None] = []
        for scan_path, n in zip(self.scan_paths, self._num_points, strict=True):
            label_path = self.seq_dir / "labels" / (scan_path.stem + ".label")
            if label_path.is_file():
                checks.check_label_count(label_path, checks.label_count(label_path), scan_path, n)
                self.label_paths.append(label_path)
            else:
                self.label_paths.append(None)
        calib = self.seq_dir / "calib.txt"
        self.calib = read_calib(calib) if require_poses or calib.is_file() else {"Tr": np.eye(4)}
        self.tr_cam_from_velo = self.calib["Tr"]
        if require_poses:
            self._poses, self.pose_quaternions = self._read_poses()
        else:
            self._poses, self.pose_quaternions = identity_poses(len(self.scan_paths))
        self.times = self._read_times()

    def _read_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World-from-LiDAR poses, their rotations made orthonormal (KITTI's text holds 7 digits),
        and those rotations' quaternions, which ``panomap convert`` writes to /tf."""
        path = self.seq_dir / "poses.txt"
        if not path.is_file():
            raise NoPoses(f"{path}: the poses file is missing.")
        cam = read_kitti_poses(path)
        if len(cam) != len(self.scan_paths):
            raise DataError(
                f"{path}: holds {len(cam)} poses for {len(self.scan_paths)} scans;"
                " there must be exactly one pose per scan."
            )
        return orthonormal_poses(lidar_from_camera_poses(cam, self.tr_cam_from_velo), path)

    def _read_times(self) -> np.ndarray | None:
        path = self.seq_dir / "times.txt"
        if not path.is_file():
            return None
        try:
            with warnings.catch_warnings():  # an empty file: numpy warns, then the count check
                warnings.simplefilter("ignore", UserWarning)  # below says it in one sentence
                times = np.loadtxt(path, dtype=np.float64, ndmin=1)
        except ValueError:
            raise DataError(f"{path}: holds a non-numeric time.") from None
        if len(times) != len(self.scan_paths):
            raise DataError(f"{path}: holds {len(times)} times for {len(self.scan_paths)} scans.")
        return times

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        scan_path = self.scan_paths[index]
        points, remission = checks.read_bin(scan_path)
        semantic = instance = None
        label_path = self.label_paths[index]
        if label_path is not None:
            semantic, instance = checks.read_label(label_path, scan_path, len(points))
        return Scan(index, points, remission, self._poses[index].copy(), semantic, instance,
                    scan_path)

    def num_labelled(self) -> int:
        return sum(p is not None for p in self.label_paths)

    def num_points(self, index: int) -> int:
        """Points in scan ``index`` from its file size, without reading it."""
        return self._num_points[index]


# ---- writers -------------------------------------------------------------------------------


def write_scan(
    seq_dir: Path,
    index: int,
    points: np.ndarray,
    remission: np.ndarray,
    semantic: np.ndarray | None = None,
    instance: np.ndarray | None = None,
) -> Path:
    """Write ``velodyne/{index:06d}.bin`` (and ``labels/{index:06d}.label``), each atomically."""
    seq_dir = Path(seq_dir)
    points, remission = checks.scan_arrays(index, points, remission)
    scan_path = seq_dir / "velodyne" / f"{index:06d}.bin"
    checks.atomic_tofile(scan_path, np.column_stack([points, remission]))
    if semantic is not None:
        label = checks.scan_label(index, semantic, instance, len(points))
        checks.atomic_tofile(seq_dir / "labels" / f"{index:06d}.label", label)
    return scan_path


def write_poses(seq_dir: Path, world_from_lidar: np.ndarray, tr_cam_from_velo: np.ndarray) -> Path:
    """Write ``poses.txt`` in the KITTI cam0 convention: ``P = Tr @ pose @ inv(Tr)``."""
    path = Path(seq_dir) / "poses.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    tr = np.asarray(tr_cam_from_velo, dtype=np.float64)
    write_kitti_poses(path, camera_from_lidar_poses(np.asarray(world_from_lidar), tr))
    return path


def write_calib(seq_dir: Path, tr_cam_from_velo: np.ndarray) -> Path:
    """Write ``calib.txt`` with P0-P3 and ``Tr`` (cam0 from velodyne)."""
    path = Path(seq_dir) / "calib.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_calib_file(path, tr_cam_from_velo)
    return path


def write_times(seq_dir: Path, times: np.ndarray) -> Path:
    """Write ``times.txt``: one time in seconds a line."""
    path = Path(seq_dir) / "times.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "".join(f"{t:.6e}\n" for t in np.asarray(times, dtype=np.float64)))
    return path

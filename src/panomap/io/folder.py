"""A generic folder of scans: ``*.ply`` / ``*.pcd`` / ``*.bin`` files plus one poses file.

Layout (``PATH`` is the folder given to panomap)::

    PATH/000000.ply ...          scans in the LiDAR frame, sorted by file name (or in PATH/scans/)
    PATH/poses.txt               one pose per scan: KITTI (12 numbers) or TUM (t x y z qx qy qz qw)
    PATH/labels/000000.label     optional SemanticKITTI labels, one file per scan stem

Poses here are world-from-LiDAR as they are (there is no calib.txt to convert camera poses).
PLY scans may carry their labels as ``semantic`` / ``instance`` vertex properties instead, and
their remission as ``intensity`` or ``remission``.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io import checks, declared_size
from panomap.io.atomic import atomic_write
from panomap.io.base import NoPoses, Scan, ScanFiles
from panomap.io.poses import (
    detect_pose_format,
    identity_poses,
    orthonormal_poses,
    read_kitti_poses,
    read_tum,
    write_kitti_poses,
    write_tum_poses,
)

SCAN_SUFFIXES = (".ply", ".pcd", ".bin")
POSE_FILES = ("poses.txt", "poses.tum", "poses_tum.txt", "poses_kitti.txt")
_REMISSION_NAMES = ("intensity", "remission", "reflectance")


def holds_scans(path: Path) -> bool:
    """A folder with scan files in it (or in its scans/)."""
    path = Path(path)
    return path.is_dir() and any(p.suffix in SCAN_SUFFIXES for p in _scan_dir(path).iterdir())


def _scan_dir(root: Path) -> Path:
    if not any(p.suffix in SCAN_SUFFIXES for p in root.iterdir()) and (root / "scans").is_dir():
        return root / "scans"
    return root


def _read_ply(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    from plyfile import PlyData

    declared_size.check_ply(path)  # a header claiming 10^12 points must not size the buffers

    try:
        vertex = PlyData.read(str(path))["vertex"].data
    except Exception as err:  # plyfile raises several types for truncated or foreign files
        raise DataError(f"{path}: is not a readable PLY point cloud ({err}).") from None
    names = vertex.dtype.names or ()
    if not {"x", "y", "z"} <= set(names):
        raise DataError(f"{path}: the PLY vertices have no x, y, z properties.")
    # plyfile gives a list property as an object column, which no numeric cast accepts.
    listed = [n for n in names if vertex.dtype[n].kind == "O"]
    if listed:
        raise DataError(f"{path}: the PLY vertex property '{listed[0]}' is a list; a scan needs "
                        "one number per point in each property.")
    points = np.column_stack([vertex["x"], vertex["y"], vertex["z"]]).astype(np.float32)
    rem_name = next((n for n in _REMISSION_NAMES if n in names), None)
    remission = np.zeros(len(points), np.float32)
    if rem_name is not None:
        remission = vertex[rem_name].astype(np.float32)
    semantic = vertex["semantic"].astype(np.uint16) if "semantic" in names else None
    instance = vertex["instance"].astype(np.uint16) if "instance" in names else None
    if semantic is not None and instance is None:
        instance = np.zeros(len(points), np.uint16)
    return points, remission, semantic, instance


def _read_pcd(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import open3d as o3d

    declared_size.check_pcd(path)  # a header claiming 10^12 points must not size the buffers
    try:
        cloud = o3d.t.io.read_point_cloud(str(path))
    except RuntimeError:  # Open3D raises for a header field type it does not know
        raise DataError(f"{path}: is not a readable PCD point cloud (bad header).") from None
    if "positions" not in cloud.point:
        raise DataError(f"{path}: is not a readable PCD point cloud.")
    points = cloud.point.positions.numpy().astype(np.float32).reshape(-1, 3)
    if "intensity" in cloud.point:
        remission = cloud.point.intensity.numpy().astype(np.float32).reshape(-1)
    else:
        remission = np.zeros(len(points), np.float32)
    return points, remission


def read_scan_file(path: Path):
    """(points, remission, semantic | None, instance | None) from one scan file, validated."""
    path = Path(path)
    semantic = instance = None
    if path.suffix == ".bin":
        points, remission = checks.read_bin(path)
    elif path.suffix == ".ply":
        points, remission, semantic, instance = _read_ply(path)
    elif path.suffix == ".pcd":
        points, remission = _read_pcd(path)
    else:
        raise DataError(f"{path}: unknown scan type; use one of {', '.join(SCAN_SUFFIXES)}.")
    checks.check_points(path, points)
    if semantic is not None:
        checks.check_raw_ids(path, semantic)
    return points, remission, semantic, instance


class FolderDataset(ScanFiles):
    """A folder of scans and a KITTI or TUM poses file, read lazily."""

    name: ClassVar[str] = "folder"

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 require_poses: bool = True) -> None:
        # ``sequence`` is accepted for a uniform interface; a folder holds a single sequence.
        # ``require_poses=False``: the scans alone, every pose the identity (for odometry).
        self._root = Path(root)
        if not self._root.is_dir():
            raise DataError(f"{self._root}: no such folder.")
        scan_dir = _scan_dir(self._root)
        self.scan_paths = sorted(p for p in scan_dir.iterdir() if p.suffix in SCAN_SUFFIXES)
        if not self.scan_paths:
            raise DataError(f"{scan_dir}: holds no {'/'.join(SCAN_SUFFIXES)} scans.")
        self._num_points = {  # .bin sizes are checked up front; PLY/PCD content on read
            i: checks.bin_point_count(p)
            for i, p in enumerate(self.scan_paths)
            if p.suffix == ".bin"
        }
        self.label_paths = [self._label_path(i) for i in range(len(self.scan_paths))]
        if not require_poses:
            self.poses_path, self.pose_format, self.times = None, None, None
            self._poses, self.pose_quaternions = identity_poses(len(self.scan_paths))
            return
        self.poses_path = self._find_poses()
        self.pose_format = detect_pose_format(self.poses_path)
        # Rotations as quaternions too, which ``panomap convert`` writes to /tf bit for bit.
        if self.pose_format == "tum":
            self.times, self._poses, self.pose_quaternions = read_tum(self.poses_path)
        else:
            self.times = None
            self._poses, self.pose_quaternions = orthonormal_poses(
                read_kitti_poses(self.poses_path), self.poses_path)
        if len(self._poses) != len(self.scan_paths):
            raise DataError(
                f"{self.poses_path}: holds {len(self._poses)} poses for {len(self.scan_paths)}"
                " scans; there must be exactly one pose per scan."
            )

    def _label_path(self, index: int) -> Path | None:
        scan_path = self.scan_paths[index]
        path = self._root / "labels" / (scan_path.stem + ".label")
        if not path.is_file():
            return None
        if index in self._num_points:  # .bin: check the count now, from the file sizes
            n = self._num_points[index]
            checks.check_label_count(path, checks.label_count(path), scan_path, n)
        return path

    def _find_poses(self) -> Path:
        for name in POSE_FILES:
            if (self._root / name).is_file():
                return self._root / name
        raise NoPoses(f"{self._root}: has no poses file (looked for {', '.join(POSE_FILES)}).")

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        path = self.scan_paths[index]
        points, remission, semantic, instance = read_scan_file(path)
        label_path = self.label_paths[index]
        if label_path is not None:  # a .label file wins over PLY properties
            semantic, instance = checks.read_label(label_path, path, len(points))
        return Scan(index, points, remission, self._poses[index].copy(), semantic, instance, path)

    def num_labelled(self) -> int:
        """Scans with a .label file, plus PLY scans whose header declares a semantic property."""
        return sum(
            lp is not None or (sp.suffix == ".ply" and _ply_has_semantic(sp))
            for lp, sp in zip(self.label_paths, self.scan_paths, strict=True)
        )

    def num_points(self, index: int) -> int:
        if index in self._num_points:
            return self._num_points[index]
        return len(read_scan_file(self.scan_paths[index])[0])


def _ply_has_semantic(path: Path) -> bool:
    """Whether a PLY header declares a ``semantic`` vertex property (reads the header only)."""
    with open(path, "rb") as f:
        for _ in range(200):
            line = f.readline()
            if not line or line.strip() == b"end_header":
                return False
            if line.split()[-1:] == [b"semantic"] and line.startswith(b"property"):
                return True
    return False


# ---- writers -------------------------------------------------------------------------------


def write_folder_scan(
    root: Path,
    index: int,
    points: np.ndarray,
    remission: np.ndarray,
    semantic: np.ndarray | None = None,
    instance: np.ndarray | None = None,
    fmt: str = "ply",
) -> Path:
    """Write one scan as ``root/{index:06d}.{fmt}``; labels go to ``labels/`` unless PLY."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    points, remission = checks.scan_arrays(index, points, remission)
    label = None if semantic is None else checks.scan_label(index, semantic, instance, len(points))
    path = root / f"{index:06d}.{fmt}"
    suffix = path.suffix  # open3d picks the writer from the temp file's suffix
    if fmt == "bin":
        checks.atomic_tofile(path, np.column_stack([points, remission]))
    elif fmt == "ply":
        atomic_write(path, lambda tmp: _write_ply(tmp, points, remission, semantic, instance),
                     suffix)
    elif fmt == "pcd":
        atomic_write(path, lambda tmp: _write_pcd(tmp, points, remission), suffix)
    else:
        raise DataError(f"{path}: unknown scan type; use one of {', '.join(SCAN_SUFFIXES)}.")
    if label is not None and fmt != "ply":
        checks.atomic_tofile(root / "labels" / f"{index:06d}.label", label)
    return path


def _write_ply(path, points, remission, semantic, instance) -> None:
    from plyfile import PlyData, PlyElement

    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")]
    if semantic is not None:
        fields += [("semantic", "u2"), ("instance", "u2")]
    vertex = np.empty(len(points), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = points.T
    vertex["intensity"] = remission
    if semantic is not None:
        vertex["semantic"] = semantic
        vertex["instance"] = 0 if instance is None else instance
    PlyData([PlyElement.describe(vertex, "vertex")]).write(str(path))


def _write_pcd(path, points, remission) -> None:
    import open3d as o3d

    cloud = o3d.t.geometry.PointCloud()
    cloud.point.positions = o3d.core.Tensor(points)
    cloud.point.intensity = o3d.core.Tensor(remission.reshape(-1, 1))
    if not o3d.t.io.write_point_cloud(str(path), cloud):
        raise DataError(f"{path}: Open3D could not write the PCD file.")


def write_folder_poses(
    root: Path, poses: np.ndarray, fmt: str = "kitti", times: np.ndarray | None = None
) -> Path:
    """Write ``root/poses.txt`` as KITTI rows or TUM lines (times default to the scan index)."""
    path = Path(root) / "poses.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "kitti":
        write_kitti_poses(path, poses)
    elif fmt == "tum":
        t = np.arange(len(poses), dtype=np.float64) if times is None else times
        write_tum_poses(path, t, poses)
    else:
        raise DataError(f"{path}: unknown pose format '{fmt}'; use kitti or tum.")
    return path

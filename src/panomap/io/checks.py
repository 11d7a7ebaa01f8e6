"""Checks shared by every format: cheap ones on file sizes up front, content ones on read.

Each failure is a :class:`DataError` with one sentence naming the file and the problem.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.atomic import atomic_write
from panomap.io.labels import all_known, unknown_raw_ids

BIN_RECORD_BYTES = 16  # float32 x, y, z, remission
LABEL_RECORD_BYTES = 4  # uint32: semantic id low 16 bits, instance id high 16 bits


def bin_point_count(path: Path) -> int:
    """Points in a KITTI ``.bin`` from its size, refusing empty or truncated files."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):  # a folder's size would read as 256 points
        raise DataError(f"{path}: is not a file (a folder, or another kind of entry).")
    size = st.st_size
    if size == 0:
        raise DataError(f"{path}: the scan is empty (0 bytes).")
    if size % BIN_RECORD_BYTES:
        raise DataError(
            f"{path}: size {size} bytes is not a multiple of 16 (float32 x, y, z, remission),"
            " so the file is truncated or not a KITTI scan."
        )
    return size // BIN_RECORD_BYTES


def label_count(path: Path) -> int:
    """Labels in a ``.label`` file from its size."""
    size = os.stat(path).st_size
    if size % LABEL_RECORD_BYTES:
        raise DataError(f"{path}: size {size} bytes is not a multiple of 4 (uint32 labels).")
    return size // LABEL_RECORD_BYTES


def check_label_count(label_path: Path, n_labels: int, scan_path: Path, n_points: int) -> None:
    if n_labels != n_points:
        raise DataError(
            f"{label_path}: holds {n_labels} labels but its scan {Path(scan_path).name}"
            f" has {n_points} points."
        )


def check_points(path: Path, points: np.ndarray) -> None:
    """Refuse empty scans and NaN/inf coordinates."""
    if points.shape[0] == 0:
        raise DataError(f"{path}: the scan has no points.")
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        bad = int((~finite).sum())
        raise DataError(f"{path}: {bad} points have NaN or inf coordinates.")


def check_raw_ids(path: Path, semantic: np.ndarray) -> None:
    if all_known(semantic):
        return
    unknown = unknown_raw_ids(semantic)
    if unknown.size:
        shown = ", ".join(str(int(i)) for i in unknown[:8])
        more = " ..." if unknown.size > 8 else ""
        raise DataError(
            f"{path}: raw label ids {shown}{more} are not in the SemanticKITTI class table."
        )


def read_bin(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(points (N,3) float32, remission (N,) float32) from a KITTI ``.bin``, validated."""
    bin_point_count(path)
    data = np.fromfile(path, dtype=np.float32).reshape(-1, 4)
    points = np.ascontiguousarray(data[:, :3])
    check_points(path, points)
    return points, np.ascontiguousarray(data[:, 3])


def read_label(path: Path, scan_path: Path, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """(semantic, instance) uint16 arrays from a ``.label`` file, validated against its scan."""
    check_label_count(path, label_count(path), scan_path, n_points)
    raw = np.fromfile(path, dtype=np.uint32)
    semantic = (raw & 0xFFFF).astype(np.uint16)
    instance = (raw >> 16).astype(np.uint16)
    check_raw_ids(path, semantic)
    return semantic, instance


def scan_arrays(index: int, points: np.ndarray, remission: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) and remission (N,) as float32 for a writer, refusing unequal lengths."""
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    remission = np.asarray(remission, dtype=np.float32).reshape(-1)
    if remission.shape[0] != points.shape[0]:
        raise DataError(f"scan {index}: {remission.shape[0]} remissions for {len(points)} points.")
    return points, remission


def scan_label(index: int, semantic: np.ndarray, instance: np.ndarray | None, n_points: int
               ) -> np.ndarray:
    """The encoded ``.label`` array of a scan with ``n_points`` points, refusing other lengths."""
    label = encode_label(semantic, instance)
    if label.shape[0] != n_points:
        raise DataError(f"scan {index}: {label.shape[0]} labels for {n_points} points.")
    return label


def encode_label(semantic: np.ndarray, instance: np.ndarray | None) -> np.ndarray:
    semantic = np.asarray(semantic, dtype=np.uint32)
    inst = np.zeros_like(semantic) if instance is None else np.asarray(instance, dtype=np.uint32)
    if inst.shape != semantic.shape:
        raise DataError(f"instance ids {inst.shape} and semantic ids {semantic.shape} differ.")
    return (semantic & 0xFFFF) | (inst << 16)


def atomic_tofile(path: Path, array: np.ndarray) -> None:
    """Write an array's raw bytes atomically."""
    atomic_write(path, np.ascontiguousarray(array).tofile)

"""Pose and calibration files: KITTI (12 numbers a line), TUM (t x y z qx qy qz qw), calib.txt.

Readers raise :class:`DataError` with the file and line at fault; writers replace atomically so a
crash never leaves a half-written poses file behind.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from panomap.errors import DataError
from panomap.io.atomic import atomic_write_text


def _numbers(path: Path, lineno: int, words: list[str]) -> np.ndarray:
    try:
        return np.array([float(w) for w in words], dtype=np.float64)
    except ValueError:
        raise DataError(f"{path}: line {lineno} holds a non-numeric value.") from None


def _rows(path: Path) -> list[tuple[int, list[str]]]:
    """The non-empty, non-comment lines of a text file, split into words, with line numbers."""
    if not path.is_file():
        raise DataError(f"{path}: the file does not exist.")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise DataError(f"{path}: is a binary file, not a text file of numbers.") from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        words = line.split()
        if words and not words[0].startswith("#"):
            rows.append((lineno, words))
    return rows


def _check_finite(path: Path, values: np.ndarray) -> None:
    if not np.all(np.isfinite(values)):
        raise DataError(f"{path}: holds NaN or inf values.")


# No drive is farther than this from its frame's origin (UTM northings are ~1e7 m): a larger
# translation is a damaged file, and 1e30 m passed `info` and then overflowed in `map`.
MAX_TRANSLATION_M = 1e8


def _check_translations(path: Path, translations: np.ndarray) -> None:
    far = np.abs(translations).max(axis=-1) > MAX_TRANSLATION_M if len(translations) else []
    if np.any(far):
        i = int(np.argmax(far))
        raise DataError(f"{path}: the pose of scan {i} is {np.abs(translations[i]).max():.3g} m "
                        f"from the origin, beyond the {MAX_TRANSLATION_M:.0e} m any drive "
                        "reaches (a damaged file?).")


def read_kitti_poses(path: Path) -> np.ndarray:
    """(N, 4, 4) float64 poses from a KITTI file: row-major 3x4 matrices, one a line."""
    path = Path(path)
    poses = []
    for lineno, words in _rows(path):
        if len(words) != 12:
            raise DataError(
                f"{path}: line {lineno} has {len(words)} numbers, a KITTI pose needs 12."
            )
        pose = np.eye(4)
        pose[:3, :4] = _numbers(path, lineno, words).reshape(3, 4)
        poses.append(pose)
    out = np.array(poses, dtype=np.float64).reshape(-1, 4, 4)
    _check_finite(path, out)
    _check_translations(path, out[:, :3, 3])
    return out


# How far a pose file's rotation may be from orthonormal before it is refused rather than
# corrected: KITTI's 7-digit text is ~1e-6 off; a scaled or sheared matrix is a wrong file.
MAX_ORTHONORMAL_ERROR = 1e-3


def rotation_matrices(quats: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices from (N, 4) x, y, z, w quaternions.

    Every pose panomap reads goes through this one conversion (text poses after
    :func:`orthonormal_poses`, TUM files, a recording's /tf), so a pose read from a text file and
    the same pose read back from a recording that stores its quaternion are the same bits.
    """
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(quats, np.float64).reshape(-1, 4)).as_matrix()


def identity_poses(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` identity poses and their quaternions (x, y, z, w): scans read without poses."""
    quats = np.zeros((n, 4))
    quats[:, 3] = 1.0
    return np.tile(np.eye(4), (n, 1, 1)), quats


def orthonormal_poses(poses: np.ndarray, where: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """``poses`` with each rotation replaced by the nearest true rotation, and its quaternion.

    Returns ``(poses (N, 4, 4), quats (N, 4) x, y, z, w)`` with ``poses[:, :3, :3] ==
    rotation_matrices(quats)`` bit for bit; translations are kept as they are. The quaternion is
    what a recording stores (``panomap convert``), so the recording maps to the same bits.
    """
    from scipy.spatial.transform import Rotation

    poses = np.array(poses, dtype=np.float64).reshape(-1, 4, 4)
    if not len(poses):
        return poses, np.zeros((0, 4))
    rot = poses[:, :3, :3]
    det = np.linalg.det(rot)
    gram = np.abs(np.swapaxes(rot, 1, 2) @ rot - np.eye(3)).max(axis=(1, 2))
    bad = (det <= 0) | (gram > MAX_ORTHONORMAL_ERROR)
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(f"{where}: the pose of scan {i} has a rotation part that is not a "
                        f"rotation (determinant {det[i]:.4g}, max |R^T R - I| = {gram[i]:.2g}).")
    quats = Rotation.from_matrix(rot).as_quat()
    out = poses.copy()
    out[:, :3, :3] = rotation_matrices(quats)
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return out, quats


def write_kitti_poses(path: Path, poses: np.ndarray) -> None:
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    lines = [" ".join(f"{v:.9e}" for v in p[:3, :4].ravel()) for p in poses]
    atomic_write_text(Path(path), "\n".join(lines) + "\n")


def read_tum_poses(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (N,), poses (N, 4, 4)) from a TUM file: ``t tx ty tz qx qy qz qw``."""
    times, poses, _ = read_tum(path)
    return times, poses


def read_tum(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(timestamps (N,), poses (N, 4, 4), unit quaternions (N, 4) x, y, z, w) from a TUM file;
    ``poses[:, :3, :3] == rotation_matrices(quats)`` bit for bit."""
    path = Path(path)
    rows = []
    for lineno, words in _rows(path):
        if len(words) != 8:
            raise DataError(f"{path}: line {lineno} has {len(words)} numbers, a TUM pose needs 8.")
        rows.append(_numbers(path, lineno, words))
    data = np.array(rows, dtype=np.float64).reshape(-1, 8)
    _check_finite(path, data)
    _check_translations(path, data[:, 1:4])
    quat = data[:, 4:8]
    norms = np.linalg.norm(quat, axis=1)
    if np.any(norms < 1e-9):
        raise DataError(f"{path}: holds a zero quaternion.")
    quat = quat / norms[:, None]
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    if len(data):
        poses[:, :3, :3] = rotation_matrices(quat)
    poses[:, :3, 3] = data[:, 1:4]
    return data[:, 0], poses, quat


def write_tum_poses(path: Path, times: np.ndarray, poses: np.ndarray) -> None:
    from scipy.spatial.transform import Rotation

    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    quat = Rotation.from_matrix(poses[:, :3, :3]).as_quat()  # x, y, z, w
    lines = [
        " ".join(f"{v:.9f}" for v in (t, *p[:3, 3], *q))
        for t, p, q in zip(np.asarray(times, dtype=np.float64), poses, quat, strict=True)
    ]
    atomic_write_text(Path(path), "\n".join(lines) + "\n")


def detect_pose_format(path: Path) -> str:
    """``"kitti"`` or ``"tum"`` from the number of values on the first data line."""
    rows = _rows(Path(path))
    if not rows:
        raise DataError(f"{path}: the poses file is empty.")
    count = len(rows[0][1])
    if count == 12:
        return "kitti"
    if count == 8:
        return "tum"
    raise DataError(
        f"{path}: line {rows[0][0]} has {count} numbers, neither KITTI (12) nor TUM (8)."
    )


# KITTI odometry keys that hold 3x4 matrices; calib_time (a date) is tolerated and ignored.
_MATRIX_KEYS = ("P0", "P1", "P2", "P3", "Tr")


def read_calib(path: Path) -> dict[str, np.ndarray]:
    """The 4x4 matrices of a KITTI ``calib.txt``; ``Tr`` (cam0 from velodyne) must be present."""
    path = Path(path)
    calib: dict[str, np.ndarray] = {}
    for lineno, words in _rows(path):
        key = words[0].rstrip(":")
        if not words[0].endswith(":"):
            raise DataError(f"{path}: line {lineno} is not of the form 'KEY: values'.")
        if key == "calib_time":
            continue
        values = _numbers(path, lineno, words[1:])
        if values.size != 12:
            raise DataError(f"{path}: {key} has {values.size} numbers instead of 12.")
        mat = np.eye(4)
        mat[:3, :4] = values.reshape(3, 4)
        calib[key] = mat
    if "Tr" not in calib:
        raise DataError(f"{path}: has no 'Tr:' line (the velodyne-to-camera transform).")
    _check_finite(path, calib["Tr"])
    rot = calib["Tr"][:3, :3]
    if abs(np.linalg.det(rot)) < 1e-6:
        raise DataError(f"{path}: Tr has a singular rotation part.")
    # A rigid transform: Tr = 5 I once scaled every scan fivefold without a word.
    error = float(np.abs(rot.T @ rot - np.eye(3)).max())
    if error > MAX_ORTHONORMAL_ERROR or np.linalg.det(rot) < 0:
        raise DataError(f"{path}: Tr's rotation part is not a rotation (max |R^T R - I| = "
                        f"{error:.2g}, determinant {np.linalg.det(rot):.3g}).")
    _check_translations(path, calib["Tr"][None, :3, 3])
    return calib


# KITTI seq-00 camera projections; panomap uses no camera, but tools expect P0-P3 to exist.
_KITTI_P0 = (718.856, 0.0, 607.1928, 0.0, 0.0, 718.856, 185.2157, 0.0, 0.0, 0.0, 1.0, 0.0)


def write_calib_file(path: Path, tr_cam_from_velo: np.ndarray) -> None:
    tr = np.asarray(tr_cam_from_velo, dtype=np.float64).reshape(4, 4)
    p0 = " ".join(f"{v:.12e}" for v in _KITTI_P0)
    lines = [f"{key}: {p0}" for key in _MATRIX_KEYS[:4]]
    lines.append("Tr: " + " ".join(f"{v:.12e}" for v in tr[:3, :4].ravel()))
    atomic_write_text(Path(path), "\n".join(lines) + "\n")


def lidar_from_camera_poses(cam_poses: np.ndarray, tr: np.ndarray) -> np.ndarray:
    """World-from-LiDAR poses from KITTI cam0 poses: ``inv(Tr) @ P @ Tr``."""
    return np.linalg.inv(tr) @ cam_poses @ tr


def camera_from_lidar_poses(lidar_poses: np.ndarray, tr: np.ndarray) -> np.ndarray:
    """KITTI cam0 poses from world-from-LiDAR poses: ``Tr @ pose @ inv(Tr)``."""
    return tr @ lidar_poses @ np.linalg.inv(tr)


def trajectory_length_m(poses: np.ndarray) -> float:
    """Summed distance between consecutive pose positions."""
    positions = np.asarray(poses)[:, :3, 3]
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())

"""``sensor_msgs/PointCloud2`` to and from numpy, for every ROS container (ROS 1, ROS 2, MCAP).

A decoded message from ``rosbags`` or ``mcap-ros2-support`` is any object with the PointCloud2
attributes (``fields``, ``point_step``, ``data`` ...), so one decoder serves both. The points are
read through a structured numpy view of the byte buffer, never point by point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from panomap.errors import DataError
from panomap.io import checks

# sensor_msgs/PointField datatypes.
_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_DATATYPE_OF = {np.dtype(v).str[1:]: k for k, v in _DTYPES.items()}
# What drivers call the return strength, in order of preference (Ouster: reflectivity, signal).
REMISSION_FIELDS = ("intensity", "remission", "reflectance", "reflectivity", "signal")


@dataclass
class CloudArrays:
    points: np.ndarray  # (N, 3) float32
    remission: np.ndarray  # (N,) float32
    semantic: np.ndarray | None  # (N,) uint16 raw SemanticKITTI ids
    instance: np.ndarray | None  # (N,) uint16


def field_names(msg) -> list[str]:
    return [f.name for f in msg.fields]


def has_labels(names: list[str]) -> bool:
    return "label" in names or "semantic" in names


def cloud_dtype(msg, where: str) -> np.dtype:
    """The structured dtype of one point, with the message's offsets and point_step."""
    names, formats, offsets = [], [], []
    order = ">" if msg.is_bigendian else "<"
    for f in msg.fields:
        if f.datatype not in _DTYPES:
            raise DataError(f"{where}: field '{f.name}' has unknown PointField datatype "
                            f"{f.datatype}.")
        count = max(int(f.count), 1)
        names.append(f.name)
        base = order + _DTYPES[f.datatype]
        formats.append(base if count == 1 else (base, (count,)))
        offsets.append(int(f.offset))
    try:
        return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                         "itemsize": int(msg.point_step)})
    except ValueError as err:
        raise DataError(f"{where}: the PointCloud2 fields do not fit its point_step "
                        f"({err}).") from None


def decode_cloud(msg, where: str) -> CloudArrays:
    """Points, remission and (when a ``label`` or ``semantic`` field exists) labels.

    Points with NaN or inf coordinates are dropped: organised clouds (Ouster, Velodyne drivers)
    mark missing returns that way. Labels follow the SemanticKITTI ``.label`` encoding when they
    come as one uint32 ``label`` field (semantic id low 16 bits, instance id high 16 bits).
    """
    names = field_names(msg)
    missing = [c for c in "xyz" if c not in names]
    if missing:
        raise DataError(f"{where}: the PointCloud2 has no {', '.join(missing)} field "
                        f"(fields: {', '.join(names) or 'none'}).")
    dtype = cloud_dtype(msg, where)
    height, width = int(msg.height), int(msg.width)
    row_step = int(msg.row_step)
    raw = np.frombuffer(memoryview(msg.data), dtype=np.uint8)
    if row_step < width * dtype.itemsize or raw.size < height * row_step:
        raise DataError(f"{where}: the PointCloud2 holds {raw.size} bytes, fewer than its "
                        f"{height} rows of {row_step} bytes.")
    # Rows may be padded past width * point_step, so view row by row and drop the padding.
    rows = raw[: height * row_step].reshape(height, row_step)[:, : width * dtype.itemsize]
    cloud = np.ascontiguousarray(rows).view(dtype).reshape(-1)
    points = np.column_stack([cloud["x"], cloud["y"], cloud["z"]]).astype(np.float32)
    keep = np.isfinite(points).all(axis=1)
    cloud, points = cloud[keep], points[keep]
    checks.check_points(where, points)
    rem_name = next((n for n in REMISSION_FIELDS if n in names), None)
    remission = (np.zeros(len(points), np.float32) if rem_name is None
                 else cloud[rem_name].astype(np.float32).reshape(len(points), -1)[:, 0])
    semantic = instance = None
    if "label" in names:
        label = cloud["label"].astype(np.uint32)
        semantic, instance = (label & 0xFFFF).astype(np.uint16), (label >> 16).astype(np.uint16)
    elif "semantic" in names:
        semantic = cloud["semantic"].astype(np.uint16)
        instance = (cloud["instance"].astype(np.uint16) if "instance" in names
                    else np.zeros(len(points), np.uint16))
    if semantic is not None:
        checks.check_raw_ids(where, semantic)
    return CloudArrays(np.ascontiguousarray(points), np.ascontiguousarray(remission),
                       semantic, instance)


@dataclass
class EncodedCloud:
    """The PointCloud2 attributes besides the header, ready for any container's message type."""

    fields: list[tuple[str, int, int, int]]  # name, offset, datatype, count
    point_step: int
    width: int
    data: np.ndarray  # uint8 bytes


def encode_cloud(points: np.ndarray, remission: np.ndarray, semantic: np.ndarray | None = None,
                 instance: np.ndarray | None = None) -> EncodedCloud:
    """x, y, z, intensity as float32 (and a SemanticKITTI-encoded uint32 ``label``), dense."""
    points, remission = checks.scan_arrays(0, points, remission)
    spec = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")]
    if semantic is not None:
        spec.append(("label", "u4"))
    rec = np.empty(len(points), dtype=np.dtype(spec).newbyteorder("<"))
    rec["x"], rec["y"], rec["z"] = points.T
    rec["intensity"] = remission
    if semantic is not None:
        rec["label"] = checks.scan_label(0, semantic, instance, len(points))
    fields = [(name, rec.dtype.fields[name][1], _DATATYPE_OF[np.dtype(fmt).str[1:]], 1)
              for name, fmt in spec]
    return EncodedCloud(fields, rec.dtype.itemsize, len(points),
                        np.frombuffer(rec.tobytes(), dtype=np.uint8))

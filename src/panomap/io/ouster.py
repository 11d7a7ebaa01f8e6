"""Ouster captures: a ``.pcap`` of lidar packets and its JSON sensor metadata, via ``ouster-sdk``.

``CAPTURE.pcap`` is read with the metadata ``CAPTURE.json`` beside it (or the only ``.json`` in
its folder). Each lidar frame becomes a scan: the SDK's XYZ look-up table turns the range image
into sensor-frame points (returns with range 0 are dropped) and REFLECTIVITY is the remission.
A capture holds no poses, so it is mapped with ``--odometry kiss-icp``.

Frames are read in order from the packets; indexing forwards continues the pass and indexing
backwards starts a new one, which suits the trainer's increasing keyframe order. This reader is
the optional extra ``panomap[sensors]``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io import checks
from panomap.io.atomic import atomic_write, atomic_write_text
from panomap.io.base import CaptureReader, Scan
from panomap.io.extras import require


def metadata_path(pcap: Path) -> Path | None:
    pcap = Path(pcap)
    same = pcap.with_suffix(".json")
    if same.is_file():
        return same
    others = sorted(pcap.parent.glob("*.json"))
    return others[0] if len(others) == 1 else None


def is_ouster_capture(path: Path) -> bool:
    path = Path(path)
    return path.is_file() and path.suffix == ".pcap" and metadata_path(path) is not None


class OusterCapture(CaptureReader):
    """``--dataloader ouster``: the frames of an Ouster pcap, every pose the identity."""

    name: ClassVar[str] = "ouster"

    @classmethod
    def detect(cls, path: Path) -> bool:
        return is_ouster_capture(path)

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 require_poses: bool = True) -> None:
        require("ouster.sdk", "sensors", "reading Ouster captures")
        self._root = Path(root)
        if not self._root.is_file():
            raise DataError(f"{self._root}: no such Ouster capture (.pcap) file.")
        self.meta = metadata_path(self._root)
        if self.meta is None:
            raise DataError(f"{self._root}: has no JSON sensor metadata beside it "
                            f"({self._root.with_suffix('.json').name}).")
        self._index_frames("an Ouster", require_poses, f"lidar frame for {self.meta.name}")

    def _open(self):
        from ouster.sdk import open_source

        try:
            return open_source(str(self._root), meta=[str(self.meta)])
        except Exception as err:  # the SDK wraps its parse errors in SourceURLException
            raise DataError(f"{self._root}: ouster-sdk cannot read it with {self.meta.name} "
                            f"({' '.join(str(err).split())}).") from None

    def _frames(self) -> Iterator[tuple[float, object]]:
        """(first column timestamp in s, frame) of every frame, in capture order."""
        import ouster.sdk.core as core

        source = self._open()
        self.info = source.sensor_info[0]
        for item in source:
            frame = item if isinstance(item, core.LidarFrame) else item[0]
            if frame is None:
                continue
            stamps = frame.timestamp[frame.timestamp > 0]
            yield (float(stamps[0]) * 1e-9 if len(stamps) else 0.0), frame

    def __getitem__(self, index: int) -> Scan:
        import ouster.sdk.core as core

        index = self._checked_index(index)
        frame = self._frame(index, "frame")
        xyz = core.XYZLut(self.info)(frame).reshape(-1, 3)
        rng = frame.field(core.ChanField.RANGE).reshape(-1)
        rem = frame.field(core.ChanField.REFLECTIVITY).reshape(-1).astype(np.float32)
        keep = rng > 0
        points = xyz[keep].astype(np.float32)
        checks.check_points(f"{self._root} frame {index}", points)
        return Scan(index, points, rem[keep], self._poses[index].copy(), path=self._root)


def write_ouster_capture(pcap: Path, ranges_mm: list[np.ndarray],
                         reflectivity: list[np.ndarray] | None = None, mode: str = "512x10"
                         ) -> tuple[Path, Path]:
    """Write range images (H, W) as an Ouster capture of a default OS-1-64 plus its metadata.

    For tests and for simulated data: the SDK's own packet writer, so the reader sees what a
    sensor would have sent. Returns (pcap, json).
    """
    require("ouster.sdk", "sensors", "writing Ouster captures")
    import ouster.sdk.core as core
    from ouster.sdk import pcap as opcap

    info = core.SensorInfo.from_default(core.LidarMode(mode))
    info.config.udp_port_lidar, info.config.udp_port_imu = 7502, 7503
    info.config.lidar_mode = core.LidarMode(mode)
    info.config.udp_profile_lidar = info.format.udp_profile_lidar
    fmt = core.PacketFormat(info)
    packets = []
    for i, rng in enumerate(ranges_mm):
        frame = core.LidarFrame(info)
        if rng.shape != (frame.h, frame.w):
            raise DataError(f"{pcap}: range image {i} is {rng.shape}, the sensor's is "
                            f"{(frame.h, frame.w)}.")
        frame.field(core.ChanField.RANGE)[:] = rng
        if reflectivity is not None:
            frame.field(core.ChanField.REFLECTIVITY)[:] = reflectivity[i]
        frame.status[:] = 1  # every column valid
        frame.measurement_id[:] = np.arange(frame.w)
        frame.timestamp[:] = int((1.0 + 0.1 * i) * 1e9) + np.arange(frame.w) * 100_000 // frame.w
        frame.frame_id = i
        packets += core.frame_to_packets(frame, fmt, info.init_id, int(info.sn))
    atomic_write(Path(pcap), lambda tmp: opcap.record(packets, str(tmp)), suffix=".pcap")
    meta = Path(pcap).with_suffix(".json")
    atomic_write_text(meta, info.to_json_string())
    return Path(pcap), meta


def sensor_shape(mode: str = "512x10") -> tuple[int, int]:
    """(H, W) of the default OS-1-64 in ``mode``."""
    require("ouster.sdk", "sensors", "writing Ouster captures")
    import ouster.sdk.core as core

    f = core.LidarFrame(core.SensorInfo.from_default(core.LidarMode(mode)))
    return f.h, f.w

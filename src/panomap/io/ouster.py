"""Ouster recordings through ``ouster-sdk``: the frame-to-scan conversion they share, and the
pcap capture (a ``.pcap`` of lidar packets with its JSON sensor metadata).

The metadata of ``CAPTURE.pcap`` is ``--metadata FILE``, else ``CAPTURE.json`` beside it; that
JSON must have Ouster metadata's keys. Whether the pcap is an Ouster capture is told from its own
packets (:mod:`panomap.io.sniff`), never from a JSON nearby. OSF files and ouster_ros packet bags
(:mod:`panomap.io.ouster_osf`, :mod:`panomap.io.ouster_bag`) carry their metadata inside.

Each lidar frame becomes a scan: the SDK's XYZ look-up table turns the range image into
sensor-frame points (returns with range 0 are dropped) and REFLECTIVITY is the remission. A
frame whose valid columns cover less than the given share of its column window (ouster-sdk's
``complete()`` is the all-columns case) is partial and dropped unless kept. A recording holds no
poses, so it is mapped with ``--odometry kiss-icp``. Frames are read in order; indexing forwards
continues the pass and backwards starts a new one, which suits the trainer's keyframe order.
These readers are the optional extra ``panomap[sensors]``.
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
from panomap.io.sniff import is_ouster_json, pcap_payload_sizes

FRAME_OPTIONS = ("keep_partial_frames", "min_frame_rotation_share")


def column_share(frame, info) -> float:
    """The share of the sensor's column window that holds valid columns in ``frame``."""
    first, last = info.format.column_window
    window = (last - first) % frame.w + 1
    return float(min(1.0, np.count_nonzero(frame.status & 1) / window))


class OusterRecording(CaptureReader):
    """Frames read with ouster-sdk; subclasses say how to open the source (``_open``)."""

    options: ClassVar[tuple[str, ...]] = FRAME_OPTIONS
    what: ClassVar[str] = "Ouster recording"

    def _open_recording(self, root: Path | str, require_poses: bool,
                        min_frame_rotation_share: float | None,
                        keep_partial_frames: bool | None) -> None:
        require("ouster.sdk", "sensors", f"reading an {self.what}")
        self._root = Path(root)
        if not self._root.exists():
            raise DataError(f"{self._root}: no such {self.what}.")
        self._index_frames(f"an {self.what}", require_poses, "lidar frame",
                           min_frame_rotation_share, bool(keep_partial_frames))

    def _open(self):
        raise NotImplementedError

    def _open_sdk(self, url: str, **kwargs):
        from ouster.sdk import open_source

        try:
            return open_source(url, **kwargs)
        except Exception as err:  # the SDK wraps its parse errors in SourceURLException
            raise DataError(f"{self._root}: ouster-sdk cannot read it "
                            f"({' '.join(str(err).split())}).") from None

    def _frames(self) -> Iterator[tuple[float, object, float]]:
        """(first column timestamp in s, frame, column share) of every frame, in order."""
        import ouster.sdk.core as core

        source = self._open()
        self.info = source.sensor_info[0]
        fmt = self.info.format
        self.sensor = (f"Ouster {self.info.prod_line} ({fmt.pixels_per_column} beams x "
                       f"{fmt.columns_per_frame} columns, {self.info.config.lidar_mode}, "
                       f"{fmt.udp_profile_lidar})")
        try:
            for item in source:
                frame = item if isinstance(item, core.LidarFrame) else item[0]
                if frame is None:
                    continue
                self.fields = tuple(frame.fields)
                stamps = frame.timestamp[frame.timestamp > 0]
                yield ((float(stamps[0]) * 1e-9 if len(stamps) else 0.0), frame,
                       column_share(frame, self.info))
        except DataError:
            raise
        except Exception as err:  # a truncated file: the SDK raises RuntimeError
            raise DataError(f"{self._root}: ouster-sdk stopped reading it "
                            f"({' '.join(str(err).split())}).") from None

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


def lidar_packet_size(meta: Path) -> int | None:
    """The lidar packet size the sensor metadata ``meta`` describes (None if unreadable)."""
    import ouster.sdk.core as core

    try:
        return core.PacketFormat(core.SensorInfo(Path(meta).read_text())).lidar_packet_size
    except Exception:  # the SDK raises RuntimeError/ValueError on a JSON it cannot parse
        return None


def find_metadata(pcap: Path) -> Path:
    """The metadata of ``pcap`` when --metadata is not given: ``CAPTURE.json``, else the one
    Ouster metadata JSON in its folder whose lidar packets have the size the capture's have
    (matched on content, so a stray JSON or a Velodyne capture's neighbour is never taken)."""
    same = pcap.with_suffix(".json")
    if same.is_file():
        return same
    sizes = pcap_payload_sizes(pcap)
    fits = [j for j in sorted(pcap.parent.glob("*.json"))
            if is_ouster_json(j) and lidar_packet_size(j) in sizes]
    if len(fits) == 1:
        return fits[0]
    which = (f"{len(fits)} JSON files there fit its packets ({', '.join(j.name for j in fits)})"
             if fits else f"no JSON there is Ouster metadata for its packets ({same.name} is "
             "not there)")
    raise DataError(f"{pcap}: {which}; name its sensor metadata with --metadata FILE.")


class OusterCapture(OusterRecording):
    """``--dataloader ouster``: the frames of an Ouster pcap, every pose the identity."""

    name: ClassVar[str] = "ouster"
    options: ClassVar[tuple[str, ...]] = ("metadata", *FRAME_OPTIONS)
    what: ClassVar[str] = "Ouster capture"

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 metadata: Path | str | None = None, require_poses: bool = True,
                 min_frame_rotation_share: float | None = None,
                 keep_partial_frames: bool | None = None) -> None:
        require("ouster.sdk", "sensors", "reading Ouster captures")
        root = Path(root)
        if not root.is_file():
            raise DataError(f"{root}: no such Ouster capture (.pcap) file.")
        self.meta = find_metadata(root) if metadata is None else Path(metadata)
        if not self.meta.is_file():
            raise DataError(f"{self.meta}: no such metadata file (--metadata).")
        if not is_ouster_json(self.meta):
            raise DataError(f"{self.meta}: is not Ouster sensor metadata (a JSON with "
                            "beam_altitude_angles and lidar_mode, or sensor_info).")
        size = lidar_packet_size(self.meta)
        sizes = pcap_payload_sizes(root)
        if size not in sizes:
            raise DataError(f"{root}: {self.meta.name} describes {size}-byte lidar packets and "
                            f"the capture has none (its UDP payloads: "
                            f"{', '.join(map(str, sorted(sizes)))} bytes); name the sensor's "
                            "metadata with --metadata FILE.")
        self._open_recording(root, require_poses, min_frame_rotation_share, keep_partial_frames)

    def _open(self):
        return self._open_sdk(str(self._root), meta=[str(self.meta)])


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

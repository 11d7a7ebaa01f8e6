"""Velodyne captures: a ``.pcap`` of HDL-32E / VLP-16 / Puck / VLP-32C / VLS-128 / HDL-64E
packets, decoded with ``velodyne-decoder`` (the optional extra ``panomap[sensors]``).

A ``.pcap`` (or ``.pcapng``, read with dpkt) is a Velodyne capture when its own packets are
1206-byte Velodyne data packets
(:mod:`panomap.io.sniff`); the model is told from the product byte of the first one (HDL-64E
packets carry none: velodyne-decoder reads their model and calibration from the status bytes).
Each rotation is a scan (x, y, z in the sensor
frame, intensity as remission); a rotation whose points cover less than the given share of the
360 one-degree azimuth bins (a capture that starts or stops mid-turn) is partial and dropped
unless kept. A capture holds no poses, so it is mapped with ``--odometry kiss-icp``. Frames are
read in order, as for Ouster captures. :mod:`panomap.io.velodyne_bag` reads VelodyneScan bags.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io import checks
from panomap.io.atomic import atomic_write_bytes
from panomap.io.base import CaptureReader, Scan
from panomap.io.extras import require
from panomap.io.sniff import (
    VELODYNE_PACKET_BYTES,
    VLI16_PACKET_BYTES,
    pcap_payload_sizes,
)

PACKET_BYTES = VELODYNE_PACKET_BYTES
# Product id (the packet's last byte) -> velodyne_decoder model name. The Puck LITE (0x23)
# fires like a VLP-16.
MODELS = {0x21: "HDL32E", 0x22: "VLP16", 0x23: "VLP16", 0x24: "PuckHiRes", 0x28: "VLP32C",
          0xA1: "VLS128"}
PCAP_SUFFIXES = (".pcap", ".pcapng")
FIELDS = ("x", "y", "z", "intensity", "time", "column", "ring", "return_type")
FRAME_OPTIONS = ("keep_partial_frames", "min_frame_rotation_share")


def azimuth_share(points: np.ndarray) -> float:
    """The share of the 360 one-degree azimuth bins that hold a point: how much of a rotation
    the frame covers (a full turn has returns all round, if only from the ground)."""
    if len(points) == 0:
        return 0.0
    deg = np.degrees(np.arctan2(points[:, 1], points[:, 0])) % 360.0
    return float(np.unique(deg.astype(np.int64) % 360).size / 360.0)


def model_of(packet: bytes, where: str) -> str:
    """The velodyne-decoder model of a data packet, from its product id."""
    product = packet[-1]
    if product not in MODELS:
        raise DataError(f"{where}: Velodyne product id 0x{product:02x} is not one of "
                        f"{', '.join(f'0x{k:02x} {v}' for k, v in MODELS.items())}.")
    return MODELS[product]


def hdl64e_model(pcap: Path) -> tuple[str, object]:
    """(model name, calibration) of an HDL-64E S2/S3 capture, read by velodyne-decoder from the
    status bytes the packets carry instead of a product id; one sentence if it is none."""
    import velodyne_decoder as vd

    try:
        model, calibration = vd.hdl64e.detect_hdl64e(str(pcap))
    except (ValueError, KeyError, IndexError) as err:
        raise DataError(f"{pcap}: looks like an HDL-64E capture, but velodyne-decoder cannot "
                        f"read its calibration from the status bytes ({err}).") from None
    if model is None:
        first = first_packets(pcap)[0][-1]
        raise DataError(f"{pcap}: Velodyne product id 0x{first:02x} is not one of "
                        f"{', '.join(f'0x{k:02x} {v}' for k, v in MODELS.items())}, and the "
                        "packets are no HDL-64E's.")
    return model.name, calibration


def udp_payloads(path: Path) -> Iterator[tuple[float, bytes]]:
    """(capture time in s, innermost payload) of every packet of a pcap or pcapng file, read
    with dpkt's UniversalReader (velodyne-decoder's own ``read_pcap`` takes pcap only)."""
    import dpkt

    with open(path, "rb") as f:
        try:
            for ts, buf in dpkt.pcap.UniversalReader(f):
                try:
                    data = dpkt.ethernet.Ethernet(buf)
                except dpkt.dpkt.UnpackError:
                    continue  # not an Ethernet frame: no lidar packet in it
                while hasattr(data, "data"):
                    data = data.data
                yield float(ts), bytes(data)
        except (ValueError, dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError) as err:
            raise DataError(f"{path}: is not a readable pcap file ({err}).") from None


def first_packets(path: Path, count: int = 1) -> list[bytes]:
    out = []
    for _, data in udp_payloads(path):
        if len(data) == PACKET_BYTES:
            out.append(data)
            if len(out) == count:
                break
    return out


class VelodyneCapture(CaptureReader):
    """``--dataloader velodyne``: the rotations of a Velodyne pcap, every pose the identity."""

    name: ClassVar[str] = "velodyne"
    options: ClassVar[tuple[str, ...]] = FRAME_OPTIONS
    fields = FIELDS

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 require_poses: bool = True, min_frame_rotation_share: float | None = None,
                 keep_partial_frames: bool | None = None) -> None:
        require("velodyne_decoder", "sensors", "reading Velodyne captures")
        self._root = Path(root)
        if not self._root.is_file():
            raise DataError(f"{self._root}: no such Velodyne capture (.pcap) file.")
        packets = first_packets(self._root)
        if not packets and pcap_payload_sizes(self._root).get(VLI16_PACKET_BYTES):
            raise DataError(f"{self._root}: holds {VLI16_PACKET_BYTES}-byte Velodyne packets (a "
                            "VLI-16's), which velodyne-decoder cannot decode; it reads the "
                            f"{PACKET_BYTES}-byte data packets of the other models.")
        if not packets:
            raise DataError(f"{self._root}: holds no {PACKET_BYTES}-byte Velodyne data packet.")
        self.calibration = None
        if packets[0][-1] in MODELS:
            self.model = model_of(packets[0], str(self._root))
        else:  # no product byte: an HDL-64E, whose calibration is in its status bytes
            self.model, self.calibration = hdl64e_model(self._root)
        self.sensor = f"Velodyne {self.model}"
        self._index_frames("a Velodyne capture", require_poses, f"{self.model} rotation",
                           min_frame_rotation_share, bool(keep_partial_frames))

    def _frames(self) -> Iterator[tuple[float, np.ndarray, float]]:
        import velodyne_decoder as vd

        cfg = vd.Config(model=getattr(vd.Model, self.model))
        if self.calibration is not None:
            cfg.calibration = self.calibration
        decoder = vd.StreamDecoder(cfg)  # as vd.read_pcap does, fed from pcap or pcapng
        try:
            for host_s, data in udp_payloads(self._root):
                if len(data) != PACKET_BYTES:
                    continue
                result = decoder.decode(host_s, data)
                if result is not None:
                    yield rotation(*result)
            result = decoder.finish()
            if result is not None:
                yield rotation(*result)
        except (ValueError, RuntimeError, struct.error) as err:
            raise DataError(f"{self._root}: velodyne-decoder cannot read it ({err}).") from None

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        cloud = self._frame(index, "rotation")
        return cloud_scan(cloud, index, self._poses[index], self._root,
                          f"{self._root} rotation {index}")


def rotation(stamp, points: np.ndarray) -> tuple[float, np.ndarray, float]:
    """One decoded rotation as a capture frame: (time s, velodyne-decoder's points, share of
    the azimuth they cover); the stamp is velodyne-decoder's (its device time where it has one)."""
    return float(getattr(stamp, "device", stamp)), points, azimuth_share(points)


def cloud_scan(cloud: np.ndarray, index: int, pose: np.ndarray, root: Path, where: str) -> Scan:
    """A scan from velodyne-decoder's (N, 8) float array (x, y, z, intensity, ...)."""
    points = np.ascontiguousarray(cloud[:, :3], dtype=np.float32)
    checks.check_points(where, points)
    return Scan(index, points, cloud[:, 3].astype(np.float32), pose.copy(), path=root)


# VLP-16 laser order: elevation of each of the 16 channels of a firing, in degrees.
VLP16_ELEVATION_DEG = (-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15)


def write_vlp16_capture(path: Path, distances_m: np.ndarray, rotations: float = 3,
                        start_s: float = 1000.0, intensity: int = 100) -> Path:
    """A VLP-16 pcap at 10 Hz: every firing of laser ``k`` returns ``distances_m[k]``.

    For tests: the packets follow the VLP-16 manual (12 blocks of 0xFFEE, azimuth in 0.01 deg
    and 32 returns of 2 mm distance + reflectivity, then the microsecond timestamp, return mode
    0x37 and product id 0x22) and go into Ethernet/IP/UDP frames on port 2368 with ``dpkt``.
    """
    import io
    import socket

    import dpkt

    dist = np.asarray(distances_m, np.float64).reshape(16)
    returns = b"".join(struct.pack("<HB", int(round(d / 0.002)), intensity) for d in dist) * 2
    t, azimuth = start_s, 0
    with io.BytesIO() as f:  # a few hundred kB; written in one atomic step below
        writer = dpkt.pcap.Writer(f)
        # 75 packets x 12 blocks x 0.4 deg = one rotation; a fraction ends mid-turn.
        for _ in range(int(round(rotations * 75))):
            blocks = b"".join(b"\xff\xee" + struct.pack("<H", (azimuth + 40 * b) % 36000)
                              + returns for b in range(12))
            data = blocks + struct.pack("<I", int(t * 1e6) % 3_600_000_000) + bytes([0x37, 0x22])
            udp = dpkt.udp.UDP(sport=2368, dport=2368, data=data)
            udp.ulen = len(udp)
            ip = dpkt.ip.IP(src=socket.inet_aton("192.168.1.201"),
                            dst=socket.inet_aton("255.255.255.255"), p=dpkt.ip.IP_PROTO_UDP,
                            data=udp)
            ip.len = len(ip)
            eth = dpkt.ethernet.Ethernet(src=b"\x00" * 6, dst=b"\xff" * 6,
                                         type=dpkt.ethernet.ETH_TYPE_IP, data=ip)
            writer.writepkt(bytes(eth), ts=t)
            t += 0.1 / 75
            azimuth += 480
        return atomic_write_bytes(Path(path), f.getvalue())

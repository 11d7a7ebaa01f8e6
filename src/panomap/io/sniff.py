"""What a file holds, told from its own bytes: a pcap's UDP payload sizes, a bag's message
types, a JSON's keys, OSF's magic. Detection (:mod:`panomap.io.registry`) decides from these
alone; a file beside the one named is never evidence of its format.

Each probe is cheap (a pcap's first packets, a bag's index) and returns an empty answer, never
an error, for a file it cannot read: the reader that is then chosen says what is wrong.
"""

from __future__ import annotations

import importlib.util
import json
from functools import lru_cache
from pathlib import Path

# Velodyne data packets: 1206 bytes (HDL-32E, VLP-16, VLP-32C, VLS-128; velodyne-decoder's
# PACKET_SIZE). Position packets (512 bytes) carry no points.
VELODYNE_PACKET_BYTES = 1206
# The VLI-16's 1212-byte packets: recognised, so that the Velodyne reader refuses them by name
# (velodyne-decoder 3.1 has no decoder for them).
VLI16_PACKET_BYTES = 1212
PROBE_PACKETS = 200
OSF_MAGIC = b"OSF"  # bytes 8..11 of an OSF file (a FlatBuffers file identifier)
OUSTER_PACKET_TYPES = ("ouster_ros/PacketMsg", "ouster_sensor_msgs/PacketMsg")
VELODYNE_SCAN_TYPE = "velodyne_msgs/VelodyneScan"
CLOUD_TYPE = "sensor_msgs/PointCloud2"
# Keys every Ouster sensor-metadata JSON has, in the legacy (flat) or the nested layout.
OUSTER_JSON_KEYS = ({"beam_altitude_angles", "lidar_mode"}, {"sensor_info", "lidar_data_format"})


def _has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


@lru_cache(maxsize=1)
def ouster_lidar_packet_sizes() -> frozenset[int]:
    """Every lidar packet size an Ouster sensor sends (each UDP profile at 16-128 beams), as
    ouster-sdk's PacketFormat computes it; empty without ouster-sdk."""
    if not _has("ouster.sdk"):
        return frozenset()
    import ouster.sdk.core as core

    info = core.SensorInfo.from_default(core.LidarMode("1024x10"))
    sizes = set()
    for name, profile in core.UDPProfileLidar.__members__.items():
        if name in ("UNKNOWN", "OFF"):
            continue
        for beams in (16, 32, 64, 128):
            info.format.udp_profile_lidar, info.format.pixels_per_column = profile, beams
            try:
                sizes.add(core.PacketFormat(info).lidar_packet_size)
            except Exception:  # a profile this beam count cannot have; others remain
                continue
    return frozenset(sizes)


def pcap_payload_sizes(path: Path) -> dict[int, int]:
    """UDP payload size -> count over the first packets of a pcap (IP fragments reassembled),
    read with ouster-sdk's stream info, else dpkt; empty if it is not a readable pcap."""
    path = Path(path)
    if not path.is_file():
        return {}
    if _has("ouster.sdk"):
        import ouster.sdk._bindings.pcap as opcap

        try:
            info = opcap.get_stream_info(str(path), PROBE_PACKETS)
        except Exception:  # not a pcap: the SDK raises RuntimeError
            return {}
        sizes: dict[int, int] = {}
        for stream in info.udp_streams.values():
            for size, count in dict(stream.payload_size_counts).items():
                sizes[int(size)] = sizes.get(int(size), 0) + int(count)
        return sizes
    return _dpkt_payload_sizes(path)


def _dpkt_payload_sizes(path: Path) -> dict[int, int]:
    if not _has("dpkt"):
        return {}
    import dpkt

    sizes: dict[int, int] = {}
    with open(path, "rb") as f:
        try:
            for n, (_, buf) in enumerate(dpkt.pcap.Reader(f)):
                if n == PROBE_PACKETS:
                    break
                udp = getattr(getattr(dpkt.ethernet.Ethernet(buf), "data", None), "data", None)
                if isinstance(udp, dpkt.udp.UDP):
                    sizes[udp.ulen - 8] = sizes.get(udp.ulen - 8, 0) + 1
        except (ValueError, dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError):
            return sizes
    return sizes


def pcap_kinds(path: Path) -> set[str]:
    """Which sensors' lidar packets a pcap holds: "ouster", "velodyne" (both, or neither)."""
    sizes = pcap_payload_sizes(path)
    kinds = set()
    if sizes.get(VELODYNE_PACKET_BYTES) or sizes.get(VLI16_PACKET_BYTES):
        kinds.add("velodyne")
    if set(sizes) & ouster_lidar_packet_sizes():
        kinds.add("ouster")
    elif sizes and not kinds and not _has("ouster.sdk"):
        kinds.add("ouster")  # cannot tell without the SDK: its reader names the extra to install
    return kinds


def is_osf(path: Path) -> bool:
    path = Path(path)
    if not path.is_file():
        return False
    with open(path, "rb") as f:
        head = f.read(12)
    return head[8:11] == OSF_MAGIC


def is_ouster_json(path: Path) -> bool:
    """A JSON file whose keys are those of Ouster sensor metadata."""
    try:
        keys = set(json.loads(Path(path).read_text()))
    except (OSError, ValueError, TypeError, UnicodeDecodeError):
        return False
    return any(want <= keys for want in OUSTER_JSON_KEYS)


def _kind(msgtype: str) -> str:
    return msgtype.replace("/msg/", "/")


def bag_types(path: Path) -> dict[str, str]:
    """Topic -> message type (ROS 1 spelling) of a ROS 1/ROS 2 bag or MCAP file, from its index;
    empty if it cannot be opened. Cached per file version: detection asks once per reader."""
    path = Path(path)
    try:
        stat = (path / "metadata.yaml" if path.is_dir() else path).stat()
    except OSError:
        return {}
    return dict(_bag_types(str(path), stat.st_mtime_ns, stat.st_size))


@lru_cache(maxsize=16)
def _bag_types(name: str, mtime_ns: int, size: int) -> tuple[tuple[str, str], ...]:
    path = Path(name)
    return tuple(sorted(_read_bag_types(path).items()))


def _read_bag_types(path: Path) -> dict[str, str]:
    try:
        if path.is_file() and path.suffix == ".mcap":
            if not _has("mcap"):
                return {}
            from mcap.reader import make_reader

            with open(path, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is None:
                return {}
            return {ch.topic: _kind(summary.schemas[ch.schema_id].name)
                    for ch in summary.channels.values() if ch.schema_id in summary.schemas}
        if not _has("rosbags"):
            return {}
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        # Only the connections are read; the typestore spares the warning on old ROS 2 bags.
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            return {c.topic: _kind(c.msgtype) for c in reader.connections}
    except Exception:  # rosbags/mcap raise their own errors for a damaged bag; the reader says
        return {}


def bag_has(path: Path, msgtypes: tuple[str, ...] | str) -> bool:
    want = (msgtypes,) if isinstance(msgtypes, str) else msgtypes
    return any(t in want for t in bag_types(path).values())

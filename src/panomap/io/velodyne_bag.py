"""Bags of ``velodyne_msgs/VelodyneScan`` (what the ROS velodyne driver records), ROS 1 or ROS 2:
the container is read with ``rosbags`` and each message's packets are decoded with
``velodyne-decoder``'s ``ScanDecoder`` (its own ``read_bag`` needs a ROS 1 install). One message
is one rotation, as the driver cut it; partial rotations are dropped as for Velodyne pcaps
(:mod:`panomap.io.velodyne`). The model is told from the first packet's product id.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from panomap.errors import DataError
from panomap.io.base import CaptureReader, Scan
from panomap.io.extras import require
from panomap.io.sniff import VELODYNE_SCAN_TYPE, bag_types
from panomap.io.velodyne import FIELDS, FRAME_OPTIONS, cloud_scan, model_of, rotation

# ROS 2 bags written before Iron carry no message definitions, and rosbags ships none for
# velodyne_msgs: these are the driver's own .msg files.
MSG_DEFS = {
    "velodyne_msgs/msg/VelodyneScan": "std_msgs/Header header\nVelodynePacket[] packets",
    "velodyne_msgs/msg/VelodynePacket": "builtin_interfaces/Time stamp\nuint8[1206] data",
}


def _stamp_s(stamp) -> float:
    if hasattr(stamp, "nanosec"):  # ROS 2 builtin_interfaces/Time
        return stamp.sec + stamp.nanosec * 1e-9
    return stamp.sec + stamp.nanosec * 1e-9 if hasattr(stamp, "sec") else float(stamp)


class _Stamp:
    """velodyne-decoder reads a packet's stamp with ROS 1's ``to_sec()``."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def to_sec(self) -> float:
        return self.seconds


class VelodyneBag(CaptureReader):
    """``--dataloader velodyne_bag``: the VelodyneScan rotations of a bag, poses the identity."""

    name: ClassVar[str] = "velodyne_bag"
    options: ClassVar[tuple[str, ...]] = ("topic", *FRAME_OPTIONS)
    fields = FIELDS

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 topic: str | None = None, require_poses: bool = True,
                 min_frame_rotation_share: float | None = None,
                 keep_partial_frames: bool | None = None) -> None:
        require("velodyne_decoder", "sensors", "reading Velodyne packet bags")
        require("rosbags", "ros", "reading ROS bags")
        self._root = Path(root)
        scans = sorted(t for t, m in bag_types(self._root).items() if m == VELODYNE_SCAN_TYPE)
        if topic is not None and topic not in scans:
            raise DataError(f"{self._root}: --topic {topic} is not a {VELODYNE_SCAN_TYPE} topic "
                            f"(those are: {', '.join(scans) or 'none'}).")
        if topic is None and len(scans) != 1:
            raise DataError(f"{self._root}: holds {len(scans) or 'no'} {VELODYNE_SCAN_TYPE} "
                            f"topics{': ' + ', '.join(scans) if scans else ''}; pick one with "
                            "--topic.")
        self.topic = topic or scans[0]
        self.model = None
        self._index_frames("a Velodyne packet bag", require_poses, "VelodyneScan rotation",
                           min_frame_rotation_share, bool(keep_partial_frames))
        self.sensor = f"Velodyne {self.model} (topic {self.topic})"

    def _messages(self) -> Iterator[object]:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.ROS2_HUMBLE)
        for name, text in MSG_DEFS.items():
            store.register(get_types_from_msg(text, name))
        try:
            with AnyReader([self._root], default_typestore=store) as reader:
                conns = [c for c in reader.connections if c.topic == self.topic]
                for conn, _, raw in reader.messages(conns):
                    yield reader.deserialize(raw, conn.msgtype)
        except DataError:
            raise
        except Exception as err:  # rosbags' ReaderError, sqlite3 and struct errors
            raise DataError(f"{self._root}: a VelodyneScan message could not be read; the bag "
                            f"is truncated or damaged ({type(err).__name__}: {err}).") from None

    def _frames(self) -> Iterator[tuple[float, np.ndarray, float]]:
        import velodyne_decoder as vd

        decoder = None
        for msg in self._messages():
            if not len(msg.packets):
                continue
            if decoder is None:
                self.model = model_of(bytes(msg.packets[0].data), f"{self._root} {self.topic}")
                decoder = vd.ScanDecoder(vd.Config(model=getattr(vd.Model, self.model)))
            packets = [SimpleNamespace(stamp=_Stamp(_stamp_s(p.stamp)), data=bytes(p.data))
                       for p in msg.packets]
            try:
                stamp, points = decoder.decode_message(SimpleNamespace(packets=packets))
            except (ValueError, RuntimeError) as err:
                raise DataError(f"{self._root} {self.topic}: velodyne-decoder cannot decode a "
                                f"VelodyneScan ({err}).") from None
            yield rotation(stamp, points)

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        cloud = self._frame(index, "rotation")
        return cloud_scan(cloud, index, self._poses[index], self._root,
                          f"{self._root} {self.topic} rotation {index}")

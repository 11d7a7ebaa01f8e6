"""ROS 1 bags (``.bag``), ROS 2 bags (a folder with ``metadata.yaml``) and MCAP files.

``--dataloader rosbag`` reads any of them without a ROS install: ROS 1 and ROS 2 bags through
``rosbags`` (pure Python), standalone ``.mcap`` files through ``mcap`` + ``mcap-ros2-support``
(:mod:`panomap.io.mcap_file`). The scans are one ``sensor_msgs/PointCloud2`` topic; see
:mod:`panomap.io.bag_dataset` for how they are posed. These readers are the optional extra
``panomap[ros]``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import ClassVar

from panomap.errors import DataError
from panomap.io.bag_dataset import BagDataset, MessageSource
from panomap.io.extras import require


def is_ros2_bag(path: Path) -> bool:
    return path.is_dir() and (path / "metadata.yaml").is_file()


def is_bag(path: Path) -> bool:
    path = Path(path)
    return (path.is_file() and path.suffix in (".bag", ".mcap")) or is_ros2_bag(path)


class RosbagsSource:
    """A ROS 1 bag file or a ROS 2 bag folder (sqlite3 or mcap storage), read with ``rosbags``."""

    def __init__(self, path: Path) -> None:
        require("rosbags", "ros", "reading ROS bags")
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        # ROS 2 bags written before Iron carry no message definitions; Humble's types decode them.
        self.reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        try:
            self.reader.open()
        except Exception as err:  # rosbags raises its own ReaderError, sqlite3 and struct errors
            raise DataError(f"{self.path}: is not a readable ROS bag; it is truncated or "
                            f"damaged ({err}).") from None
        self._conns = {}
        for c in self.reader.connections:
            self._conns.setdefault(c.topic, []).append(c)

    def topics(self) -> dict[str, tuple[str, int]]:
        return {t: (cs[0].msgtype, sum(c.msgcount for c in cs)) for t, cs in self._conns.items()}

    def messages(self, topics: list[str], start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, int, object]]:
        conns = [c for t in topics for c in self._conns.get(t, [])]
        if not conns:
            return
        try:
            for conn, log_ns, raw in self.reader.messages(conns, start=start_ns, stop=stop_ns):
                yield conn.topic, log_ns, self.reader.deserialize(raw, conn.msgtype)
        except DataError:
            raise
        except Exception as err:
            raise DataError(f"{self.path}: a message could not be read; the bag is truncated "
                            f"or damaged ({type(err).__name__}: {err}).") from None

    def close(self) -> None:
        self.reader.close()


def open_source(path: Path) -> MessageSource:
    path = Path(path)
    if not path.exists():
        raise DataError(f"{path}: no such bag file or folder.")
    if path.is_file() and path.suffix == ".mcap":
        from panomap.io.mcap_file import McapSource

        return McapSource(path)
    if path.is_dir() and not is_ros2_bag(path):
        raise DataError(f"{path}: is a folder without metadata.yaml, so not a ROS 2 bag.")
    return RosbagsSource(path)


class RosbagDataset(BagDataset):
    """``--dataloader rosbag``: one PointCloud2 topic of a ROS 1/ROS 2 bag or an MCAP file."""

    name: ClassVar[str] = "rosbag"

    def __init__(self, root: Path | str, sequence: str | int | None = None, *,
                 topic: str | None = None, base_frame: str | None = None,
                 sensor_frame: str | None = None, odom_topic: str | None = None,
                 require_poses: bool = True) -> None:
        # ``sequence`` is accepted for a uniform interface; a recording is one sequence.
        super().__init__(open_source(Path(root)), topic, base_frame, sensor_frame, odom_topic,
                         require_poses)

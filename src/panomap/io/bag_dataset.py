"""Scans from a recording of ROS messages: one PointCloud2 topic, posed from /tf or odometry.

The container (ROS 1 bag, ROS 2 bag, MCAP file) is hidden behind a :class:`MessageSource` that
lists topics and yields decoded messages in a log-time window; ``panomap.io.rosbag`` and
``panomap.io.mcap_file`` provide them. Opening reads every cloud's header once (stamps, frame,
fields) and every pose message; a scan's points are read only when it is indexed.

A scan's pose is ``base_frame``-from-``sensor_frame`` at the cloud's header stamp, through the
/tf tree (or an odometry topic plus /tf_static), interpolated between the two nearest samples.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from panomap.errors import DataError
from panomap.io.base import NoPoses, Scan, ScanReader
from panomap.io.pointcloud2 import decode_cloud, field_names, has_labels
from panomap.io.tf_tree import TfTree

CLOUD = "sensor_msgs/PointCloud2"
TF = "tf2_msgs/TFMessage"
POSE_TYPES = ("nav_msgs/Odometry", "geometry_msgs/PoseStamped", "geometry_msgs/TransformStamped")


def kind(msgtype: str) -> str:
    """``sensor_msgs/msg/PointCloud2`` (ROS 2, MCAP) and ``sensor_msgs/PointCloud2`` (ROS 1)
    name the same message."""
    return msgtype.replace("/msg/", "/")


class MessageSource(Protocol):
    path: Path

    def topics(self) -> dict[str, tuple[str, int]]:
        """Topic -> (message type, message count)."""
        ...

    def messages(self, topics: list[str], start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[str, int, object]]:
        """(topic, log time ns, decoded message) in log-time order, ``start <= t < stop``."""
        ...

    def close(self) -> None: ...


def stamp_s(header) -> float:
    """The stamp in seconds, the double nearest sec.nanosec: Python's int division rounds once,
    so a time read from text (``times.txt``) and written to a header reads back the same bits."""
    return (int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)) / 1_000_000_000


@dataclass
class CloudRecord:
    log_ns: int
    rank: int  # among this topic's messages with the same log time
    stamp_s: float
    frame: str
    fields: list[str] = field(default_factory=list)


def read_pose_tree(source: MessageSource, odom_topic: str | None) -> TfTree:
    """/tf_static always; /tf, or the odometry topic instead of it when one is named."""
    topics = source.topics()
    tf_topics = [t for t, (m, _) in topics.items() if kind(m) == TF]
    wanted = [t for t in tf_topics if odom_topic is None or t.endswith("tf_static")]
    if odom_topic is not None:
        if odom_topic not in topics:
            raise DataError(f"{source.path}: has no topic '{odom_topic}' "
                            f"(topics: {', '.join(sorted(topics))}).")
        if kind(topics[odom_topic][0]) not in POSE_TYPES:
            raise DataError(f"{source.path}: topic {odom_topic} holds "
                            f"{topics[odom_topic][0]}, not one of {', '.join(POSE_TYPES)}.")
        wanted.append(odom_topic)
    tree = TfTree()
    for topic, _, msg in source.messages(wanted):
        if topic == odom_topic:
            _add_pose(tree, topic, kind(topics[topic][0]), msg)
            continue
        static = topic.endswith("tf_static")
        for tf in msg.transforms:
            r, t = tf.transform.rotation, tf.transform.translation
            tree.add(tf.header.frame_id, tf.child_frame_id, stamp_s(tf.header),
                     (r.x, r.y, r.z, r.w), (t.x, t.y, t.z), topic, static)
    return tree


def _add_pose(tree: TfTree, topic: str, msgkind: str, msg) -> None:
    if msgkind == "geometry_msgs/TransformStamped":
        r, t, child = msg.transform.rotation, msg.transform.translation, msg.child_frame_id
    else:
        pose = msg.pose.pose if msgkind == "nav_msgs/Odometry" else msg.pose
        r, t = pose.orientation, pose.position
        # A PoseStamped has no child frame: it is the pose of the frame it was published for,
        # which panomap takes to be the sensor's ("odom_child" is resolved by the dataset).
        child = msg.child_frame_id if msgkind == "nav_msgs/Odometry" else "odom_child"
    tree.add(msg.header.frame_id, child, stamp_s(msg.header), (r.x, r.y, r.z, r.w),
             (t.x, t.y, t.z), topic)


def pick_cloud_topic(source: MessageSource, topic: str | None) -> str:
    topics = source.topics()
    clouds = sorted(t for t, (m, _) in topics.items() if kind(m) == CLOUD)
    if topic is not None:
        if topic not in topics:
            raise DataError(f"{source.path}: has no topic '{topic}' "
                            f"(topics: {', '.join(sorted(topics)) or 'none'}).")
        if kind(topics[topic][0]) != CLOUD:
            raise DataError(f"{source.path}: topic {topic} holds {topics[topic][0]}, not "
                            f"{CLOUD} (cloud topics: {', '.join(clouds) or 'none'}).")
        return topic
    if not clouds:
        raise DataError(f"{source.path}: holds no {CLOUD} topic "
                        f"(topics: {', '.join(sorted(topics)) or 'none'}).")
    if len(clouds) > 1:
        raise DataError(f"{source.path}: holds several {CLOUD} topics ({', '.join(clouds)}); "
                        "pick one with --topic.")
    return clouds[0]


class BagDataset(ScanReader):
    """One cloud topic of a recording as a lazy, posed sequence of scans."""

    name: ClassVar[str] = "rosbag"

    def __init__(self, source: MessageSource, topic: str | None = None,
                 base_frame: str | None = None, sensor_frame: str | None = None,
                 odom_topic: str | None = None, require_poses: bool = True) -> None:
        self.source = source
        self._root = Path(source.path)
        self.topic = pick_cloud_topic(source, topic)
        self.records = self._read_records()
        self.times = np.array([r.stamp_s for r in self.records])
        self.sensor_frame = (sensor_frame or self.records[0].frame).lstrip("/")
        self.base_frame = base_frame
        if not require_poses:  # poses come from elsewhere (odometry): none are looked up here
            self._poses = np.tile(np.eye(4), (len(self.records), 1, 1))
            return
        self.tree = read_pose_tree(source, odom_topic)
        if "odom_child" in self.tree.edges:  # a PoseStamped odometry: the sensor's own pose
            self.tree.edges[self.sensor_frame] = self.tree.edges.pop("odom_child")
            self.tree.edges[self.sensor_frame].child = self.sensor_frame
        if not self.tree.edges:
            raise NoPoses(f"{self._root}: has no /tf transforms and no --odom-topic was given, "
                            "so its scans have no poses (or map with --odometry kiss-icp).")
        if self.sensor_frame not in self.tree.frames():  # else its own root: identity poses
            raise DataError(f"{self._root} {self.topic}: there is no transform to the sensor "
                            f"frame '{self.sensor_frame}' (frames in the tree: "
                            f"{', '.join(self.tree.frames())}); name one with --sensor-frame.")
        self.base_frame = (base_frame or self.tree.root(self.sensor_frame)).lstrip("/")
        self._poses = self.tree.lookup(self.base_frame, self.sensor_frame, self.times,
                                       f"{self._root} {self.topic}")

    def _read_records(self) -> list[CloudRecord]:
        records: list[CloudRecord] = []
        for _, log_ns, msg in self.source.messages([self.topic]):
            rank = records[-1].rank + 1 if records and records[-1].log_ns == log_ns else 0
            names = field_names(msg)
            rec = CloudRecord(log_ns, rank, stamp_s(msg.header), msg.header.frame_id, names)
            missing = [c for c in "xyz" if c not in names]
            if missing:
                raise DataError(f"{self._root}: cloud {len(records)} on {self.topic} has no "
                                f"{', '.join(missing)} field (fields: {', '.join(names)}).")
            if rec.stamp_s == 0.0:  # drivers that leave the header unstamped: use log time
                rec.stamp_s = int(log_ns) / 1_000_000_000
            records.append(rec)
        if not records:
            raise DataError(f"{self._root}: topic {self.topic} holds no messages.")
        return records

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> Scan:
        index = self._checked_index(index)
        rec = self.records[index]
        found = [m for _, _, m in self.source.messages([self.topic], rec.log_ns, rec.log_ns + 1)]
        if len(found) <= rec.rank:
            raise DataError(f"{self._root}: cloud {index} on {self.topic} could not be read "
                            "again; the file changed or is damaged.")
        where = f"{self._root} {self.topic} cloud {index}"
        c = decode_cloud(found[rec.rank], where)
        return Scan(index, c.points, c.remission, self._poses[index].copy(), c.semantic,
                    c.instance, self._root)

    def num_labelled(self) -> int:
        return sum(has_labels(r.fields) for r in self.records)

    def close(self) -> None:
        self.source.close()

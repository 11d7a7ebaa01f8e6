"""What a recording holds, for ``panomap info BAG``: its cloud topics and its pose sources."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from panomap.io.bag_dataset import CLOUD, POSE_TYPES, TF, MessageSource, kind, read_pose_tree
from panomap.io.pointcloud2 import field_names


@dataclass
class CloudTopic:
    topic: str
    count: int
    frame: str
    fields: list[str]


@dataclass
class PoseSource:
    what: str  # "/tf" edge, "/tf_static" edge or an odometry topic
    parent: str
    child: str
    count: int


@dataclass
class RecordingInfo:
    path: Path
    topics: dict[str, tuple[str, int]]
    clouds: list[CloudTopic] = field(default_factory=list)
    poses: list[PoseSource] = field(default_factory=list)


def describe(source: MessageSource) -> RecordingInfo:
    """Cloud topics with counts, fields and frame (from their first message), and every pose
    source: each /tf edge and each odometry-like topic."""
    topics = source.topics()
    info = RecordingInfo(Path(source.path), topics)
    for topic, (msgtype, count) in sorted(topics.items()):
        if kind(msgtype) == CLOUD:
            first = next(source.messages([topic]), None)
            names = field_names(first[2]) if first else []
            frame = first[2].header.frame_id if first else "?"
            info.clouds.append(CloudTopic(topic, count, frame, names))
    if any(kind(m) == TF for m, _ in topics.values()):
        tree = read_pose_tree(source, None)
        for child, edge in sorted(tree.edges.items()):
            n = 1 if edge.times is None else len(edge.times)
            info.poses.append(PoseSource(edge.source, edge.parent, child, n))
    for topic, (msgtype, count) in sorted(topics.items()):
        if kind(msgtype) in POSE_TYPES:
            first = next(source.messages([topic]), None)
            parent = first[2].header.frame_id if first else "?"
            child = getattr(first[2], "child_frame_id", "(sensor)") if first else "?"
            info.poses.append(PoseSource(f"{topic} ({kind(msgtype)})", parent, child, count))
    return info

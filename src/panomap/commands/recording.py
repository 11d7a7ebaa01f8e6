"""The options of recordings (ROS bags, MCAP files, sensor captures), shared by ``info`` and
``map``, and the bag summary."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

Topic = Annotated[str | None, typer.Option(
    "--topic", help="ROS bag/MCAP: the sensor_msgs/PointCloud2 topic of the scans.")]
BaseFrame = Annotated[str | None, typer.Option(
    "--base-frame", help="ROS bag/MCAP: the fixed frame the poses are in (default: the root of "
    "the /tf tree, e.g. map or odom).")]
SensorFrame = Annotated[str | None, typer.Option(
    "--sensor-frame", help="ROS bag/MCAP: the LiDAR frame (default: the clouds' frame_id).")]
OdomTopic = Annotated[str | None, typer.Option(
    "--odom-topic", help="ROS bag/MCAP: take poses from this nav_msgs/Odometry or PoseStamped "
    "topic (plus /tf_static) instead of /tf.")]

Metadata = Annotated[Path | None, typer.Option(
    "--metadata", help="Ouster pcap: its sensor metadata JSON (default: CAPTURE.json, else the "
    "one Ouster JSON beside it that fits its packets).")]
KeepPartialFrames = Annotated[bool, typer.Option(
    "--keep-partial-frames", help="Sensor recordings: keep frames that cover less than "
    "data.min_frame_rotation_share of a rotation (dropped by default).")]


def options(topic: str | None, base_frame: str | None, sensor_frame: str | None,
            odom_topic: str | None, metadata: Path | None = None,
            keep_partial_frames: bool = False) -> dict:
    """The reader options as open_dataset takes them; None is an option not given."""
    return {"topic": topic, "base_frame": base_frame, "sensor_frame": sensor_frame,
            # Resolved: run.json keeps it for later stages, which may run from elsewhere.
            "odom_topic": odom_topic,
            "metadata": None if metadata is None else str(Path(metadata).resolve()),
            "keep_partial_frames": True if keep_partial_frames else None}


def is_recording(path: Path, dataloader: str | None) -> bool:
    """A bag read as point clouds (``rosbag``), named or detected from its message types."""
    from panomap.io.registry import detect_dataloader

    if dataloader is not None:
        return dataloader == "rosbag"
    return detect_dataloader(Path(path)).name == "rosbag"


def print_recording(path: Path) -> bool:
    """Print the cloud topics and pose sources of a recording; True when it has clouds (with
    or without poses: ``info`` describes them either way)."""
    from rich.console import Console
    from rich.table import Table

    from panomap.io.bag_info import describe
    from panomap.io.rosbag import open_source

    source = open_source(Path(path))
    try:
        info = describe(source)
    finally:
        source.close()
    console = Console()
    clouds = Table(title=f"PointCloud2 topics in {path}")
    for col in ("topic", "messages", "frame", "fields"):
        clouds.add_column(col, justify="right" if col == "messages" else "left")
    for c in info.clouds:
        clouds.add_row(c.topic, str(c.count), c.frame, ", ".join(c.fields))
    if not info.clouds:  # what there is, what would do, and no hint at odometry: nothing to pose
        held = Table(title=f"no PointCloud2 topic in {path}; its topics are")
        for col in ("topic", "type", "messages"):
            held.add_column(col, justify="right" if col == "messages" else "left")
        for t, (m, n) in sorted(info.topics.items()):
            held.add_row(t, m, str(n))
        console.print(held)
        console.print("panomap needs a sensor_msgs/PointCloud2 topic (--dataloader rosbag), "
                      "ouster_ros lidar packets with their metadata topic (ouster_bag) or "
                      "velodyne_msgs/VelodyneScan packets (velodyne_bag).", highlight=False)
        return False
    console.print(clouds)
    poses = Table(title="pose sources (use the frames with --base-frame / --sensor-frame, or a "
                        "topic with --odom-topic)")
    for col in ("source", "parent frame", "child frame", "samples"):
        poses.add_column(col, justify="right" if col == "samples" else "left")
    for p in info.poses:
        poses.add_row(p.what, p.parent, p.child, str(p.count))
    if not info.poses:
        poses.caption = "none: map it with --odometry kiss-icp"
    console.print(poses)
    return True

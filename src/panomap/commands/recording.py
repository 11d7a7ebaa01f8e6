"""The options of ROS bag and MCAP inputs, shared by ``info`` and ``map``, and the bag summary."""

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


def options(topic: str | None, base_frame: str | None, sensor_frame: str | None,
            odom_topic: str | None) -> dict:
    return {"topic": topic, "base_frame": base_frame, "sensor_frame": sensor_frame,
            "odom_topic": odom_topic}


def is_recording(path: Path, dataloader: str | None) -> bool:
    from panomap.io.rosbag import is_bag

    return dataloader == "rosbag" or (dataloader is None and is_bag(Path(path)))


def print_recording(path: Path) -> bool:
    """Print the cloud topics and pose sources of a recording; True when it has both."""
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
    if not info.clouds:
        clouds.caption = "none; topics: " + ", ".join(sorted(info.topics))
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
    return bool(info.clouds) and bool(info.poses)

"""Write posed scans as a recording: a ROS 2 bag, a ROS 1 bag or an MCAP file.

Used by ``panomap convert`` and by the tests, which make their recordings from the simulator so
that every reader is checked against data whose truth is known. Each scan is one PointCloud2
(x, y, z, intensity float32, plus a SemanticKITTI-encoded uint32 ``label`` when labelled) on
``/points``; its pose goes on ``/tf`` as world -> sensor or, when ``base_from_sensor`` puts the
sensor off the base, as world -> base with base -> sensor on ``/tf_static``. With ``odom_topic``
those world poses go on a ``nav_msgs/Odometry`` topic instead of ``/tf``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from panomap.errors import DataError
from panomap.io.atomic import atomic_write
from panomap.io.extras import require
from panomap.io.pointcloud2 import encode_cloud

FORMATS = ("ros2", "ros1", "mcap")
T_CLOUD, T_TF, T_ODOM = "sensor_msgs/msg/PointCloud2", "tf2_msgs/msg/TFMessage", \
    "nav_msgs/msg/Odometry"


@dataclass
class Frames:
    world: str = "map"
    base: str = "base_link"
    sensor: str = "velodyne"


@dataclass
class Stamped:
    """One scan to write: sensor-frame points, world-from-sensor pose, stamp in seconds."""

    points: np.ndarray
    remission: np.ndarray
    pose: np.ndarray
    stamp_s: float
    semantic: np.ndarray | None = None
    instance: np.ndarray | None = None
    quat: np.ndarray | None = None  # the rotation's x, y, z, w when the reader has it (see /tf)


def stamp_ns(stamp_s: float) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in seconds, to the nearest nanosecond."""
    sec = int(np.floor(stamp_s))
    nsec = int(round((stamp_s - sec) * 1e9))  # stamp - floor(stamp) is exact
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return sec, nsec


def format_of(path: Path) -> str:
    path = Path(path)
    return "mcap" if path.suffix == ".mcap" else "ros1" if path.suffix == ".bag" else "ros2"


def quaternion(pose: np.ndarray, quat: np.ndarray | None) -> np.ndarray:
    """``quat`` when the reader gave the rotation's own quaternion, else one from the matrix.

    Readers of text poses (SemanticKITTI, scan folders) build each rotation from a quaternion
    (:func:`panomap.io.poses.orthonormal_poses`) and keep it; writing that quaternion makes the
    recording's /tf give back the very matrix, where converting the matrix again would move its
    last bits (a quaternion -> matrix -> quaternion round trip is not exact in floating point).
    """
    if quat is not None:
        return np.asarray(quat, np.float64)
    return Rotation.from_matrix(pose[:3, :3]).as_quat()


class Messages:
    """Builds the rosbags message objects of one typestore."""

    def __init__(self, ros1: bool, mcap: bool = False) -> None:
        from rosbags.typesys import Stores, get_typestore

        # mcap-ros2-support's encoder takes bytes and lists where rosbags takes numpy arrays.
        self.mcap = mcap
        self.store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        if T_TF not in self.store.types:  # rosbags' Noetic store lacks tf2_msgs; it is one line
            from rosbags.typesys import get_types_from_msg

            self.store.register(get_types_from_msg(
                "geometry_msgs/TransformStamped[] transforms", T_TF))
        self.t = self.store.types

    def header(self, stamp_s: float, frame: str):
        sec, nsec = stamp_ns(stamp_s)
        time = self.t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        if "seq" in self.t["std_msgs/msg/Header"].__dataclass_fields__:  # ROS 1
            return self.t["std_msgs/msg/Header"](seq=0, stamp=time, frame_id=frame)
        return self.t["std_msgs/msg/Header"](stamp=time, frame_id=frame)

    def cloud(self, s: Stamped, frame: str):
        enc = encode_cloud(s.points, s.remission, s.semantic, s.instance)
        field = self.t["sensor_msgs/msg/PointField"]
        fields = [field(name=n, offset=o, datatype=d, count=c) for n, o, d, c in enc.fields]
        return self.t[T_CLOUD](
            header=self.header(s.stamp_s, frame), height=1, width=enc.width, fields=fields,
            is_bigendian=False, point_step=enc.point_step, row_step=enc.point_step * enc.width,
            data=enc.data.tobytes() if self.mcap else enc.data, is_dense=True)

    def transform(self, pose: np.ndarray, stamp_s: float, parent: str, child: str,
                  quat: np.ndarray | None = None):
        q = quaternion(pose, quat)
        t = pose[:3, 3]
        vec, quat = self.t["geometry_msgs/msg/Vector3"], self.t["geometry_msgs/msg/Quaternion"]
        return self.t["geometry_msgs/msg/TransformStamped"](
            header=self.header(stamp_s, parent), child_frame_id=child,
            transform=self.t["geometry_msgs/msg/Transform"](
                translation=vec(x=t[0], y=t[1], z=t[2]),
                rotation=quat(x=q[0], y=q[1], z=q[2], w=q[3])))

    def tf(self, transforms: list):
        return self.t[T_TF](transforms=transforms)

    def odometry(self, pose: np.ndarray, stamp_s: float, parent: str, child: str,
                 quat: np.ndarray | None = None):
        q = quaternion(pose, quat)
        t = pose[:3, 3]
        g = self.t
        return g[T_ODOM](
            header=self.header(stamp_s, parent), child_frame_id=child,
            pose=g["geometry_msgs/msg/PoseWithCovariance"](
                pose=g["geometry_msgs/msg/Pose"](
                    position=g["geometry_msgs/msg/Point"](x=t[0], y=t[1], z=t[2]),
                    orientation=g["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2],
                                                                  w=q[3])),
                covariance=self._zeros(36)),
            twist=g["geometry_msgs/msg/TwistWithCovariance"](
                twist=g["geometry_msgs/msg/Twist"](
                    linear=g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    angular=g["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                covariance=self._zeros(36)))

    def _zeros(self, n: int):
        return [0.0] * n if self.mcap else np.zeros(n)


def write_recording(path: Path, scans: Iterable[Stamped], fmt: str | None = None,
                    frames: Frames | None = None, base_from_sensor: np.ndarray | None = None,
                    odom_topic: str | None = None, cloud_topic: str = "/points") -> Path:
    """Write ``scans`` to ``path`` (a ``.mcap`` or ``.bag`` file, or a ROS 2 bag folder)."""
    require("rosbags", "ros", "writing ROS bags")
    path = Path(path)
    fmt = fmt or format_of(path)
    if fmt not in FORMATS:
        raise DataError(f"{path}: unknown recording format '{fmt}'; use {', '.join(FORMATS)}.")
    if path.exists():
        raise DataError(f"{path}: exists already; panomap does not overwrite a recording.")
    frames = frames or Frames()
    msgs = Messages(ros1=fmt == "ros1", mcap=fmt == "mcap")
    # Written under a temp name and moved into place whole, so a killed convert never leaves a
    # recording that reads as a shorter one; same_name: a ROS 2 bag names its database after
    # its folder.
    atomic_write(path, lambda tmp: _write_scans(RecordingWriter(tmp, fmt, msgs), msgs, scans,
                                                frames, base_from_sensor, odom_topic,
                                                cloud_topic),
                 same_name=True)
    return path


def _write_scans(out: RecordingWriter, msgs: Messages, scans: Iterable[Stamped], frames: Frames,
                 base_from_sensor: np.ndarray | None, odom_topic: str | None,
                 cloud_topic: str) -> None:
    b_s = np.eye(4) if base_from_sensor is None else np.asarray(base_from_sensor, np.float64)
    s_b = np.linalg.inv(b_s)
    try:
        static_written = False
        for s in scans:
            sec, nsec = stamp_ns(s.stamp_s)
            log_ns = sec * 1_000_000_000 + nsec
            if not static_written and base_from_sensor is not None:
                out.write("/tf_static", T_TF, log_ns, msgs.tf(
                    [msgs.transform(b_s, s.stamp_s, frames.base, frames.sensor)]))
            static_written = True
            # With no lever arm the pose goes on world -> sensor as it is, bit for bit.
            child = frames.sensor if base_from_sensor is None else frames.base
            world_child = s.pose if base_from_sensor is None else s.pose @ s_b
            quat = s.quat if base_from_sensor is None else None
            if odom_topic:
                out.write(odom_topic, T_ODOM, log_ns,
                          msgs.odometry(world_child, s.stamp_s, frames.world, child, quat))
            else:
                out.write("/tf", T_TF, log_ns, msgs.tf(
                    [msgs.transform(world_child, s.stamp_s, frames.world, child, quat)]))
            out.write(cloud_topic, T_CLOUD, log_ns,
                      msgs.cloud(s, frames.sensor))
    finally:
        out.close()


class RecordingWriter:
    """One ``write(topic, msgtype, log_ns, message)`` over the three containers."""

    def __init__(self, path: Path, fmt: str, msgs: Messages) -> None:
        self.fmt, self.msgs, self.conns = fmt, msgs, {}
        if fmt == "mcap":
            require("mcap_ros2", "ros", "writing MCAP files")
            from mcap_ros2.writer import Writer

            self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
            self.writer = Writer(self._file)
        else:
            from rosbags.rosbag1 import Writer as Writer1
            from rosbags.rosbag2 import Writer as Writer2

            self.writer = (Writer1 if fmt == "ros1" else Writer2)(path)
            self.writer.open()

    def write(self, topic: str, msgtype: str, log_ns: int, message) -> None:
        if topic not in self.conns:
            if self.fmt == "mcap":
                text = self.msgs.store.generate_msgdef(msgtype, ros_version=2)[0]
                self.conns[topic] = self.writer.register_msgdef(msgtype, text)
            else:
                self.conns[topic] = self.writer.add_connection(topic, msgtype,
                                                               typestore=self.msgs.store)
        if self.fmt == "mcap":
            self.writer.write_message(topic, self.conns[topic], message, log_time=log_ns,
                                      publish_time=log_ns)
        else:
            store = self.msgs.store
            raw = (store.serialize_ros1(message, msgtype) if self.fmt == "ros1"
                   else store.serialize_cdr(message, msgtype))
            self.writer.write(self.conns[topic], log_ns, raw)

    def close(self) -> None:
        if self.fmt == "mcap":
            self.writer.finish()
            self._file.close()
        else:
            self.writer.close()

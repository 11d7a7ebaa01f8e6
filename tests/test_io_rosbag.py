"""ROS 2 bags, ROS 1 bags and MCAP files written from the simulator, read back by --dataloader
rosbag: same points, intensities and labels, same poses (through /tf, a /tf_static chain or an
odometry topic), and one sentence with exit code 2 for each kind of bad recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from panomap.cli import app, main
from panomap.errors import DataError
from panomap.io import open_dataset
from panomap.io.bag_writer import Frames, Messages, RecordingWriter, Stamped, write_recording
from panomap.io.convert import scan_stamps

NUM_SCANS = 3
SUFFIX = {"ros2": "", "ros1": ".bag", "mcap": ".mcap"}


def _stamped(kitti, count=NUM_SCANS):
    stamps = scan_stamps(kitti)
    for i in range(count):
        s = kitti[i]
        yield Stamped(s.points, s.remission, s.pose, 50.0 + float(stamps[i]), s.semantic,
                      s.instance, kitti.pose_quaternions[i])


@pytest.fixture(scope="module")
def kitti(tiny_city):
    return open_dataset(tiny_city)


@pytest.fixture(scope="module")
def recordings(kitti, tmp_path_factory) -> dict[str, Path]:
    """The first scans of the tiny city as a ROS 2 bag, a ROS 1 bag and an MCAP file."""
    root = tmp_path_factory.mktemp("recordings")
    return {fmt: write_recording(root / f"city{SUFFIX[fmt]}", _stamped(kitti), fmt)
            for fmt in SUFFIX}


@pytest.mark.parametrize("fmt", list(SUFFIX))
def test_scans_read_back_bit_for_bit(recordings, kitti, fmt):
    bag = open_dataset(recordings[fmt])
    assert type(bag).name == "rosbag" and len(bag) == NUM_SCANS
    assert (bag.base_frame, bag.sensor_frame) == ("map", "velodyne")
    assert bag.num_labelled() == NUM_SCANS
    for i in range(NUM_SCANS):
        a, b = kitti[i], bag[i]
        assert np.array_equal(a.points, b.points)
        assert np.array_equal(a.remission, b.remission)
        assert np.array_equal(a.semantic, b.semantic) and np.array_equal(a.instance, b.instance)
    # /tf carries the quaternion the KITTI reader built each rotation from: the same bits.
    np.testing.assert_array_equal(bag.poses, kitti.poses[:NUM_SCANS])


def _lever_arm() -> np.ndarray:
    from scipy.spatial.transform import Rotation

    b_s = np.eye(4)
    b_s[:3, :3] = Rotation.from_euler("xyz", [2.0, -1.0, 30.0], degrees=True).as_matrix()
    b_s[:3, 3] = [0.8, -0.1, 1.7]
    return b_s


@pytest.mark.parametrize("odom", [None, "/odom"])
def test_tf_static_chain_and_odometry_topic(kitti, tmp_path, odom):
    path = write_recording(tmp_path / "arm.mcap", _stamped(kitti), base_from_sensor=_lever_arm(),
                           odom_topic=odom)
    bag = open_dataset(path, odom_topic=odom)
    assert (bag.base_frame, bag.sensor_frame) == ("map", "velodyne")
    np.testing.assert_allclose(bag.poses, kitti.poses[:NUM_SCANS], atol=1e-9, rtol=0)
    # The sensor's pose in the base frame is the static lever arm alone.
    base = open_dataset(path, odom_topic=odom, base_frame="base_link")
    np.testing.assert_allclose(base.poses, np.tile(_lever_arm(), (NUM_SCANS, 1, 1)), atol=1e-12)


def test_odometry_topic_alone_gives_no_tf(kitti, tmp_path):
    path = write_recording(tmp_path / "odom.bag", _stamped(kitti), odom_topic="/odom")
    with pytest.raises(DataError, match="no /tf transforms and no --odom-topic"):
        open_dataset(path)
    assert len(open_dataset(path, odom_topic="/odom")) == NUM_SCANS


def test_tf_tree_interpolates_between_samples():
    from scipy.spatial.transform import Rotation

    from panomap.io.tf_tree import TfTree

    tree = TfTree()
    q0 = Rotation.from_euler("z", 0, degrees=True).as_quat()
    q1 = Rotation.from_euler("z", 90, degrees=True).as_quat()
    tree.add("odom", "base", 10.0, q0, (0, 0, 0), "/tf")
    tree.add("odom", "base", 12.0, q1, (2, 4, 0), "/tf")
    tree.add("base", "lidar", 0.0, q0, (0, 0, 1), "/tf_static", static=True)
    pose = tree.lookup("odom", "lidar", np.array([10.5, 12.0]), "test")
    np.testing.assert_allclose(pose[0, :3, 3], [0.5, 1.0, 1.0], atol=1e-12)
    yaw = Rotation.from_matrix(pose[0, :3, :3]).as_euler("xyz", degrees=True)[2]
    assert yaw == pytest.approx(22.5)
    np.testing.assert_allclose(pose[1, :3, :3], Rotation.from_quat(q1).as_matrix(), atol=1e-15)
    with pytest.raises(DataError, match="outside the odom -> base poses on /tf"):
        tree.lookup("odom", "lidar", np.array([12.5]), "test")


def test_info_lists_topics_fields_and_pose_sources(kitti, tmp_path):
    path = write_recording(tmp_path / "info.mcap", _stamped(kitti, 2),
                           base_from_sensor=_lever_arm())
    res = CliRunner().invoke(app, ["info", str(path), "--max-scans", "1"])
    assert res.exit_code == 0, res.output
    for text in ("/points", "x, y, z, intensity, label", "velodyne", "/tf_static", "base_link",
                 "labelled scans"):
        assert text in res.output


# ---- bad recordings: one sentence, exit code 2 ------------------------------------------------


def _fail(argv, capsys) -> str:
    """The one line ``error: ... .`` that a bad recording gets, with exit code 2."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.count("error: ") == 1, err  # after any progress bar, on one line
    msg = err[err.index("error: "):].strip()
    assert "\n" not in msg and msg.endswith("."), err
    return msg


@pytest.mark.parametrize("fmt", list(SUFFIX))
def test_missing_topic_lists_the_topics(recordings, capsys, fmt):
    path = recordings[fmt]
    err = _fail(["info", str(path), "--topic", "/velodyne_points"], capsys)
    assert f"{path}: has no topic '/velodyne_points' (topics: /points, /tf)." in err
    err = _fail(["info", str(path), "--odom-topic", "/odom"], capsys)
    assert "has no topic '/odom' (topics: /points, /tf)." in err


def _write_raw(path: Path, stamps_tf, stamps_cloud, fields=("x", "y", "z")) -> Path:
    """A ROS 2 bag: /tf at ``stamps_tf``, clouds of float32 ``fields`` at ``stamps_cloud``."""
    msgs = Messages(ros1=False)
    out = RecordingWriter(path, "ros2", msgs)
    rng = np.random.default_rng(0)
    field = msgs.t["sensor_msgs/msg/PointField"]
    for t in stamps_tf:
        out.write("/tf", "tf2_msgs/msg/TFMessage", int(t * 1e9),
                  msgs.tf([msgs.transform(np.eye(4), t, "odom", "lidar")]))
    for t in stamps_cloud:
        data = rng.normal(size=(50, len(fields))).astype(np.float32)
        cloud = msgs.t["sensor_msgs/msg/PointCloud2"](
            header=msgs.header(t, "lidar"), height=1, width=50,
            fields=[field(name=n, offset=4 * k, datatype=7, count=1)
                    for k, n in enumerate(fields)],
            is_bigendian=False, point_step=4 * len(fields), row_step=4 * len(fields) * 50,
            data=np.frombuffer(data.tobytes(), np.uint8), is_dense=True)
        out.write("/points", "sensor_msgs/msg/PointCloud2", int(t * 1e9), cloud)
    out.close()
    return path


def test_cloud_without_xyz(tmp_path, capsys):
    path = _write_raw(tmp_path / "noxyz", [1.0, 2.0], [1.5], fields=("a", "b", "c"))
    err = _fail(["map", str(path), "-q", "--out", str(tmp_path / "run")], capsys)
    assert "has no x, y, z field (fields: a, b, c)" in err


def test_no_transform_between_frames(tmp_path, capsys):
    path = _write_raw(tmp_path / "frames", [1.0, 2.0], [1.5])
    err = _fail(["info", str(path), "--base-frame", "map"], capsys)
    assert "no transform between frames 'map' and 'lidar'" in err and "odom" in err
    # A sensor frame the tree does not hold would be its own root, posed by the identity.
    err = _fail(["info", str(path), "--sensor-frame", "camera"], capsys)
    assert "no transform to the sensor frame 'camera' (frames in the tree: lidar, odom); name " \
        "one with --sensor-frame." in err


@pytest.mark.parametrize(("clouds", "scan", "at"), [([1.5, 2.5], 1, 2.5), ([0.5, 1.5], 0, 0.5)])
def test_stamp_outside_pose_range(tmp_path, capsys, clouds, scan, at):
    path = _write_raw(tmp_path / "late", [1.0, 2.0], clouds)
    err = _fail(["info", str(path)], capsys)
    assert f"scan {scan} at t={at:.6f} s lies outside the odom -> lidar poses on /tf " \
           "(1.000000 .. 2.000000 s), and panomap does not extrapolate poses." in err


@pytest.mark.parametrize("fmt", list(SUFFIX))
def test_truncated_recording(recordings, tmp_path, capsys, fmt):
    src = recordings[fmt]
    if fmt == "ros2":
        import shutil

        dst = tmp_path / "cut"
        shutil.copytree(src, dst)
        db = next(dst.glob("*.db3"))
        db.write_bytes(db.read_bytes()[: db.stat().st_size // 2])
    else:
        dst = tmp_path / f"cut{src.suffix}"
        dst.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    err = _fail(["info", str(dst)], capsys)
    assert str(dst) in err and ("truncated" in err or "damaged" in err)


def test_damaged_message_inside_an_intact_mcap(recordings, tmp_path, capsys):
    """The summary reads, so the file opens, but a chunk in the middle is garbage: the message
    read fails there, and says so, rather than mapping what came before."""
    data = bytearray(recordings["mcap"].read_bytes())
    mid = len(data) // 3
    data[mid: mid + 4096] = bytes(4096)
    dst = tmp_path / "damaged.mcap"
    dst.write_bytes(bytes(data))
    err = _fail(["info", str(dst)], capsys)
    assert f"{dst}: a message could not be read; the file is truncated or damaged" in err


def test_recording_options_refused_for_other_formats(tiny_city, capsys):
    err = _fail(["info", str(tiny_city), "--topic", "/points"], capsys)
    assert "dataset has no use for --topic (it takes no options)" in err


def test_convert_writes_every_scan(tiny_city, tmp_path):
    out = tmp_path / "city.mcap"
    res = CliRunner().invoke(app, ["convert", str(tiny_city), str(out), "--max-scans", "2", "-q"])
    assert res.exit_code == 0, res.output
    bag = open_dataset(out)
    assert len(bag) == 2 and Frames().sensor == bag.sensor_frame


def test_a_missing_extra_is_named(monkeypatch):
    import importlib.util

    from panomap.errors import ConfigError
    from panomap.io.extras import require

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rosbags" else real(name, *a))
    with pytest.raises(ConfigError, match=r"reading ROS bags needs the optional package 'rosbags'"
                                          r"; install it with pip install 'panomap\[ros\]'"):
        require("rosbags", "ros", "reading ROS bags")

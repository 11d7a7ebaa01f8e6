"""Other people's recordings (``../shared/data/foreign_samples``, see its README): each is
detected from its own content, `info` gives the sensor, frame count and points per frame that
ouster-sdk or velodyne-decoder count themselves, and a short `map --odometry kiss-icp` + `mesh`
gives a non-empty mesh (or a one-sentence refusal naming what is missing)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import cli

from panomap.cli import main
from panomap.io import open_dataset

SAMPLES = Path(__file__).resolve().parents[2] / "shared/data/foreign_samples"
pytestmark = pytest.mark.skipif(not SAMPLES.is_dir(), reason="no foreign_samples here")

OS1 = "ouster_os1_128/OS-1-128_v2.3.0_1024x10_lb_n3.pcap"
OS1_META = "ouster_os1_128/OS-1-128_v2.3.0_1024x10.json"
OS0 = "ouster_os0_32/OS-0-32-U1_v2.2.0_1024x10.pcap"
SHORT = "ouster_os1_128_short/OS-1-128_767798045_1024x10_20230712_120049.pcap"
OSF = "ouster_osf/OS-1-128_v2.3.0_1024x10_lb_n3.osf"
OUSTER_BAG = "ouster_packet_bag/512x10_raw.bag"
VELODYNE_BAG = "velodyne_vlp16_packet_bag2/1673400471837873222"
SHARE = 0.8  # the config's default data.min_frame_rotation_share
TINY = ["--set", "train.iterations_per_keyframe=1", "--set", "train.final_iterations=2", "-q"]


def sdk_frames(path: Path, meta: Path | None = None) -> list[tuple[int, bool]]:
    """(returns with range > 0, complete()) of every frame, as ouster-sdk reads them."""
    import ouster.sdk.core as core
    from ouster.sdk import open_source

    source = open_source(str(path), meta=[str(meta)]) if meta else open_source(str(path))
    out = []
    for item in source:
        frame = item if isinstance(item, core.LidarFrame) else item[0]
        if frame is not None:
            out.append((int((frame.field(core.ChanField.RANGE) > 0).sum()), frame.complete()))
    return out


def decoder_counts(bag: Path) -> list[int]:
    """Points per VelodyneScan message, decoded by velodyne-decoder's own ScanDecoder."""
    import velodyne_decoder as vd
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from panomap.io.velodyne_bag import MSG_DEFS, _Stamp

    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in MSG_DEFS.items():
        store.register(get_types_from_msg(text, name))
    decoder = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16))
    counts = []
    with AnyReader([bag], default_typestore=store) as reader:
        for conn, _, raw in reader.messages(reader.connections):
            msg = reader.deserialize(raw, conn.msgtype)
            for p in msg.packets:
                p.stamp = _Stamp(p.stamp.sec + p.stamp.nanosec * 1e-9)
            counts.append(len(decoder.decode_message(msg)[1]))
    return counts


def _info(capsys, *args) -> str:
    cli("info", *args)
    return capsys.readouterr().out


def _row(out: str, name: str) -> str:
    """A row's value in `info`'s table, its wrapped lines joined."""
    lines = out.splitlines()
    for i, line in enumerate(lines):
        m = re.match(rf"\s*│ {re.escape(name)}\s+│ (.*?)\s*│", line)
        if m:
            value = [m.group(1)]
            for cont in lines[i + 1:]:
                c = re.match(r"\s*│\s+│ (.*?)\s*│", cont)
                if not c:
                    break
                value.append(c.group(1))
            return " ".join(value)
    raise AssertionError(f"no row '{name}' in:\n{out}")


@pytest.mark.parametrize(("sample", "meta", "loader", "sensor"), [
    (OS1, OS1_META, "ouster", "Ouster OS-1-128 (128 beams x 1024 columns"),
    (OS0, None, "ouster", "Ouster OS-0-32-U1 (32 beams x 1024 columns"),
    (OSF, None, "ouster_osf", "Ouster OS-1-128 (128 beams x 1024 columns"),
    (OUSTER_BAG, None, "ouster_bag", "Ouster OS-0-128 (128 beams x 512 columns"),
])
def test_ouster_info_counts_what_ouster_sdk_counts(capsys, sample, meta, loader, sensor):
    want = [n for n, complete in sdk_frames(SAMPLES / sample, meta and SAMPLES / meta)
            if complete]
    out = _info(capsys, SAMPLES / sample)  # no --metadata: found by its packets' size
    assert _row(out, "format") == loader
    assert _row(out, "sensor").startswith(sensor)
    assert _row(out, "scans") == str(len(want))
    assert _row(out, "points per scan") == (f"{np.mean(want):,.0f} mean, {min(want):,} min, "
                                            f"{max(want):,} max")
    assert _row(out, "partial frames dropped") == "none"
    assert _row(out, "poses") == ("none (a sensor recording holds none): map it with "
                                  "`--odometry kiss-icp`")
    assert "RANGE" in _row(out, "fields")


def test_velodyne_bag_info_counts_what_velodyne_decoder_counts(capsys):
    want = decoder_counts(SAMPLES / VELODYNE_BAG)
    out = _info(capsys, SAMPLES / VELODYNE_BAG)
    assert _row(out, "format") == "velodyne_bag"
    assert _row(out, "sensor") == "Velodyne VLP16 (topic /velodyne_packets)"
    assert _row(out, "scans") == str(len(want)) == "4"
    assert _row(out, "points per scan") == (f"{np.mean(want):,.0f} mean, {min(want):,} min, "
                                            f"{max(want):,} max")
    assert float(_row(out, "time span").split()[0]) == pytest.approx(0.3, abs=0.01)


def ros1_velodyne_bag(bag: Path, cloud_topic: str | None = None) -> Path:
    """The ROS 2 sample's packets rewritten, unchanged, as a ROS 1 bag (which carries the ROS 1
    message definitions); ``cloud_topic`` adds an (empty) PointCloud2 topic beside them."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from panomap.io.velodyne_bag import MSG_DEFS

    src = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in MSG_DEFS.items():
        src.register(get_types_from_msg(text, name))
    dst = get_typestore(Stores.ROS1_NOETIC)
    dst.register(get_types_from_msg("Header header\nVelodynePacket[] packets",
                                    "velodyne_msgs/msg/VelodyneScan"))
    dst.register(get_types_from_msg("time stamp\nuint8[1206] data",
                                    "velodyne_msgs/msg/VelodynePacket"))
    scan, packet = (dst.types[f"velodyne_msgs/msg/Velodyne{t}"] for t in ("Scan", "Packet"))
    header, stamp = dst.types["std_msgs/msg/Header"], dst.types["builtin_interfaces/msg/Time"]
    with AnyReader([SAMPLES / VELODYNE_BAG], default_typestore=src) as r, Writer(bag) as w:
        conn = w.add_connection("/velodyne_packets", "velodyne_msgs/msg/VelodyneScan",
                                typestore=dst)
        if cloud_topic:
            cloud = w.add_connection(cloud_topic, "sensor_msgs/msg/PointCloud2", typestore=dst)
        for c, t, raw in r.messages(r.connections):
            m = r.deserialize(raw, c.msgtype)
            head = header(seq=0, stamp=stamp(sec=m.header.stamp.sec,
                                             nanosec=m.header.stamp.nanosec), frame_id="velodyne")
            msg = scan(header=head, packets=[
                packet(stamp=stamp(sec=p.stamp.sec, nanosec=p.stamp.nanosec), data=p.data)
                for p in m.packets])
            w.write(conn, t, dst.serialize_ros1(msg, "velodyne_msgs/msg/VelodyneScan"))
            if cloud_topic:
                pc2 = dst.types["sensor_msgs/msg/PointCloud2"](
                    header=head, height=1, width=0, fields=[], is_bigendian=False,
                    point_step=0, row_step=0, data=np.zeros(0, np.uint8), is_dense=True)
                w.write(cloud, t, dst.serialize_ros1(pc2, "sensor_msgs/msg/PointCloud2"))
    return bag


def test_a_ros1_velodyne_bag_reads_the_same_rotations(tmp_path):
    ros1 = open_dataset(ros1_velodyne_bag(tmp_path / "velodyne.bag"), require_poses=False,
                        min_frame_rotation_share=SHARE)
    ros2 = open_dataset(SAMPLES / VELODYNE_BAG, require_poses=False,
                        min_frame_rotation_share=SHARE)
    assert type(ros1).name == "velodyne_bag" and len(ros1) == len(ros2) == 4
    for i in range(4):
        np.testing.assert_array_equal(ros1[i].points, ros2[i].points)


def test_a_bag_two_readers_could_read_asks_for_one(tmp_path, capsys):
    bag = ros1_velodyne_bag(tmp_path / "both.bag", cloud_topic="/points")
    with pytest.raises(SystemExit) as done:
        main(["info", str(bag)])
    assert done.value.code == 2
    assert "could be read by rosbag or by velodyne_bag; choose one with --dataloader" in \
        capsys.readouterr().err
    assert len(open_dataset(bag, dataloader="velodyne_bag", require_poses=False)) == 4


def test_an_eighth_of_a_rotation_is_partial(capsys):
    """ouster-sdk flags the 8-packet frame incomplete: `info` describes it and says `map`
    refuses it; --keep-partial-frames reads it, with ouster-sdk's own point count."""
    (count, complete), = sdk_frames(SAMPLES / SHORT, (SAMPLES / SHORT).with_suffix(".json"))
    assert not complete
    out = _info(capsys, SAMPLES / SHORT)
    assert _row(out, "points per scan").startswith(f"{count:,} mean")
    assert "refuses them unless given --keep-partial-frames" in _row(out, "partial frames")
    with pytest.raises(Exception, match=f"1 partial, each covering less than {SHARE:.0%}"):
        open_dataset(SAMPLES / SHORT, require_poses=False, min_frame_rotation_share=SHARE)
    kept = open_dataset(SAMPLES / SHORT, require_poses=False, min_frame_rotation_share=SHARE,
                        keep_partial_frames=True)
    assert len(kept) == 1 and len(kept[0]) == count


def test_map_refuses_the_partial_frame_unless_kept(tmp_path, capsys):
    with pytest.raises(SystemExit) as done:
        main(["map", str(SAMPLES / SHORT), "--odometry", "kiss-icp", "--out",
              str(tmp_path / "run"), *TINY])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "holds no complete lidar frame" in err
    assert not (tmp_path / "run").exists()  # a refused map leaves no config.yaml behind
    # Kept on request, the eighth of a rotation maps, and the run reads it again for the mesh.
    run = tmp_path / "kept"
    cli("map", SAMPLES / SHORT, "--odometry", "kiss-icp", "--keep-partial-frames", "--out", run,
        *TINY, *SHORT_STEPS)
    assert json.loads((run / "run.json").read_text())["options"]["keep_partial_frames"] is True
    assert json.loads((run / "map_summary.json").read_text())["partial_frames_kept"] is True
    cli("mesh", run, "-q")
    assert _mesh_vertices(run) > 100


def test_the_wrong_metadata_is_one_sentence(capsys):
    with pytest.raises(SystemExit) as done:
        main(["info", str(SAMPLES / OS1), "--metadata", str(SAMPLES / SHORT.replace(".pcap",
                                                                                   ".json"))])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "describes 16640-byte lidar packets and the capture has none" in err


def test_a_packet_bag_read_as_clouds_lists_what_is_there(capsys):
    """Forced to the PointCloud2 reader, the ouster_ros bag has nothing to map: `info` lists its
    topics and what panomap needs, and does not suggest KISS-ICP (there is nothing to pose)."""
    out = _info(capsys, SAMPLES / OUSTER_BAG, "--dataloader", "rosbag")
    assert "/os_node0/lidar_packets" in out and "ouster_ros/msg/PacketMsg" in out
    assert "panomap needs a sensor_msgs/PointCloud2 topic" in out
    assert "kiss-icp" not in out


def test_metadata_given_as_the_data_points_at_the_capture(capsys):
    with pytest.raises(SystemExit) as done:
        main(["info", str(SAMPLES / OS1_META)])
    assert done.value.code == 2
    assert "is Ouster sensor metadata, not a recording; give the capture (.pcap) and name this " \
        "file with --metadata." in capsys.readouterr().err


def _mesh_vertices(run: Path) -> int:
    header = (run / "mesh/scene.ply").read_bytes()[:2000].decode("latin-1")
    return int(re.search(r"element vertex (\d+)", header).group(1))


# A few training steps can leave a small scene's SDF without a zero crossing at all, depending on
# the initial weights (the VLP-16 room of 15k points at 3 steps; the OS-0-32 frame at 10 once
# the default MLPs changed width); 30 give every sample here a mesh with margin.
SHORT_STEPS = ["--set", "train.iterations_per_keyframe=10", "--set", "train.final_iterations=20"]


@pytest.mark.parametrize(("sample", "steps"), [
    pytest.param(OS1, SHORT_STEPS, marks=pytest.mark.slow),
    pytest.param(OSF, SHORT_STEPS, marks=pytest.mark.slow),
    (OS0, SHORT_STEPS), (OUSTER_BAG, SHORT_STEPS), (VELODYNE_BAG, SHORT_STEPS)])
def test_map_and_mesh(tmp_path, sample, steps):
    run = tmp_path / "run"
    cli("map", SAMPLES / sample, "--odometry", "kiss-icp", "--out", run, *TINY, *steps)
    cli("mesh", run, "-q")
    assert _mesh_vertices(run) > 1000
    summary = json.loads((run / "map_summary.json").read_text())
    assert summary["partial_frames_dropped"] == 0


@pytest.mark.slow
def test_ouster_poses_match_ouster_sdks_kiss_icp(tmp_path):
    """The capture's KISS-ICP trajectory against the one ouster-sdk made (the sample's
    _poses_kitti.txt): within 5 cm at every frame."""
    run = tmp_path / "run"
    cli("map", SAMPLES / OS1, "--odometry", "kiss-icp", "--out", run, *TINY)
    ours = np.loadtxt(run / "poses_kitti.txt").reshape(-1, 3, 4)
    theirs = np.loadtxt(SAMPLES / OS1.replace(".pcap", "_poses_kitti.txt")).reshape(-1, 3, 4)
    assert ours.shape == theirs.shape == (3, 3, 4)
    assert np.abs(ours[:, :, 3] - theirs[:, :, 3]).max() < 0.05

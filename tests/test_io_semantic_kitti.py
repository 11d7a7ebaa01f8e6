"""The SemanticKITTI reader and writers on the real KITTI seq-00 scans."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from panomap.io import Dataset, open_dataset
from panomap.io.poses import read_calib, read_kitti_poses, rotation_matrices
from panomap.io.semantic_kitti import (
    SemanticKittiSequence,
    write_calib,
    write_poses,
    write_scan,
    write_times,
)


def _readme_histogram(kitti_mini) -> dict[int, int]:
    """The frame-0 class table of the data folder's README (| id | class | points |)."""
    text = (kitti_mini / "README.md").read_text()
    rows = re.findall(r"^\| (\d+) \| ([a-z-]+) \| (\d+) \|$", text, flags=re.M)
    assert len(rows) == 17
    return {int(rid): int(n) for rid, _, n in rows}


def test_point_counts_and_label_presence(kitti_mini):
    seq = SemanticKittiSequence(kitti_mini, "00")
    assert len(seq) == 6
    assert [len(seq[i]) for i in range(3)] == [124668, 124605, 124478]
    assert [seq.num_points(i) for i in range(3)] == [124668, 124605, 124478]
    assert seq.num_labelled() == 3
    assert [seq[i].has_labels for i in range(6)] == [True] * 3 + [False] * 3
    scan = seq[1]
    assert scan.index == 1 and scan.path.name == "000001.bin"
    assert scan.points.dtype == np.float32 and scan.points.shape == (124605, 3)
    assert scan.remission.shape == (124605,) and scan.pose.shape == (4, 4)
    assert seq[3].semantic is None and seq[3].instance is None


def test_semantic_and_instance_decoding(kitti_mini):
    scan = SemanticKittiSequence(kitti_mini)[0]
    ids, counts = np.unique(scan.semantic, return_counts=True)
    assert dict(zip(ids.tolist(), counts.tolist(), strict=True)) == _readme_histogram(kitti_mini)
    raw = np.fromfile(kitti_mini / "sequences/00/labels/000000.label", dtype=np.uint32)
    np.testing.assert_array_equal(scan.instance.astype(np.uint32) << 16 | scan.semantic, raw)
    assert np.unique(scan.instance).size == 15  # the README's "15 instance ids" (0 included)
    # Instances sit on things (cars, the moving motorcyclist), never on stuff such as road.
    assert set(np.unique(scan.semantic[scan.instance > 0]).tolist()) == {10, 255}


def test_lidar_moves_069_m_forward_from_frame_0_to_1(kitti_mini):
    seq = SemanticKittiSequence(kitti_mini)
    step = seq.poses[1, :3, 3] - seq.poses[0, :3, 3]
    assert step[0] == pytest.approx(0.685, abs=0.01)
    assert abs(step[1]) < 0.05 and abs(step[2]) < 0.05
    np.testing.assert_allclose(seq.poses[:, 0, 3], [0, 0.685, 1.382, 2.099, 2.831, 3.577],
                               atol=2e-3)


def test_pose_is_inv_tr_p_tr_made_orthonormal(kitti_mini):
    seq_dir = kitti_mini / "sequences" / "00"
    tr = read_calib(seq_dir / "calib.txt")["Tr"]
    raw = np.linalg.inv(tr) @ read_kitti_poses(seq_dir / "poses.txt") @ tr
    seq = SemanticKittiSequence(kitti_mini)
    np.testing.assert_array_equal(seq.poses[:, :3, 3], raw[:, :3, 3])
    # KITTI's 7-digit rotations are ~1e-7 from orthonormal; the reader's are exact rotations,
    # built from the quaternions it keeps for `panomap convert` (measured change: 4.9e-8).
    rot = seq.poses[:, :3, :3]
    np.testing.assert_allclose(rot, raw[:, :3, :3], atol=1e-7, rtol=0)
    assert np.abs(np.swapaxes(raw[:, :3, :3], 1, 2) @ raw[:, :3, :3] - np.eye(3)).max() > 1e-8
    np.testing.assert_allclose(np.swapaxes(rot, 1, 2) @ rot, np.tile(np.eye(3), (6, 1, 1)),
                               atol=1e-15, rtol=0)
    np.testing.assert_array_equal(rotation_matrices(seq.pose_quaternions), rot)


def test_poses_align_consecutive_scans(kitti_mini):
    """Static structure of frame 1 lands on frame 0 under the poses; without them it does not."""
    seq = SemanticKittiSequence(kitti_mini)
    a, b = seq[0], seq[1]
    keep = np.isin(b.semantic, [50, 71, 80])  # building, trunk, pole: static and well shaped
    tree = cKDTree(a.points_world())
    posed, _ = tree.query(b.select(keep).points_world())
    unposed, _ = tree.query(b.select(keep).points.astype(np.float64))
    assert np.median(posed) < 0.08
    assert np.median(posed) < 0.5 * np.median(unposed)


def test_sequence_names_and_paths(kitti_mini):
    seq_dir = kitti_mini / "sequences" / "00"
    for root, sequence in ((kitti_mini, 0), (kitti_mini, "0"), (kitti_mini / "sequences", "00"),
                           (seq_dir, "99")):  # a sequence folder itself ignores the name
        assert SemanticKittiSequence(root, sequence).seq_dir == seq_dir
    ds = open_dataset(kitti_mini, sequence="00")
    assert isinstance(ds, SemanticKittiSequence) and isinstance(ds, Dataset)
    assert ds.times is not None and ds.times[1] == pytest.approx(0.1037359)


def test_write_read_round_trip_is_byte_exact(kitti_mini, tmp_path):
    src = SemanticKittiSequence(kitti_mini)
    seq_dir = tmp_path / "sequences" / "00"
    for i in range(2):
        s = src[i]
        write_scan(seq_dir, i, s.points, s.remission, s.semantic, s.instance)
    write_calib(seq_dir, src.tr_cam_from_velo)
    write_poses(seq_dir, src.poses[:2], src.tr_cam_from_velo)
    write_times(seq_dir, src.times[:2])
    out = SemanticKittiSequence(tmp_path, "00")
    for name in ("velodyne/000000.bin", "labels/000000.label", "velodyne/000001.bin"):
        assert (seq_dir / name).read_bytes() == (kitti_mini / "sequences/00" / name).read_bytes()
    np.testing.assert_allclose(out.poses, src.poses[:2], atol=1e-8)
    np.testing.assert_allclose(out.tr_cam_from_velo, src.tr_cam_from_velo, atol=1e-12)
    np.testing.assert_allclose(out.times, src.times[:2], rtol=1e-6)
    assert not list(seq_dir.rglob("*.tmp"))  # atomic writes leave no temp files


def test_write_scan_without_labels_and_synthetic_poses(tmp_path):
    rng = np.random.default_rng(0)
    seq_dir = tmp_path / "sequences" / "03"
    pts = rng.normal(size=(50, 3)).astype(np.float32)
    write_scan(seq_dir, 0, pts, np.ones(50))
    write_scan(seq_dir, 1, pts + 1, np.zeros(50), np.full(50, 40), np.arange(50))
    pose = np.eye(4)
    pose[:3, 3] = [2.0, -1.0, 0.5]
    tr = np.eye(4)
    tr[:3, :3] = [[0, -1, 0], [0, 0, -1], [1, 0, 0]]  # KITTI-like axis swap, LiDAR to camera
    write_calib(seq_dir, tr)
    write_poses(seq_dir, np.stack([np.eye(4), pose]), tr)
    seq = SemanticKittiSequence(tmp_path, 3)
    assert not seq[0].has_labels and seq[1].has_labels and seq.num_labelled() == 1
    np.testing.assert_allclose(seq.poses[1], pose, atol=1e-9)
    np.testing.assert_array_equal(seq[1].instance, np.arange(50))
    np.testing.assert_allclose(seq[1].points_world(), pts + 1 + pose[:3, 3], atol=1e-5)
    assert seq.times is None

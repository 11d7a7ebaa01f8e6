"""The generic folder loader: .ply/.pcd/.bin scans, KITTI or TUM poses, optional labels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from panomap.errors import DataError
from panomap.io import DATALOADERS, Dataset, open_dataset
from panomap.io.folder import FolderDataset, write_folder_poses, write_folder_scan
from panomap.io.poses import read_tum_poses
from panomap.io.semantic_kitti import SemanticKittiSequence


@pytest.fixture(scope="module")
def real_scans(kitti_mini):
    """Frames 0-2 of the real sequence, thinned to every 50th point to keep the tests quick."""
    seq = SemanticKittiSequence(kitti_mini)
    return [seq[i].select(np.arange(len(seq[i])) % 50 == 0) for i in range(3)], seq.poses[:3]


def _random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    poses[:, :3, 3] = rng.uniform(-50, 50, size=(n, 3))
    return poses


@pytest.mark.parametrize("fmt", ["ply", "pcd", "bin"])
@pytest.mark.parametrize("pose_fmt", ["kitti", "tum"])
def test_round_trip(tmp_path, real_scans, fmt, pose_fmt):
    scans, _ = real_scans
    poses = _random_poses(3)
    for s in scans:
        write_folder_scan(tmp_path, s.index, s.points, s.remission, s.semantic, s.instance, fmt=fmt)
    write_folder_poses(tmp_path, poses, fmt=pose_fmt, times=np.array([0.0, 0.1, 0.2]))
    ds = open_dataset(tmp_path)
    assert isinstance(ds, FolderDataset) and isinstance(ds, Dataset)
    assert ds.pose_format == pose_fmt
    assert len(ds) == 3 and ds.num_labelled() == 3
    np.testing.assert_allclose(ds.poses, poses, atol=1e-8)
    for s in scans:
        got = ds[s.index]
        assert got.points.dtype == np.float32 and got.path.suffix == f".{fmt}"
        np.testing.assert_array_equal(got.points, s.points)
        np.testing.assert_array_equal(got.remission, s.remission)
        np.testing.assert_array_equal(got.semantic, s.semantic)
        np.testing.assert_array_equal(got.instance, s.instance)
        assert ds.num_points(s.index) == len(s)
    if pose_fmt == "tum":
        np.testing.assert_allclose(ds.times, [0.0, 0.1, 0.2])
    assert not [p for p in tmp_path.rglob("*") if "tmp" in p.name]


def test_scans_without_labels(tmp_path, real_scans):
    scans, poses = real_scans
    for s in scans[:2]:
        write_folder_scan(tmp_path / "scans", s.index, s.points, s.remission, fmt="pcd")
    write_folder_poses(tmp_path, poses[:2])
    ds = open_dataset(tmp_path)  # scans may live in PATH/scans/
    assert ds.num_labelled() == 0 and not ds[1].has_labels
    np.testing.assert_allclose(ds[1].points_world(), scans[1].points_world(), atol=1e-5)


def test_tum_quaternion_convention(tmp_path):
    """TUM quaternions are x y z w: a 90-degree yaw is (0, 0, sin 45, cos 45)."""
    s = np.sqrt(0.5)
    (tmp_path / "poses.txt").write_text(f"12.5 1 2 3 0 0 {s} {s}\n")
    times, poses = read_tum_poses(tmp_path / "poses.txt")
    assert times[0] == 12.5
    np.testing.assert_allclose(poses[0, :3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(poses[0, :3, 3], [1, 2, 3])


def test_dataloader_override(kitti_mini, tmp_path, real_scans):
    scans, poses = real_scans
    write_folder_scan(tmp_path, 0, scans[0].points, scans[0].remission, fmt="bin")
    write_folder_poses(tmp_path, poses[:1])
    assert set(DATALOADERS) == {"semantic_kitti", "folder", "rosbag", "ouster", "velodyne",
                                "ouster_osf", "ouster_bag", "velodyne_bag"}
    assert isinstance(open_dataset(tmp_path, dataloader="folder"), FolderDataset)
    with pytest.raises(DataError, match="has no sequences/ folder"):
        open_dataset(tmp_path, dataloader="semantic_kitti")
    # The velodyne/ folder of a SemanticKITTI sequence is itself a folder of .bin scans, but it
    # has no poses file of its own: forcing the folder loader there says so.
    with pytest.raises(DataError, match="has no poses file"):
        open_dataset(kitti_mini / "sequences/00/velodyne", dataloader="folder")


def test_labels_folder_wins_and_is_checked(tmp_path, real_scans):
    scans, poses = real_scans
    s = scans[0]
    write_folder_scan(tmp_path, 0, s.points, s.remission, s.semantic, s.instance, fmt="bin")
    write_folder_poses(tmp_path, poses[:1])
    assert (tmp_path / "labels" / "000000.label").is_file()
    lbl = tmp_path / "labels" / "000000.label"
    lbl.write_bytes(lbl.read_bytes()[:-8])
    with pytest.raises(DataError, match="labels but its scan 000000.bin"):
        FolderDataset(tmp_path)


def test_truncated_ply_names_the_file(tmp_path, real_scans):
    scans, poses = real_scans
    path = write_folder_scan(tmp_path, 0, scans[0].points, scans[0].remission)
    path.write_bytes(path.read_bytes()[:-100])
    write_folder_poses(tmp_path, poses[:1])
    with pytest.raises(DataError, match=r"000000\.ply: is not a readable PLY point cloud"):
        open_dataset(tmp_path)[0]


def test_without_poses_the_one_dispatcher_reads_the_scans_for_odometry(tmp_path, real_scans,
                                                                      kitti_copy):
    scans, _ = real_scans
    for s in scans:
        write_folder_scan(tmp_path, s.index, s.points, s.remission, s.semantic, s.instance)
    with pytest.raises(DataError, match="has no poses file"):
        open_dataset(tmp_path)
    ds = open_dataset(tmp_path, require_poses=False)
    assert isinstance(ds, FolderDataset) and len(ds) == 3
    assert np.array_equal(ds.poses, np.tile(np.eye(4), (3, 1, 1)))
    assert np.array_equal(ds[1].points, scans[1].points)
    # A SemanticKITTI sequence without poses.txt and calib.txt (KITTI's test sequences).
    seq = next(kitti_copy.rglob("poses.txt")).parent
    (seq / "poses.txt").unlink()
    (seq / "calib.txt").unlink()
    with pytest.raises(DataError, match="poses file is missing|calib"):
        open_dataset(kitti_copy)
    kitti = open_dataset(kitti_copy, require_poses=False)
    bins = sorted((seq / "velodyne").glob("*.bin"))
    assert isinstance(kitti, SemanticKittiSequence) and len(kitti) == len(bins) >= 2
    assert np.array_equal(kitti[0].pose, np.eye(4))
    assert kitti.num_labelled() == len(list((seq / "labels").glob("*.label")))


def test_info_describes_a_folder_without_poses(tmp_path, capsys, monkeypatch):
    """Two .pcd scans and no poses file (issue #28's gicp/): `info` reads them and says how to
    map them, where it used to refuse."""
    from helpers import cli

    rng = np.random.default_rng(0)
    for i in range(2):
        write_folder_scan(tmp_path, i, rng.normal(size=(300 + i, 3)).astype(np.float32),
                          np.ones(300 + i, np.float32), fmt="pcd")
    monkeypatch.setenv("COLUMNS", "250")  # one table row a line
    cli("info", tmp_path)
    out = " ".join(capsys.readouterr().out.split())
    assert "│ scans │ 2 │" in out and "300 min, 301 max" in out
    assert "none (has no poses file (looked for poses.txt" in out
    assert "map it with `--odometry kiss-icp`" in out

"""Every bad-input case raises DataError/ConfigError with one sentence naming the file."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from panomap.errors import ConfigError, DataError
from panomap.io import open_dataset
from panomap.io.folder import FolderDataset, write_folder_poses, write_folder_scan


def _seq(root):
    return root / "sequences" / "00"


def _one_sentence(err: pytest.ExceptionInfo, name: str) -> str:
    msg = str(err.value)
    assert "\n" not in msg and msg.endswith((".", "?")), msg
    assert name in msg, msg
    return msg


def _open_and_read_all(root):
    ds = open_dataset(root, "00")
    for i in range(len(ds)):
        ds[i]
    return ds


def test_the_copy_itself_is_valid(kitti_copy):
    ds = _open_and_read_all(kitti_copy)
    assert len(ds) == 3 and ds.num_labelled() == 3


def test_bin_size_not_multiple_of_16(kitti_copy):
    path = _seq(kitti_copy) / "velodyne" / "000001.bin"
    os.truncate(path, path.stat().st_size - 6)
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)  # found up front, from the file size
    assert "multiple of 16" in _one_sentence(err, "000001.bin")


def test_label_count_differs_from_scan(kitti_copy):
    path = _seq(kitti_copy) / "labels" / "000002.label"
    os.truncate(path, path.stat().st_size - 4 * 10)
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    msg = _one_sentence(err, "000002.label")
    assert "124468 labels" in msg and "124478 points" in msg


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_inf_coordinates(kitti_copy, bad):
    path = _seq(kitti_copy) / "velodyne" / "000000.bin"
    data = np.fromfile(path, dtype=np.float32).reshape(-1, 4)
    data[[5, 77], 1] = bad
    data.tofile(path)
    ds = open_dataset(kitti_copy)  # content is checked on read, not up front
    with pytest.raises(DataError) as err:
        ds[0]
    assert "2 points have NaN or inf" in _one_sentence(err, "000000.bin")


def test_empty_scan(kitti_copy):
    (_seq(kitti_copy) / "velodyne" / "000001.bin").write_bytes(b"")
    (_seq(kitti_copy) / "labels" / "000001.label").unlink()
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    assert "empty" in _one_sentence(err, "000001.bin")


def test_empty_ply_scan(tmp_path):
    write_folder_scan(tmp_path, 0, np.zeros((0, 3)), np.zeros(0))
    write_folder_poses(tmp_path, np.eye(4)[None])
    ds = FolderDataset(tmp_path)
    with pytest.raises(DataError) as err:
        ds[0]
    assert "no points" in _one_sentence(err, "000000.ply")


@pytest.mark.parametrize("keep", [2, 4])
def test_fewer_or_more_poses_than_scans(kitti_copy, kitti_mini, keep):
    lines = (kitti_mini / "sequences/00/poses.txt").read_text().splitlines()[:keep]
    (_seq(kitti_copy) / "poses.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    assert f"{keep} poses for 3 scans" in _one_sentence(err, "poses.txt")


def test_folder_pose_count(tmp_path):
    for i in range(3):
        write_folder_scan(tmp_path, i, np.ones((4, 3)) * i, np.zeros(4), fmt="bin")
    write_folder_poses(tmp_path, np.stack([np.eye(4)] * 2), fmt="tum")
    with pytest.raises(DataError) as err:
        open_dataset(tmp_path)
    assert "2 poses for 3 scans" in _one_sentence(err, "poses.txt")


def _edit_calib(root, edit):
    path = _seq(root) / "calib.txt"
    path.write_text(edit(path.read_text()))


@pytest.mark.parametrize(
    ("edit", "expect"),
    [
        (lambda t: "\n".join(x for x in t.splitlines() if not x.startswith("Tr:")), "no 'Tr:'"),
        (lambda t: t.replace("Tr: 4.276802385584e-04 ", "Tr: "), "11 numbers instead of 12"),
        (lambda t: t.replace("Tr: 4.276802385584e-04", "Tr: abc"), "non-numeric"),
        (lambda t: t.replace("P2: ", "P2 "), "not of the form 'KEY: values'"),
    ],
    ids=["missing-Tr", "wrong-count", "non-numeric", "no-colon"],
)
def test_malformed_calib(kitti_copy, edit, expect):
    _edit_calib(kitti_copy, edit)
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    assert expect in _one_sentence(err, "calib.txt")


def test_calib_time_line_is_tolerated(kitti_copy):
    _edit_calib(kitti_copy, lambda t: "calib_time: 09-Jan-2012 13:57:47\n" + t)
    assert len(open_dataset(kitti_copy)) == 3


def test_unknown_raw_label_ids(kitti_copy):
    path = _seq(kitti_copy) / "labels" / "000000.label"
    raw = np.fromfile(path, dtype=np.uint32)
    raw[:3] = (7 << 16) | np.array([33, 300, 33], dtype=np.uint32)
    raw.tofile(path)
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)[0]
    assert "raw label ids 33, 300 are not in" in _one_sentence(err, "000000.label")


def test_missing_sequence_folder(kitti_copy):
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy, sequence="08")
    msg = _one_sentence(err, str(kitti_copy / "sequences" / "08"))
    assert "sequences found: 00" in msg


def test_missing_path_and_unknown_layout(tmp_path):
    with pytest.raises(DataError) as err:
        open_dataset(tmp_path / "nope")
    _one_sentence(err, "nope")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(DataError) as err:
        open_dataset(tmp_path)
    assert "neither a SemanticKITTI dataset" in _one_sentence(err, str(tmp_path))


def test_unknown_dataloader_suggests_closest(kitti_copy):
    with pytest.raises(ConfigError) as err:
        open_dataset(kitti_copy, dataloader="semantickitti")
    assert "did you mean 'semantic_kitti'?" in _one_sentence(err, "semantickitti")


def test_bad_poses_file(kitti_copy):
    (_seq(kitti_copy) / "poses.txt").write_text("1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    assert "line 1 has 11 numbers" in _one_sentence(err, "poses.txt")
    # A mirror image or a scaled matrix is a wrong file, not KITTI's 7-digit round-off.
    for rot in ("1 0 0 0 0 1 0 0 0 0 -1 0", "2 0 0 0 0 2 0 0 0 0 2 0"):
        (_seq(kitti_copy) / "poses.txt").write_text(f"{rot}\n" * 3)
        with pytest.raises(DataError) as err:
            open_dataset(kitti_copy)
        assert "the pose of scan 0 has a rotation part that is not a rotation" in _one_sentence(
            err, "poses.txt")
    (_seq(kitti_copy) / "poses.txt").write_bytes(b"\x89\xff\xfe binary")
    with pytest.raises(DataError) as err:
        open_dataset(kitti_copy)
    assert "is a binary file" in _one_sentence(err, "poses.txt")


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "panomap.cli", *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_prints_one_sentence_and_exits_2(kitti_copy):
    os.truncate(_seq(kitti_copy) / "velodyne" / "000002.bin", 1000)
    res = _cli("info", str(kitti_copy))
    assert res.returncode == 2
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr + res.stdout
    assert lines[0].startswith("error: ") and "000002.bin" in lines[0]
    assert "not a multiple of 16" in lines[0]


def test_cli_missing_sequence_exits_2(kitti_copy):
    res = _cli("info", str(kitti_copy), "--sequence", "5")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "sequences/05: no such sequence folder (sequences found: 00)." in res.stderr


@pytest.mark.parametrize("fmt", ["ply", "bin"])
def test_folder_writer_refuses_mismatched_lengths(tmp_path, fmt):
    pts = np.zeros((5, 3), np.float32)
    with pytest.raises(DataError, match="scan 0: 4 remissions for 5 points"):
        write_folder_scan(tmp_path, 0, pts, np.zeros(4), fmt=fmt)
    with pytest.raises(DataError, match="scan 0: 3 labels for 5 points"):
        write_folder_scan(tmp_path, 0, pts, np.zeros(5), semantic=np.full(3, 40), fmt=fmt)
    assert not list(tmp_path.glob("*.*"))  # nothing half-written

"""``panomap --help``, ``panomap info`` on the real scans and on broken folders."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np

from panomap.io.folder import write_folder_poses, write_folder_scan


def _cli(*args):
    env = {**os.environ, "COLUMNS": "120"}
    return subprocess.run([sys.executable, "-m", "panomap.cli", *args], capture_output=True,
                          text=True, timeout=600, env=env)


def _row(out: str, name: str) -> str:
    match = re.search(rf"│ {re.escape(name)}\s+│ (.+?)\s+│", out)
    assert match, f"no row '{name}' in:\n{out}"
    return match.group(1)


def test_help_lists_commands():
    res = _cli("--help")
    assert res.returncode == 0
    assert "info" in res.stdout and "config" in res.stdout


def test_info_on_real_sequence(kitti_mini):
    res = _cli("info", str(kitti_mini), "--sequence", "00")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    counts = [124668, 124605, 124478, 124167, 123969, 123924]  # the data README's table
    assert _row(out, "format") == "semantic_kitti"
    assert _row(out, "scans") == "6"
    assert _row(out, "points per scan") == (f"{np.mean(counts):,.0f} mean, {min(counts):,} "
                                            f"min, {max(counts):,} max")
    assert _row(out, "labelled scans") == "3"
    length = float(_row(out, "trajectory length").split()[0])
    assert abs(length - 3.58) < 0.01  # x positions 0 .. 3.577 m, nearly straight
    lo, hi = re.findall(r"\[([^\]]+)\]", _row(out, "point bounds (world)"))
    assert all(-100 < float(v) < 0 for v in lo.split(", ")[:2])
    assert all(0 < float(v) < 100 for v in hi.split(", ")[:2])
    # The class histogram of frame 0, with names.
    assert "classes in scan 0" in out
    assert re.search(r"│\s+40 │ road\s+│\s+34228 │", out)
    assert re.search(r"│\s+255 │ moving-motorcyclist\s+│\s+88 │", out)
    assert "15 distinct instance ids (14 objects)" in out


def test_info_on_folder_and_truncated_bin(tmp_path, kitti_mini):
    rng = np.random.default_rng(0)
    for i in range(3):
        write_folder_scan(tmp_path, i, rng.normal(size=(100, 3)), np.zeros(100), fmt="bin")
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, 0, 3] = [0.0, 1.0, 3.0]
    write_folder_poses(tmp_path, poses, fmt="tum")
    res = _cli("info", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert _row(res.stdout, "format") == "folder"
    assert _row(res.stdout, "trajectory length") == "3.000 m"
    assert "no scan carries labels" in res.stdout

    path = tmp_path / "000001.bin"
    os.truncate(path, path.stat().st_size - 3)
    res = _cli("info", str(tmp_path))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr + res.stdout
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert lines == [
        f"error: {path}: size 1597 bytes is not a multiple of 16 (float32 x, y, z, remission),"
        " so the file is truncated or not a KITTI scan."
    ]


def test_info_unknown_dataloader_exits_2(kitti_mini):
    res = _cli("info", str(kitti_mini), "--dataloader", "kitty")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "--dataloader kitty: no such dataloader" in res.stderr


def test_info_on_an_empty_times_file_is_one_sentence_without_numpy_warnings(tmp_path, kitti_mini):
    import shutil

    data = tmp_path / "kitti"
    shutil.copytree(kitti_mini, data, symlinks=True)
    times = next(data.glob("sequences/*/times.txt"))
    times.write_text("")
    res = _cli("info", str(data))
    assert res.returncode == 2, res.stdout
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Warning" not in res.stderr, res.stderr
    assert lines[0].startswith(f"error: {times}: holds 0 times for ")

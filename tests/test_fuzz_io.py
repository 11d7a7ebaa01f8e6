"""Property tests of the dataset readers: KITTI .bin/.label/poses/calib/times, TUM poses,
PLY and PCD scans, and a whole SemanticKITTI sequence with one file broken."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fuzz_helpers import (
    FUZZ,
    OUTCOMES,
    mutate,
    number_lines,
    reads_or_names,
    scratch,
)
from hypothesis import given
from hypothesis import strategies as st

from panomap.io import checks
from panomap.io.folder import read_scan_file, write_folder_scan
from panomap.io.poses import detect_pose_format, read_calib, read_kitti_poses, read_tum_poses

FLOATS = st.floats(width=32, allow_nan=True, allow_infinity=True)


def _points(draw, n_max: int = 20) -> np.ndarray:
    n = draw(st.integers(0, n_max))
    return np.array(draw(st.lists(FLOATS, min_size=4 * n, max_size=4 * n)),
                    np.float32).reshape(n, 4)


@FUZZ
@given(st.data())
def test_kitti_bin(data):
    raw = data.draw(st.one_of(st.binary(max_size=200), st.just(b"")))
    if data.draw(st.booleans()):
        raw = _points(data.draw).tobytes()
    with scratch() as d:
        path = d / "000000.bin"
        path.write_bytes(raw)
        out = reads_or_names(lambda: checks.read_bin(path), path)
        if out is not None:
            points, remission = out
            assert points.shape == (len(raw) // 16, 3) and remission.shape == (len(points),)
            assert np.isfinite(points).all()


@FUZZ
@given(st.data())
def test_kitti_label(data):
    n = data.draw(st.integers(1, 12))
    ids = data.draw(st.lists(st.integers(0, 2**32 - 1), min_size=0, max_size=14))
    raw = np.array(ids, np.uint32).tobytes()
    raw = mutate(raw, data.draw) if data.draw(st.booleans()) else raw
    with scratch() as d:
        scan, path = d / "000000.bin", d / "000000.label"
        np.zeros((n, 4), np.float32).tofile(scan)
        path.write_bytes(raw)
        out = reads_or_names(lambda: checks.read_label(path, scan, n), path)
        if out is not None:
            semantic, instance = out
            assert semantic.shape == instance.shape == (n,)


@FUZZ
@given(number_lines(10, 14))
def test_kitti_poses(text):
    with scratch() as d:
        path = d / "poses.txt"
        path.write_text(text)
        poses = reads_or_names(lambda: read_kitti_poses(path), path)
        if poses is not None:
            assert poses.ndim == 3 and poses.shape[1:] == (4, 4) and np.isfinite(poses).all()


@FUZZ
@given(st.one_of(number_lines(6, 9), st.binary(max_size=100).map(
    lambda b: b.decode("latin-1"))))
def test_tum_poses_and_format_detection(text):
    with scratch() as d:
        path = d / "poses.tum"
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
        fmt = reads_or_names(lambda: detect_pose_format(path), path)
        assert fmt in (None, "kitti", "tum")
        out = reads_or_names(lambda: read_tum_poses(path), path)
        if out is not None:
            times, poses = out
            assert poses.shape == (len(times), 4, 4) and np.isfinite(poses).all()


@FUZZ
@given(st.data())
def test_calib(data):
    key = st.sampled_from(["P0:", "P1:", "Tr:", "calib_time:", "Tr", "X:", ":", "Tr::"])
    line = st.tuples(key, number_lines(0, 13)).map(lambda kv: kv[0] + " " + kv[1])
    text = "\n".join(data.draw(st.lists(line, max_size=6)))
    with scratch() as d:
        path = d / "calib.txt"
        path.write_text(text)
        calib = reads_or_names(lambda: read_calib(path), path)
        if calib is not None:
            assert calib["Tr"].shape == (4, 4)


def _valid_scan_bytes(d: Path, fmt: str, draw) -> bytes:
    pts = _points(draw, 8)
    pts = np.nan_to_num(pts, nan=0.0, posinf=1.0, neginf=-1.0) if draw(st.booleans()) else pts
    semantic = np.full(len(pts), 40, np.uint16) if fmt == "ply" and draw(st.booleans()) else None
    try:
        path = write_folder_scan(d / "src", 0, pts[:, :3], pts[:, 3], semantic, None, fmt=fmt)
    except Exception:  # Open3D refuses to write some clouds (e.g. empty): use a bare header
        return b"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
    return path.read_bytes()


@pytest.mark.parametrize("fmt", ["ply", "pcd"])
@FUZZ
@given(st.data())
def test_scan_files(fmt, data):
    """A mutated PLY or PCD scan reads as finite points or is named, nothing else."""
    with scratch() as d:
        raw = mutate(_valid_scan_bytes(d, fmt, data.draw), data.draw)
        path = d / f"000000.{fmt}"
        path.write_bytes(raw)
        out = reads_or_names(lambda: read_scan_file(path), path)
        if out is not None:
            points, remission, semantic, _ = out
            assert points.shape == (len(remission), 3) and np.isfinite(points).all()
            assert semantic is None or semantic.shape == (len(points),)


@FUZZ
@given(st.data())
def test_semantic_kitti_sequence_with_one_file_broken(kitti_copy, data):
    """The real KITTI frames 0-2 with one of their files cut, flipped or spliced."""
    import shutil

    from panomap.io.semantic_kitti import SemanticKittiSequence

    with scratch() as d:
        shutil.copytree(kitti_copy, d / "kitti")
        seq = d / "kitti" / "sequences" / "00"
        files = sorted(p for p in seq.rglob("*") if p.is_file())
        victim = data.draw(st.sampled_from(files))
        victim.write_bytes(mutate(victim.read_bytes(), data.draw))

        def read_all():
            s = SemanticKittiSequence(d / "kitti", "00")
            return [s[i] for i in range(len(s))]

        try:
            scans = read_all()
        except Exception as err:
            from panomap.errors import PanomapError

            assert isinstance(err, PanomapError), f"{victim.name}: {err!r}"
            assert "\n" not in str(err).strip()
            OUTCOMES["kitti sequence", "refused"] += 1
            return
        OUTCOMES["kitti sequence", "read"] += 1
        assert all(np.isfinite(s.points).all() and np.isfinite(s.pose).all() for s in scans)


@FUZZ
@given(st.data())
def test_ascii_pcd_row_counts_and_words(data):
    """An ASCII PCD whose rows, values per row or words differ from its header (issue 30: fewer
    rows were padded with uninitialised memory, 'abc' read as 0): the points read are exactly
    the file's numbers, or the file is named."""
    n = data.draw(st.integers(1, 8))
    word = st.one_of(st.floats(-1e3, 1e3, allow_nan=False).map(repr),
                     st.sampled_from(["abc", "", "1e", "--1", "0x10", "nan", "inf"]))
    rows = data.draw(st.lists(st.lists(word, min_size=0, max_size=5), min_size=0,
                              max_size=n + 2))
    text = ("VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
            f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
            + "".join(" ".join(r) + "\n" for r in rows))
    with scratch() as d:
        path = d / "000000.pcd"
        path.write_text(text)
        out = reads_or_names(lambda: read_scan_file(path), path)
        if out is not None:
            written = np.array([[float(w) for w in r] for r in rows if r], np.float32)
            assert np.array_equal(out[0], written[:, :3])


@FUZZ
@given(st.data())
def test_ply_scans_with_list_properties(data):
    """A scan PLY in which any property may be a list (issue 30: a ValueError escaped)."""
    props = ["x", "y", "z", "intensity"]
    listed = data.draw(st.sets(st.sampled_from(props)))
    head = "".join(f"property list uchar float {p}\n" if p in listed else f"property float {p}\n"
                   for p in props)
    row = " ".join("2 1 1" if p in listed else "1" for p in props)
    with scratch() as d:
        path = d / "000000.ply"
        path.write_text(f"ply\nformat ascii 1.0\nelement vertex 3\n{head}end_header\n"
                        + f"{row}\n" * 3)
        out = reads_or_names(lambda: read_scan_file(path), path)
        assert (out is None) == bool(listed)

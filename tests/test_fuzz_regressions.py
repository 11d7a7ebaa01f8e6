"""Every crash the property tests (tests/test_fuzz_*.py) found, kept as a plain regression test.

Each input used to raise something other than a one-sentence PanomapError naming the file.
"""

from __future__ import annotations

import pytest

from panomap.errors import DataError


@pytest.mark.parametrize("raw", [b"\x80", b"[1, 2]", b"{\"data\": 5}", b"[" * 100_000,
                                 b"{\"options\": {\"evil\": 1}}", b"{\"options\": [1]}"])
def test_run_json_that_is_binary_not_an_object_or_too_deep(tmp_path, raw):
    """Found by test_run_folders: a binary run.json raised UnicodeDecodeError, a list one
    TypeError, a deeply nested one RecursionError."""
    from panomap.run import Run

    (tmp_path / "run.json").write_bytes(raw)
    with pytest.raises(DataError, match="run.json"):
        assert Run.open(tmp_path).data_path is None


@pytest.mark.parametrize("fmt, old, new", [
    ("pcd", b"POINTS 50", b"POINTS 900000000000"), ("pcd", b"WIDTH 50", b"WIDTH 900000000000"),
    ("ply", b"element vertex 50", b"element vertex 900000000000")])
def test_a_scan_header_declaring_more_points_than_the_file_holds(tmp_path, fmt, old, new):
    """Found by test_scan_files[pcd]: Open3D sized its buffers from such a header, allocated ~21 GB
    and the OOM killer ended the test run; now the header is checked against the file size."""
    import numpy as np

    from panomap.io.folder import read_scan_file, write_folder_scan

    path = write_folder_scan(tmp_path, 0, np.ones((50, 3)), np.ones(50), fmt=fmt)
    raw = path.read_bytes()
    assert old in raw
    path.write_bytes(raw.replace(old, new))
    with pytest.raises(DataError, match="header declares .*900000000000"):
        read_scan_file(path)


def test_a_pcd_header_with_an_unknown_field_type(tmp_path):
    """Found by test_scan_files[pcd]: Open3D's RuntimeError 'Unsupported data type' escaped."""
    import numpy as np

    from panomap.io.folder import read_scan_file, write_folder_scan

    path = write_folder_scan(tmp_path, 0, np.ones((5, 3)), np.ones(5), fmt="pcd")
    path.write_bytes(path.read_bytes().replace(b"TYPE F F F F", b"TYPE Q F F F"))
    with pytest.raises(DataError, match="000000.pcd: is not a readable PCD"):
        read_scan_file(path)

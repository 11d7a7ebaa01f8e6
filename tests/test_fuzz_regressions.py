"""Every crash the property tests (tests/test_fuzz_*.py) found, kept as a plain regression test.

Each input used to raise something other than a one-sentence PanomapError naming the file.
"""

from __future__ import annotations

import re
import subprocess
import sys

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
    # Open3D reads PCD counts as int32 (9e11 saturates at 2^31 - 1); the check counts as it does
    with pytest.raises(DataError, match="000000.(ply|pcd): its (PCD )?header declares "
                                        ".*(900000000000|2147483647)"):
        read_scan_file(path)


def test_a_pcd_header_with_an_unknown_field_type(tmp_path):
    """Found by test_scan_files[pcd]: Open3D's RuntimeError 'Unsupported data type' escaped."""
    import numpy as np

    from panomap.io.folder import read_scan_file, write_folder_scan

    path = write_folder_scan(tmp_path, 0, np.ones((5, 3)), np.ones(5), fmt="pcd")
    path.write_bytes(path.read_bytes().replace(b"TYPE F F F F", b"TYPE Q F F F"))
    with pytest.raises(DataError, match="000000.pcd: is not a readable PCD"):
        read_scan_file(path)


def _cube_ply(path, **edits):
    """The fuzz tests' valid scene mesh (tests/test_fuzz_outputs.py), with header lines edited."""
    import numpy as np

    from panomap.mesh.ply import write_semantic_ply

    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float32)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5]])
    write_semantic_ply(path, v, f, np.full((8, 3), 128, np.uint8), np.arange(8) % 3)
    raw = path.read_bytes()
    for old, new in edits.items():
        raw = raw.replace(old.encode(), new.encode())
    path.write_bytes(raw)
    return path


@pytest.mark.parametrize("edit, why", [
    ({"property list uchar int vertex_indices": "property uchar red"}, "vertex_indices"),
    ({"element face 4": "element face 4000000000"}, "header declares"),
    ({"property float x": "property double x"}, "cannot be read|header declares|not finite"),
])
def test_a_mesh_ply_whose_faces_are_not_triangles_of_its_vertices(tmp_path, edit, why):
    """Found by test_scene_mesh_as_eval_and_the_viewer_read_it: a face element without a
    vertex_indices list raised numpy's ValueError in read_mesh; a header claiming 4e9 faces had
    plyfile size its buffers from it (now checked against the file size, as for scans)."""
    from panomap.mesh.ply import read_semantic_ply

    path = _cube_ply(tmp_path / "scene.ply", **edit)
    with pytest.raises(DataError, match=f"scene.ply: .*({why})"):
        read_semantic_ply(path)


def test_a_mesh_ply_with_a_face_index_past_its_vertices(tmp_path):
    """Eval and the viewer index the vertices by the faces: an index past the end is refused
    when the mesh is read, not an IndexError later."""
    import numpy as np

    from panomap.mesh.ply import read_semantic_ply

    path = _cube_ply(tmp_path / "scene.ply")
    raw = bytearray(path.read_bytes())
    last = len(raw) - 12  # the last face's three int32 indices
    raw[last:last + 4] = np.int32(99).tobytes()
    path.write_bytes(bytes(raw))
    with pytest.raises(DataError, match="scene.ply: .*outside its 8 vertices"):
        read_semantic_ply(path)


@pytest.mark.parametrize("edit, why", [
    ({"end_header": "element vertex -1\nend_header"}, "declares -1 'vertex' elements"),
    ({"element face 4": "element face -4"}, "declares -4 'face' elements"),
    ({"element face 4": "element face 4_000_000_000"}, "header declares 4000000000 points"),
    ({"element face 4": "element face +4000000000"}, "header declares 4000000000 points"),
])
def test_a_mesh_ply_with_a_negative_or_odd_element_count(tmp_path, edit, why):
    """Found by test_panoptic_mesh_as_the_viewer_reads_it beside two CPU burners (issue 9's
    series, 2026-12-17): a panoptic.ply ending in `element vertex -1` (no properties) made
    numpy divide by its zero record size, and SIGFPE killed the whole test process ("Fatal
    Python error: Floating point exception"). plyfile reads counts with int(), so "+4e9" and
    "4_000_000_000" are counts too and must meet the size check. Each read runs in a child
    process, so that a regression fails this test and not the suite."""
    path = _cube_ply(tmp_path / "panoptic.ply", **edit)
    code = ("import sys\nfrom panomap.errors import DataError\nfrom panomap.mesh.ply import "
            "read_semantic_ply\ntry:\n    read_semantic_ply(sys.argv[1])\nexcept DataError as e:"
            "\n    print(e)\n    sys.exit(2)\n")
    done = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    assert re.search(f"panoptic.ply: .*{re.escape(why)}", done.stdout), done.stdout


def test_run_json_whose_data_is_null(tmp_path):
    """Found by test_run_json_structure: {"data": null} reached open_dataset(None) (TypeError)."""
    from panomap.run import Run

    (tmp_path / "run.json").write_text('{"data": null, "sequence": null}')
    with pytest.raises(DataError, match="run.json: does not say which data"):
        Run.open(tmp_path).dataset()


@pytest.mark.parametrize("change", [
    {"grid": {"size_m": 40.0}}, {"grid": {"size_m": 0, "overlap_m": 0, "origin_m": [0, 0]}},
    {"data": {"root": 5}}, {"storage": "../.."},
    {"tiles": {"x0_y0": {"core_min_m": [0, 0], "core_max_m": [1, 1], "z_range_m": [0, 1],
                         "dir": "../../elsewhere"}}},
    {"tiles": {"../x": {"core_min_m": [0, 0], "core_max_m": [1, 1], "z_range_m": [0, 1],
                        "dir": "tiles/../x"}}},
])
def test_a_tile_index_that_would_fail_later_or_write_elsewhere(tmp_path, change):
    """Found by test_tile_index: a grid without overlap_m raised KeyError when the tiled map
    loaded; an index naming tile folders out of its storage would have had a resumed job write
    there."""
    import json

    from panomap.tiles.index import read_index

    doc = {"grid": {"size_m": 40.0, "overlap_m": 4.0, "origin_m": [0.0, 0.0]},
           "data": {"root": "/d", "sequence": "00", "dataloader": None}, "storage": "tiles",
           "tiles": {}}
    (tmp_path / "tiles.json").write_text(json.dumps(doc | change))
    with pytest.raises(DataError, match="tiles.json: is not a panomap tile index"):
        read_index(tmp_path)
    (tmp_path / "tiles.json").write_text(json.dumps(doc))
    assert read_index(tmp_path).tile_grid().size_m == 40.0  # the unchanged index reads


@pytest.mark.parametrize("extra", [
    "POINTSX 20000000\n",  # Open3D matches header keywords by prefix: this sets POINTS
    "# " + "a" * 1021 + "POINTS 20000000\n",  # fgets' 1024-byte buffer: a second "line"
    "WIDTH 20000000\nHEIGHT 1\n",  # HEIGHT last: Open3D takes WIDTH x HEIGHT
])
def test_a_pcd_header_line_that_open3d_reads_and_the_check_did_not(tmp_path, extra):
    """Found while looking for the root cause of the 24 GB read: Open3D's PCD reader returns
    POINTS rows whatever the file holds (DATA ascii), and the size check parsed the header more
    strictly than Open3D does, so a 250-byte file read as 2e7 points (9e8 would commit 21.6 GB
    in the copies). The check now reads the header as Open3D's parser does."""
    from panomap.io.folder import read_scan_file

    path = tmp_path / "000000.pcd"
    path.write_text("VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
                    "COUNT 1 1 1 1\nWIDTH 5\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 5\n"
                    f"{extra}DATA ascii\n" + "1 2 3 4\n" * 5)
    with pytest.raises(DataError, match="000000.pcd: its (PCD )?header declares"):
        read_scan_file(path)
    path.write_text(path.read_text().replace(extra, ""))
    assert read_scan_file(path)[0].shape == (5, 3)  # the same file without the line reads

"""The viewer without a browser: the scene description of a run, the server's routes, the
offline export, the loss history, and the one-sentence errors of `panomap view`."""

from __future__ import annotations

import http.client
import json
import socket
from pathlib import Path

import numpy as np
import pytest

from panomap.cli import main
from panomap.run.view import run_scene
from panomap.scene.preprocess import keyframe_indices
from panomap.viz.viewer.export import export_html
from panomap.viz.viewer.scene import ERROR_BAR_MAX_M, ViewScene, add_error
from panomap.viz.viewer.server import ViewerServer

ROAD, BUILDING = 9, 13


@pytest.fixture(scope="module")
def scene(viewer_run):
    return run_scene(viewer_run)


def test_run_scene_holds_every_layer(scene, viewer_run, tiny_city):
    m, a = scene.manifest(), scene.arrays
    sem = m["semantic"]
    assert sum(g["count"] for g in sem["groups"]) == 3 * sem["faces"] == a["semantic_index"].size
    assert {ROAD, BUILDING} <= set(sem["face_counts"])
    assert a["semantic_pos"].size == 3 * sem["vertices"] == 3 * a["semantic_cls"].size
    assert a["semantic_index"].max() < sem["vertices"]
    # faces sorted by class: each group's faces really are of its class
    fcls = a["semantic_cls"][a["semantic_index"].reshape(-1, 3)]
    for g in sem["groups"]:
        part = fcls[g["start"] // 3:(g["start"] + g["count"]) // 3]
        assert (np.sum(part == g["class"], axis=1) >= 2).mean() > 0.5
    assert len(m["cars"]) >= 1 and m["panoptic"]["faces"] > 0
    for car in m["cars"]:
        assert car["points"] > 0 and car["vcount"] > 0 and car["ocount"] > 0
        assert car["fit_loss"] is None or np.isfinite(car["fit_loss"])
    assert a["cars_obs"].size == 3 * sum(c["ocount"] for c in m["cars"])
    n_scans = len(list((tiny_city / "sequences" / "00" / "velodyne").glob("*.bin")))
    assert m["trajectory"]["keyframes"] == len(keyframe_indices(n_scans, 3))
    assert m["replay"]["points"] == a["replay_cls"].size > 0
    assert len(m["loss"]["iteration"]) == len(m["loss"]["total"]) > 10
    json.dumps(m, allow_nan=False)  # what the page parses


def test_error_layer_is_the_distance_to_the_ground_truth(viewer_run, tiny_city):
    s = run_scene(viewer_run, gt=tiny_city / "ground_truth", replay=False)
    err = s.arrays["semantic_err"]
    assert err.size == s.meta["semantic"]["vertices"] and (err >= 0).all()
    assert s.meta["error"]["max_m"] == ERROR_BAR_MAX_M and len(s.meta["error"]["lut"]) == 256
    assert 0 < s.meta["error"]["median_m"] < ERROR_BAR_MAX_M  # a mapped surface, not noise
    assert "replay" not in s.meta
    # The city has its exact mesh: the error is to that surface, not to the nearest hit point,
    # which is at least as far from every vertex.
    assert s.meta["error"]["reference"] == "ground-truth mesh"
    from panomap.eval.ground_truth import load_gt_points

    gt_xyz = load_gt_points(tiny_city / "ground_truth")[0]
    to_points = add_error(ViewScene(), s.arrays["semantic_pos"].reshape(-1, 3), gt_xyz)
    assert to_points["reference"] == "nearest ground-truth hit point"
    assert to_points["median_m"] > s.meta["error"]["median_m"]
    conf = s.arrays["semantic_conf"]
    assert conf.size == err.size and conf.min() >= 0 and conf.max() <= 1
    assert 0 < s.meta["confidence"]["median"] <= 1 and len(s.meta["confidence"]["lut"]) == 256


def _get(url_host: str, port: int, path: str, method: str = "GET"):
    c = http.client.HTTPConnection(url_host, port, timeout=120)
    c.request(method, path)  # sent as written: no client-side '..' clean-up
    r = c.getresponse()
    return r.status, r.getheader("Content-Type"), r.read()


def test_server_serves_only_the_page_and_the_scene(scene, viewer_run):
    server = ViewerServer(scene, port=0).start()
    try:
        host, port = server.httpd.server_address[:2]
        assert host == "127.0.0.1"
        status, ctype, body = _get(host, port, "/")
        assert status == 200 and ctype.startswith("text/html") and b"app.js" in body
        assert _get(host, port, "/static/three.bundle.js")[0] == 200
        manifest = json.loads(_get(host, port, "/scene.json")[2])
        assert manifest["semantic"]["faces"] == scene.num_faces
        body = _get(host, port, "/arrays/semantic_pos")[2]
        assert np.array_equal(np.frombuffer(body, np.float32), scene.arrays["semantic_pos"])
        assert (viewer_run / "config.yaml").is_file()
        for path in ("/config.yaml", "/../config.yaml", "/static/../config.yaml",
                     "/static/..%2f..%2fconfig.yaml", "/arrays/../config.yaml", "/mesh/scene.ply",
                     "/scene_model.pt", "//etc/passwd", "/static/", "/arrays/nope"):
            assert _get(host, port, path)[0] == 404, path
        assert _get(host, port, "/", "POST")[0] == 501
        assert json.loads(_get(host, port, "/status.json")[2])["version"] == 1
    finally:
        server.stop()


def test_export_is_one_file_with_the_scene_inside(scene, tmp_path):
    out = export_html(scene, tmp_path / "page.html")
    html = out.read_text()
    assert 'src="static/' not in html and 'href="static/' not in html
    assert "<script src=" not in html and 'id="panomap-scene"' in html
    start = html.index('id="panomap-scene">') + len('id="panomap-scene">')
    doc = json.loads(html[start:html.index("</script>", start)])
    assert doc["live"] is False and set(doc["arrays"]) == set(scene.arrays)


def test_map_writes_a_loss_plot(viewer_run):
    png = (viewer_run / "loss.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5_000
    hist = json.loads((viewer_run / "loss.json").read_text())
    assert hist["iteration"] == sorted(hist["iteration"]) and len(hist["surf"]) == len(
        hist["iteration"])


def _one_sentence(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) <= 2, err
    return err


def test_view_refuses_bad_input_in_one_sentence(viewer_run, tmp_path, capsys):
    no_mesh = tmp_path / "no_mesh"
    no_mesh.mkdir()
    assert "mesh/scene.ply" in _one_sentence(capsys, ["view", str(no_mesh)])
    assert "does not exist" in _one_sentence(capsys, ["view", str(tmp_path / "nope")])
    assert "70000" in _one_sentence(capsys, ["view", str(viewer_run), "--port", "70000"])
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        err = _one_sentence(capsys, ["view", str(viewer_run), "--port", str(port)])
    assert f"port {port}" in err and "in use" in err
    bad_gt = tmp_path / "gt"
    bad_gt.mkdir()
    assert "points.ply" in _one_sentence(
        capsys, ["view", str(viewer_run), "--export", str(tmp_path / "x.html"), "--gt",
                 str(bad_gt)])
    assert not Path(tmp_path / "x.html").exists()


def test_a_geometry_only_map_keeps_its_own_colours(tmp_path):
    from panomap.mesh.ply import write_semantic_ply

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    rgb = np.array([[10, 20, 30], [40, 50, 60], [70, 80, 90], [100, 110, 120]], np.uint8)
    write_semantic_ply(tmp_path / "mesh" / "scene.ply", v, f, rgb, np.zeros(4, np.uint8))
    s = run_scene(tmp_path, replay=False)
    assert np.array_equal(s.arrays["semantic_rgb"].reshape(-1, 3), rgb)


def test_a_browser_that_hangs_up_mid_response_prints_nothing(capfd):
    """A page closed mid-download is no error of the viewer: no traceback reaches the terminal
    (or a pipe nobody reads, which then blocks the process's exit)."""
    import socket
    import struct
    import time

    from panomap.viz.viewer.scene import ViewScene, base_meta

    scene = ViewScene(base_meta("hang-up test"))
    scene.add("big", np.zeros(64 * 2**20, np.uint8), "u1")  # far more than socket buffers
    server = ViewerServer(scene, port=0).start()
    try:
        host, port = server.httpd.server_address[:2]
        for _ in range(3):
            s = socket.create_connection((host, port))
            s.sendall(b"GET /arrays/big HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            s.recv(4096)  # the response has started
            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            s.close()  # RST: the server's next write fails
        time.sleep(1.0)
        assert _get(host, port, "/status.json")[0] == 200  # and it goes on serving
    finally:
        server.stop()
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Error" not in err, err

"""The viewer against other sites and floods: a foreign ``Host`` header (DNS rebinding) gets 403,
idle and half-sent connections are closed, and the number of connections served is bounded."""

from __future__ import annotations

import http.client
import socket
import threading
import time

import pytest

from panomap.viz.viewer import server as viewer_server
from panomap.viz.viewer.scene import ViewScene, base_meta
from panomap.viz.viewer.server import ViewerServer


@pytest.fixture()
def served():
    scene = ViewScene(base_meta("host test"))
    server = ViewerServer(scene, port=0).start()
    try:
        yield server
    finally:
        server.stop()


def _status(port: int, host_header: str | None, path: str = "/status.json") -> int:
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    c.putrequest("GET", path, skip_host=True)
    if host_header is not None:
        c.putheader("Host", host_header)
    c.endheaders()
    r = c.getresponse()
    r.read()
    c.close()
    return r.status


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "LOCALHOST", "[::1]"])
@pytest.mark.parametrize("with_port", [False, True])
def test_the_servers_own_names_are_answered(served, host, with_port):
    port = served.httpd.server_address[1]
    assert _status(port, f"{host}:{port}" if with_port else host) == 200
    assert _status(port, host, "/") == 200


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8080", "localhost.evil.example",
                                  "127.0.0.1.evil.example", "10.1.2.3", "", None,
                                  "localhost:evil"])
def test_a_foreign_host_header_gets_403_on_every_route(served, host):
    port = served.httpd.server_address[1]
    for path in ("/", "/scene.json", "/status.json", "/static/app.js", "/arrays/x"):
        assert _status(port, host, path) == 403, path


def test_the_host_that_host_names_is_answered_and_a_wildcard_bind_takes_addresses():
    scene = ViewScene(base_meta("host test"))
    server = ViewerServer(scene, host="localhost", port=0).start()
    try:
        port = server.httpd.server_address[1]
        assert _status(port, f"localhost:{port}") == 200
        assert _status(port, "evil.example") == 403
    finally:
        server.stop()
    server = ViewerServer(scene, host="0.0.0.0", port=0).start()
    try:
        port = server.httpd.server_address[1]
        assert _status(port, f"10.1.2.3:{port}") == 200  # another machine, by address
        assert _status(port, socket.gethostname()) == 200
        assert _status(port, "evil.example") == 403  # a rebinding page, by its name
    finally:
        server.stop()


def test_idle_and_half_sent_connections_are_closed(served, monkeypatch):
    monkeypatch.setattr(viewer_server._Handler, "timeout", 1.0)
    port = served.httpd.server_address[1]
    idle = socket.create_connection(("127.0.0.1", port))
    half = socket.create_connection(("127.0.0.1", port))
    half.sendall(b"GET /status.json HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # no blank line
    t0 = time.perf_counter()
    for s in (idle, half):
        s.settimeout(20)
        assert s.recv(1024) == b""  # closed by the server, not by our own timeout
        s.close()
    assert time.perf_counter() - t0 < 10


def test_a_flood_of_connections_holds_a_bounded_number_of_threads(served, monkeypatch):
    import select

    monkeypatch.setattr(viewer_server._Handler, "timeout", 30.0)  # the held ones stay held
    port = served.httpd.server_address[1]
    before = threading.active_count()
    flood = [socket.create_connection(("127.0.0.1", port)) for _ in range(200)]
    try:
        # Every connection beyond the bound is answered 503 and closed, not queued; the
        # kernel's accept order is not the connect order, so count them, whichever they are.
        busy, waiting, deadline = 0, set(flood), time.monotonic() + 30
        while busy < 200 - viewer_server.MAX_CONNECTIONS and time.monotonic() < deadline:
            readable, _, _ = select.select(list(waiting), [], [], 1.0)
            for s in readable:
                busy += s.recv(64).startswith(b"HTTP/1.0 503")
                waiting.discard(s)
        assert busy == 200 - viewer_server.MAX_CONNECTIONS
        assert threading.active_count() - before <= viewer_server.MAX_CONNECTIONS
    finally:
        for s in flood:
            s.close()
    time.sleep(1.0)  # the held ones see their clients go, and the server serves again
    assert _status(port, "127.0.0.1") == 200

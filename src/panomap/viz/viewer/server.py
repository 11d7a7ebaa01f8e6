"""The viewer's HTTP server: the page, its two scripts, and the current scene, all from memory.

There is no path from a URL to the file system: the page and its scripts are read from the
package once, the scene is a :class:`ViewScene` in memory, and every other URL is a 404. So
nothing outside the run folder (nor any file inside it) can be fetched. It binds 127.0.0.1 unless
told otherwise; ``port=0`` takes any free port. The scene can be swapped while serving (the live
view while mapping does that); the page polls ``status.json`` and reloads when the version moves.

A page on another site can still reach a server on 127.0.0.1 through DNS rebinding (its own name
re-resolved to 127.0.0.1), but the browser then sends that name in the ``Host`` header, so only
the names of this server are answered (see :mod:`panomap.viz.viewer.hosts`); the rest get 403.
Each connection times out when it idles or sends its request too slowly, and at most
``MAX_CONNECTIONS`` are served at once (more are answered 503), so a flood of half-open
connections cannot hold a thread each without end.
"""

from __future__ import annotations

import errno
import json
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import urlsplit

from panomap.errors import ConfigError
from panomap.viz.viewer.hosts import allowed_hosts, host_is_allowed
from panomap.viz.viewer.scene import ViewScene

STATIC_FILES = {"index.html": "text/html; charset=utf-8", "app.js": "text/javascript",
                "three.bundle.js": "text/javascript", "style.css": "text/css"}
# Seconds a connection may idle, or take per read of its request, before it is closed.
REQUEST_TIMEOUT_S = 10.0
# Connections served at once; a browser opens about six per page, the live view one more.
MAX_CONNECTIONS = 32
_CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'")


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """While serving, SIGTERM (``kill``, a service manager's or a container's stop) ends the
    command as Ctrl-C does: the server closes its socket and the command exits 0. By default
    SIGTERM ends the process at once, mid-response and without the commands' own cleanup."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def static_bytes(name: str) -> bytes:
    return resources.files("panomap.viz.viewer").joinpath("static", name).read_bytes()


class ViewerServer:
    """Serves one scene (replaceable) on ``host:port`` from a background thread."""

    def __init__(self, scene: ViewScene, host: str = "127.0.0.1", port: int = 8080):
        if not 0 <= int(port) <= 65535:
            raise ConfigError(f"--port {port} is not a TCP port (0-65535, 0 = any free port).")
        self._lock = threading.Lock()
        self._scene, self._status = scene, {"version": scene.meta.get("version", 1)}
        self._static = {name: static_bytes(name) for name in STATIC_FILES}
        self.allowed_hosts = allowed_hosts(host)
        handler = type("Handler", (_Handler,), {"viewer": self})
        try:
            self.httpd = _Server((host, int(port)), handler)
        except OSError as err:
            if err.errno == errno.EADDRINUSE:
                raise ConfigError(f"port {port} on {host} is already in use; pass another "
                                  f"--port (or --port 0 for any free one).") from None
            raise ConfigError(f"cannot serve on {host}:{port} ({err.strerror}).") from None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host}:{port}/"

    @property
    def scene(self) -> ViewScene:
        return self._scene

    def set_scene(self, scene: ViewScene, **status) -> None:
        """Show another scene; the page notices the new version within its poll interval."""
        with self._lock:
            self._scene = scene
            self._status = {"version": scene.meta.get("version", 1), **status}

    def status(self) -> dict:
        with self._lock:
            return dict(self._status)

    def start(self) -> ViewerServer:
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="panomap-viewer",
                                        daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        self.httpd.serve_forever()

    def stop(self) -> None:
        """Stop the thread that :meth:`start` began, and close the socket."""
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join()
            self._thread = None
        self.close()

    def close(self) -> None:
        self.httpd.server_close()


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    # The listen backlog (socketserver's default is 5): a burst beyond it is not refused but
    # stalls in the kernel's handshake retries for seconds, instead of a quick 503 from here.
    request_queue_size = 128

    def __init__(self, *args, **kwargs) -> None:
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        super().__init__(*args, **kwargs)

    def process_request(self, request, client_address) -> None:
        """One thread per connection, as ThreadingHTTPServer does, but at most
        ``MAX_CONNECTIONS`` of them: another connection is told 503 and closed at once."""
        if not self._slots.acquire(blocking=False):
            with suppress(OSError):
                request.sendall(b"HTTP/1.0 503 Service Unavailable\r\nContent-Length: 0\r\n"
                                b"Retry-After: 1\r\n\r\n")
            self.shutdown_request(request)
            return

        def serve() -> None:
            try:
                self.process_request_thread(request, client_address)
            finally:
                self._slots.release()

        threading.Thread(target=serve, name="panomap-viewer-request", daemon=True).start()

    def handle_error(self, request, client_address) -> None:
        # A page closed, reloaded or timed out mid-response is the browser's business. The base
        # class prints a traceback for it, and on a busy machine these fill a terminal or, worse,
        # a pipe nobody reads, where the writing thread then blocks the process's exit.
        if isinstance(sys.exc_info()[1], ConnectionError):
            return
        super().handle_error(request, client_address)


class _Handler(BaseHTTPRequestHandler):
    viewer: ViewerServer
    server_version = "panomap-viewer"
    sys_version = ""
    # The socket's timeout: the base class closes a connection whose request stops arriving.
    timeout = REQUEST_TIMEOUT_S

    def parse_request(self) -> bool:
        """The base class's parsing, then the Host check (before any route is looked at)."""
        if not super().parse_request():
            return False
        if not host_is_allowed(self.headers.get("Host"), self.viewer.allowed_hosts):
            self.send_error(403, "unknown Host header")
            return False
        return True

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        pass  # no access log on the terminal the training bar uses

    def do_HEAD(self):
        self.do_GET(head=True)

    def do_GET(self, head: bool = False):
        path = urlsplit(self.path).path
        name = "index.html" if path in ("/", "/index.html") else path.removeprefix("/static/")
        if path.startswith("/static/") or name == "index.html":
            if name in STATIC_FILES:
                return self._send(self.viewer._static[name], STATIC_FILES[name], head)
        elif path == "/scene.json":
            body = json.dumps(self.viewer.scene.manifest(), allow_nan=False,
                              default=float).encode()
            return self._send(body, "application/json", head)
        elif path == "/status.json":
            return self._send(json.dumps(self.viewer.status()).encode(), "application/json", head)
        elif path.startswith("/arrays/"):
            arr = self.viewer.scene.arrays.get(path.removeprefix("/arrays/"))
            if arr is not None:
                return self._send(arr.tobytes(), "application/octet-stream", head)
        self.send_error(404, "not part of the viewer")

    def _send(self, body: bytes, ctype: str, head: bool) -> None:
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Content-Security-Policy", _CSP)
        self.end_headers()
        if not head:
            self.wfile.write(body)

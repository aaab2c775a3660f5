"""The work of ``rx200-gui`` (its command line: ``rx200_learn.scripts.rx200_gui``): the Armlab paper's GUI as a web
page, for the simulated and the real arm.

Open the printed address in a browser. The HTTP server (stdlib ThreadingHTTPServer, one thread per connection) only
reads the controller's published state and queues work; the arm loop runs in its own thread. JSON API under /api
(see ``Handler.routes``); errors come back as {"error": message} with a 4xx status, malformed requests included.

Load and bad clients: a listen backlog of ``BACKLOG`` connections; ``GET /api/state`` serves one encoded snapshot to
every request for ``STATE_MAX_AGE_S`` (a POST's answer renews it); a connection that sends nothing, or less body
than its Content-Length, is dropped after ``REQUEST_TIMEOUT_S``. POSTs are taken only from the panel's own page:
a loopback Host on a loopback address, and the browser's Origin / Sec-Fetch-Site headers, when sent, naming it.
"""

from __future__ import annotations

import json
import math
import re
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlparse, urlsplit

from rx200_learn.errors import RX200Error
from rx200_learn.gui.controller import Controller, GuiConfig, GuiError

STATIC = {"index.html": "text/html; charset=utf-8", "app.js": "text/javascript; charset=utf-8",
          "style.css": "text/css; charset=utf-8"}
MAX_BODY = 64 * 1024
LOOPBACK = ("127.0.0.1", "localhost", "::1")
BACKLOG = 256  # connections waiting to be accepted (the stdlib's default, 5, refuses a busy page's polls)
REQUEST_TIMEOUT_S = 10.0  # a connection silent this long (no request, or a body cut short) is dropped
REQUEST_DEADLINE_S = 20.0  # a request (line, headers, body) still arriving after this long is dropped (trickling)
MAX_CONNECTIONS = 64  # connections served at once; more wait in the listen backlog until one ends
STATE_MAX_AGE_S = 0.05  # GET /api/state answers from a snapshot at most this old (the page polls every ~0.2 s)
SAME_ORIGIN_FETCH = ("same-origin", "none")  # Sec-Fetch-Site values of the panel's own page (none: typed, bookmark)


def _static(name: str) -> bytes:
    return resources.files("rx200_learn.gui").joinpath("static", name).read_bytes()


def _number(q: dict, key: str) -> float:
    try:
        v = float(q[key][0])
    except (KeyError, IndexError, ValueError) as exc:
        raise GuiError(f"query parameter {key!r} must be a number") from exc
    if not math.isfinite(v):
        raise GuiError(f"query parameter {key!r} must be finite")
    return v


def _origin(url: str) -> tuple[str, str, int] | None:
    """(scheme, host, port) of an origin ('http://[::1]:8000' -> ('http', '::1', 8000)); None if it is not one."""
    try:
        parts = urlsplit(url.strip())
        return parts.scheme.lower(), parts.hostname or "", parts.port or 80
    except ValueError:  # a port that is not a number in 0..65535
        return None


class StateSnapshot:
    """GET /api/state's body, encoded once for every request within ``max_age_s`` (s); ``renew()`` after a POST
    so that a GET answered after a POST's answer shows what the POST did."""

    def __init__(self, max_age_s: float = STATE_MAX_AGE_S):
        self.max_age_s = max_age_s
        self._lock = threading.Lock()  # one request encodes; the others wait for its bytes instead of their own
        self._body, self._t = b"", -math.inf

    def body(self, controller: Controller) -> bytes:
        controller.keep_frames_coming()  # a page is looking, even when it gets a snapshot
        with self._lock:
            if time.monotonic() - self._t >= self.max_age_s:
                self._body = json.dumps(controller.state()).encode()
                self._t = time.monotonic()
            return self._body

    def renew(self) -> None:
        with self._lock:
            self._t = -math.inf


class Handler(BaseHTTPRequestHandler):
    """Routes: GET /, /static/*, /api/state, /api/frame/<view>.jpg, /api/world?view=&u=&v=,
    /api/plot/<joints|path>.png; POST /api/<calibrate|click|teach|repeat|clear|joints|gripper|sleep|stop|scene|
    task|backend|torque|record> with a JSON body."""

    controller: Controller  # set on the subclass made by make_server
    server_version = "rx200-gui/0.1"
    protocol_version = "HTTP/1.1"
    timeout = REQUEST_TIMEOUT_S  # s, on every read and write of the connection (StreamRequestHandler)

    def log_message(self, format, *args):  # noqa: A002  (quiet: the page polls several times a second)
        pass

    def handle_one_request(self) -> None:
        """One request, its arrival watched by the server's deadline (``PanelServer.watch``)."""
        self.server.watch(self, True)
        try:
            super().handle_one_request()
        finally:
            self.server.watch(self, False)

    # --------------------------------------------------------------------------------------- responses
    def _send(self, status: int, body: bytes, ctype: str, cache: bool = False, headers: tuple = ()) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "max-age=60" if cache else "no-store")
        for key, value in headers:
            self.send_header(key, value)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, obj, status: int = 200) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _error(self, status: int, message: str) -> None:
        self._json({"error": message}, status)

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """What the stdlib's request parser refuses (request line, headers, method), answered as our own errors:
        JSON, a status line even when the request line looked like HTTP/0.9, and a 4xx (an unknown method is 405,
        an HTTP/2+ request line 400), then the connection is closed."""
        code = {HTTPStatus.NOT_IMPLEMENTED: HTTPStatus.METHOD_NOT_ALLOWED,
                HTTPStatus.HTTP_VERSION_NOT_SUPPORTED: HTTPStatus.BAD_REQUEST}.get(code, code)
        self.request_version = "HTTP/1.0" if self.request_version == "HTTP/0.9" else self.request_version
        self.close_connection = True
        text = message or HTTPStatus(code).phrase
        body = json.dumps({"error": f"{text}: {explain}" if explain else text}).encode()
        allow = (("Allow", "GET, HEAD, POST"),) if code == HTTPStatus.METHOD_NOT_ALLOWED else ()
        self._send(code, body, "application/json", headers=allow)

    def parse_request(self) -> bool:
        if len(self.raw_requestline.split()) == 2:  # HTTP/0.9 ('GET /' alone): refused before headers are awaited
            self.command, self.requestline, self.request_version = None, "", "HTTP/1.0"
            self.send_error(HTTPStatus.BAD_REQUEST, "HTTP/0.9 requests are not served; send HTTP/1.0 or 1.1")
            return False
        parsed = super().parse_request()
        if parsed and self.command != "POST":
            self.server.watch(self, False)  # request line and headers arrived; no body is read
        return parsed

    def _guarded(self, fn) -> None:
        try:
            fn()
        except GuiError as exc:
            self._error(exc.status, str(exc))
        except (RX200Error, ValueError) as exc:
            self._error(HTTPStatus.BAD_REQUEST, str(exc))
        except TimeoutError:  # the body stopped short of its Content-Length for REQUEST_TIMEOUT_S
            self.close_connection = True
            self._error(HTTPStatus.REQUEST_TIMEOUT, f"the request body did not arrive within {self.timeout:g} s")
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True
        except Exception as exc:  # noqa: BLE001  (a bug must answer 500 with the reason, not drop the connection)
            import traceback

            traceback.print_exc()
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------------------------------- GET
    def do_GET(self) -> None:  # noqa: N802
        if self.headers.get("Content-Length", "0") != "0" or "Transfer-Encoding" in self.headers:
            self.close_connection = True  # a body we do not read must not be parsed as the next request
        self._guarded(self._get)

    do_HEAD = do_GET

    def _get(self) -> None:
        url = urlparse(self.path)
        path, q = url.path, parse_qs(url.query)
        c = self.controller
        if path in ("/", "/index.html"):
            return self._send(200, _static("index.html"), STATIC["index.html"])
        if path.startswith("/static/"):
            name = path[len("/static/"):]
            if name not in STATIC:
                return self._error(404, f"no static file {name!r}")
            return self._send(200, _static(name), STATIC[name])
        if path == "/api/state":
            return self._send(200, self.server.snapshot.body(c), "application/json")
        if path.startswith("/api/frame/") and path.endswith(".jpg"):
            view = path[len("/api/frame/"):-4]
            got = c.frame(view)
            if got is None:
                msg = "calibrate first: the rectified view needs the homography" if view == "rectified" else \
                    "no camera frame yet"
                return self._error(404, msg)
            self._send(200, got[1], "image/jpeg")
            return None
        if path == "/api/world":
            return self._json(c.world_at(q.get("view", ["colour"])[0], _number(q, "u"), _number(q, "v")))
        if path.startswith("/api/plot/") and path.endswith(".png"):
            return self._send(200, c.plot(path[len("/api/plot/"):-4]), "image/png")
        return self._error(404, f"no such page {path!r}")

    # ------------------------------------------------------------------------------------------ POST
    def do_POST(self) -> None:  # noqa: N802
        self._guarded(self._post)

    def _check_host(self) -> None:
        """On a loopback address, only requests addressed to a loopback name (no DNS-rebinding site can post)."""
        bound = self.server.server_address[0]
        if bound not in LOOPBACK:
            return
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]").lower()
        if host not in LOOPBACK:
            raise GuiError(f"the panel on {bound} answers requests to localhost only, not to {host!r}", 403)

    def _check_origin(self) -> None:
        """A browser names the page a request comes from: Origin (scheme://host:port) and Sec-Fetch-Site. When
        sent, they must name this panel's page as the browser addressed it (http:// + Host, so an SSH tunnel's
        port works), so no other page or site (another port on localhost included) can move the arm, whatever
        the request looks like."""
        bound, port = self.server.server_address[:2]
        host = self.headers.get("Host") or (f"[{bound}]:{port}" if ":" in bound else f"{bound}:{port}")
        own, origin = _origin(f"http://{host}"), self.headers.get("Origin")
        if origin is not None and (own is None or _origin(origin) != own):
            raise GuiError(f"POSTs are taken from the panel's own page only (http://{host}), not from Origin "
                           f"{origin!r}", 403)
        site = self.headers.get("Sec-Fetch-Site")
        if site is not None and site.strip().lower() not in SAME_ORIGIN_FETCH:
            raise GuiError(f"POSTs are taken from the panel's own page only, not from a {site!r} one "
                           "(Sec-Fetch-Site)", 403)

    def _length(self) -> int:
        """The body's Content-Length (bytes): one plain decimal number, at most MAX_BODY; no chunked bodies."""
        if "Transfer-Encoding" in self.headers:
            raise GuiError("POST bodies need a Content-Length (Transfer-Encoding is not supported)", 411)
        values = self.headers.get_all("Content-Length") or ["0"]
        if len(values) > 1 or not re.fullmatch(r"[0-9]{1,12}", values[0].strip()):
            raise GuiError(f"Content-Length must be one whole number of bytes, got {', '.join(values)!r}")
        n = int(values[0])
        if n > MAX_BODY:
            raise GuiError(f"request body too large ({n} bytes)", 413)
        return n

    def _raw_body(self) -> bytes:
        """The whole body, read before anything is judged, so an error answer leaves nothing of it unread in the
        connection (one whose length cannot be read is closed after the answer)."""
        keep = self.close_connection
        self.close_connection = True
        n = self._length()
        raw = self.rfile.read(n) if n else b""
        self.server.watch(self, False)  # all of it arrived: what the request does is not under the deadline
        if len(raw) < n:
            raise GuiError(f"the request body ended after {len(raw)} of its {n} bytes")
        self.close_connection = keep
        return raw

    def _body(self, raw: bytes) -> dict:
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            # a cross-site form post cannot send this type without a CORS preflight (which is never answered): no
            # other web page the browser has open can move the arm
            raise GuiError(f"POST bodies must be Content-Type: application/json, got {ctype or 'none'!r}", 415)
        if not raw.strip():
            return {}
        try:
            body = json.loads(raw)
        except (ValueError, RecursionError) as exc:  # not JSON, not UTF-8, too deeply nested, a 5000-digit number
            raise GuiError(f"the request body is not JSON: {exc}") from exc
        if not isinstance(body, dict):
            raise GuiError("the request body must be a JSON object")
        return body

    def _post(self) -> None:
        path = urlparse(self.path).path
        raw = self._raw_body()
        self._check_host()
        self._check_origin()
        body = self._body(raw)
        c = self.controller

        def need(key):
            if key not in body:
                raise GuiError(f"{path}: missing {key!r} in the JSON body")
            return body[key]

        def flag(key) -> bool:
            v = need(key)
            if not isinstance(v, bool):
                raise GuiError(f"{path}: {key!r} must be true or false, got {v!r}")
            return v

        routes = {
            "/api/calibrate": lambda: c.calibrate(),
            "/api/click": lambda: c.click(body.get("view", "colour"), float(need("u")), float(need("v"))),
            "/api/teach": c.teach,
            "/api/repeat": c.repeat,
            "/api/clear": c.clear_teach,
            "/api/joints": lambda: c.move_joints(need("deg")),
            "/api/gripper": lambda: c.set_gripper(flag("open")),
            "/api/sleep": c.sleep_pose,
            "/api/stop": c.stop,
            "/api/scene": lambda: c.reset_scene(need("task"), body.get("level", 1), body.get("seed", 0)),
            "/api/task": lambda: c.run_task(need("task"), body.get("level", 1), body.get("seed", 0),
                                            body.get("mover", "expert")),
            "/api/backend": lambda: c.select_backend(need("name")),
            "/api/torque": lambda: c.set_torque(flag("on")),
            "/api/record": lambda: c.record(need("task"), body.get("level", 1), body.get("seed", 0),
                                            body.get("episodes", 1)),
        }
        fn = routes.get(path)
        if fn is None:
            return self._error(404, f"no such action {path!r}")
        try:
            result = fn()
        except (TypeError, ValueError, OverflowError) as exc:  # OverflowError: float(10**400), int(Infinity)
            if isinstance(exc, RX200Error):
                raise
            raise GuiError(f"{path}: bad value in the request: {exc}") from exc
        finally:
            self.server.snapshot.renew()  # before the answer, so a GET sent after it sees what this POST did
        return self._json(result if result is not None else {"ok": True})


class PanelServer(ThreadingHTTPServer):
    """The panel's HTTP server: a thread per connection, at most ``max_connections`` at once (more wait in the deep
    listen backlog), the state snapshot, and a deadline (``deadline_s``) on each request's arrival: a client that
    trickles its request in a byte at a time, each byte within the socket timeout, is dropped all the same."""

    request_queue_size = BACKLOG
    daemon_threads = True

    def __init__(self, address: tuple[str, int], handler: type[Handler], deadline_s: float = REQUEST_DEADLINE_S,
                 max_connections: int = MAX_CONNECTIONS):
        self.snapshot = StateSnapshot()
        self.deadline_s = deadline_s
        self._slots = threading.BoundedSemaphore(max_connections)
        self._arriving: dict[Handler, float] = {}  # handler -> when its request began to arrive (monotonic s)
        self._arriving_lock = threading.Lock()
        self._closed = threading.Event()  # before binding: a failed bind calls server_close
        super().__init__(address, handler)
        threading.Thread(target=self._drop_late, name="panel-deadline", daemon=True).start()

    def watch(self, handler: Handler, arriving: bool) -> None:
        """Note that ``handler``'s request begins (True) or has fully arrived or ended (False)."""
        with self._arriving_lock:
            if arriving:
                self._arriving[handler] = time.monotonic()
            else:
                self._arriving.pop(handler, None)

    def _drop_late(self) -> None:
        import socket

        while not self._closed.wait(min(1.0, self.deadline_s / 4)):
            now = time.monotonic()
            with self._arriving_lock:
                late = [h for h, t in self._arriving.items() if now - t > self.deadline_s]
                for h in late:
                    del self._arriving[h]
            for h in late:
                try:
                    h.connection.shutdown(socket.SHUT_RDWR)  # its blocked read returns; the handler ends
                except OSError:
                    pass

    def process_request(self, request, client_address) -> None:
        self._slots.acquire()  # at the cap, accepting waits: the backlog holds the next connections
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def server_close(self) -> None:
        self._closed.set()
        super().server_close()


def make_server(controller: Controller | None, host: str, port: int, timeout_s: float = REQUEST_TIMEOUT_S,
                deadline_s: float = REQUEST_DEADLINE_S, max_connections: int = MAX_CONNECTIONS) -> PanelServer:
    """An HTTP server bound to (host, port) serving the panel of ``controller`` (port 0: a free one; the controller
    may be set later as ``server.RequestHandlerClass.controller``); ``timeout_s``: how long (s) a connection may
    stay silent; ``deadline_s``: how long (s) a request may take to arrive; ``max_connections`` served at once."""
    handler = type("PanelHandler", (Handler,), {"controller": controller, "timeout": timeout_s})
    return PanelServer((host, port), handler, deadline_s, max_connections)


class Panel:
    """Controller + HTTP server in background threads (for tests and embedding): ``with Panel(cfg) as p: p.url``.
    The port is bound first, so a busy port fails before the arm starts."""

    def __init__(self, cfg: GuiConfig, **controller_kw):
        self.server = make_server(None, cfg.host, cfg.port)
        try:
            self.controller = Controller(cfg, **controller_kw).start()
        except BaseException:
            self.server.server_close()
            raise
        self.server.RequestHandlerClass.controller = self.controller
        host, port = self.server.server_address[:2]
        self.url = f"http://{host}:{port}"
        self._thread = threading.Thread(target=self.server.serve_forever, name="rx200-http", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        self.controller.close()

    def __enter__(self) -> Panel:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

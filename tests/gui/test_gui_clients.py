"""The control panel against careless and hostile clients: POSTs from other origins, connections that send nothing
or less body than they announce, and a table of malformed requests (every one answered with a 4xx and a JSON
error, never a 500 or a traceback). The panel here is never calibrated."""

from __future__ import annotations

import http.client
import json
import math
import socket
import threading
import time
import urllib.request

import pytest

from rx200_learn.gui.server import StateSnapshot, make_server

SOCKET_TIMEOUT_S = 30.0  # how long a test waits on a socket before it fails


# ------------------------------------------------------------------------------------------------ load
class _CountingController:
    """What StateSnapshot asks of a controller, counting the states it builds."""

    def __init__(self):
        self.built, self.watched = 0, 0

    def keep_frames_coming(self) -> None:
        self.watched += 1

    def state(self) -> dict:
        self.built += 1
        return {"n": self.built}


def test_state_snapshot_is_built_once_and_renewed_after_a_post():
    c, snap = _CountingController(), StateSnapshot(max_age_s=math.inf)
    bodies = [snap.body(c) for _ in range(5)]
    assert c.built == 1 and set(bodies) == {b'{"n": 1}'} and c.watched == 5  # every request still counts as a look
    snap.renew()
    assert snap.body(c) == b'{"n": 2}'


def test_the_listen_backlog_holds_a_busy_page(panel):
    assert panel.server.request_queue_size >= 200  # the stdlib's 5 left connections to the kernel's SYN retries


# ------------------------------------------------------------------------------------------- slow clients
@pytest.fixture
def quick_server(panel):
    """A second HTTP server on the module's controller that drops a connection after 1 s of silence."""
    server = make_server(panel.controller, "127.0.0.1", 0, timeout_s=1.0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()


def test_silent_and_short_bodied_clients_are_dropped(client, quick_server):
    host, port = quick_server.server_address[:2]
    silent = socket.create_connection((host, port), timeout=SOCKET_TIMEOUT_S)
    short = socket.create_connection((host, port), timeout=SOCKET_TIMEOUT_S)
    try:
        short.sendall(f"POST /api/sleep HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
                      "Content-Length: 100\r\n\r\n{}".encode())  # 2 of the 100 bytes announced
        with urllib.request.urlopen(f"http://{host}:{port}/api/state", timeout=SOCKET_TIMEOUT_S) as r:
            assert r.status == 200 and "arm" in json.loads(r.read())  # others are answered meanwhile
        assert silent.recv(1024) == b""  # closed without an answer
        answer = b""
        while chunk := short.recv(65536):
            answer += chunk
        assert answer.startswith(b"HTTP/1.1 408") and b"did not arrive" in answer, answer
        assert client.state()["busy"] is None  # the cut-short POST did nothing
    finally:
        silent.close()
        short.close()


# ------------------------------------------------------------------------------------------------ origins
def _request(client, path: str, body: dict, **headers) -> tuple[int, dict]:
    req = urllib.request.Request(client.url + path, json.dumps(body).encode(),
                                 {"Content-Type": "application/json", **headers})
    return client._do(req)



def test_posts_from_another_origin_are_refused_and_the_arm_stays(client, panel):
    client.wait_idle()
    port = panel.server.server_address[1]
    before = client.state()
    foreign = [{"Origin": "http://evil.example"}, {"Origin": f"http://evil.example:{port}"},
               {"Origin": "http://127.0.0.1:1"},  # another service on this machine
               {"Origin": f"http://localhost:{port}"},  # another origin to the browser than 127.0.0.1
               {"Host": "localhost:9000", "Origin": f"http://localhost:{port}"},
               {"Origin": f"https://127.0.0.1:{port}"}, {"Origin": "null"}, {"Origin": "http://127.0.0.1:port"},
               {"Sec-Fetch-Site": "cross-site"}, {"Sec-Fetch-Site": "same-site"},
               {"Origin": f"http://127.0.0.1:{port}", "Sec-Fetch-Site": "cross-site"}]
    for headers in foreign:
        status, err = _request(client, "/api/joints", {"deg": [40, -10, 10, 30, 0]}, **headers)
        assert status == 403 and "own page" in err["error"], (headers, status, err)
        s = client.state()
        assert s["busy"] is None and s["last_run"] == before["last_run"], headers  # nothing was queued
    assert client.state()["arm"]["target_deg"] == before["arm"]["target_deg"]


def test_a_refused_post_leaves_the_connection_clean(client, panel):
    """The refused POST's body is read, not left to be taken for the next request on the kept-alive connection."""
    conn = http.client.HTTPConnection(*panel.server.server_address[:2], timeout=SOCKET_TIMEOUT_S)
    try:
        conn.request("POST", "/api/joints", json.dumps({"deg": [40, -10, 10, 30, 0]}),
                     {"Content-Type": "application/json", "Origin": "http://evil.example"})
        r = conn.getresponse()
        assert r.status == 403 and "own page" in json.loads(r.read())["error"] and not r.will_close
        sock = conn.sock
        conn.request("GET", "/api/state")
        r = conn.getresponse()
        assert r.status == 200 and json.loads(r.read())["busy"] is None and conn.sock is sock
    finally:
        conn.close()


@pytest.mark.parametrize("headers", [{}, {"Origin": "http://127.0.0.1:{port}"},
                                     {"Origin": "http://127.0.0.1:{port}", "Sec-Fetch-Site": "same-origin"},
                                     {"Sec-Fetch-Site": "none"},
                                     {"Host": "localhost:9000", "Origin": "http://localhost:9000"}],
                         ids=["no-origin", "own-origin", "own-origin-same-origin", "typed", "through-a-tunnel"])
def test_posts_from_the_panels_own_page_move_the_arm(client, panel, headers):
    port = panel.server.server_address[1]
    client.wait_idle()
    goal = [20.0, -10.0, 10.0, 30.0, 0.0] if client.state()["arm"]["target_deg"][0] < 10 else [0.0] * 5
    status, plan = _request(client, "/api/joints", {"deg": goal},
                            **{k: v.format(port=port) for k, v in headers.items()})
    assert status == 200, plan
    s = client.wait_idle()
    assert s["last_run"]["name"] == "move joints" and abs(s["arm"]["q_deg"][0] - goal[0]) < 1.5


# ------------------------------------------------------------------------------------------ malformed requests
def _exchange(url: str, raw: bytes) -> tuple[int, dict[str, str], bytes]:
    """Send raw bytes on a fresh connection; the answer's status, headers (lower-case names) and body."""
    host, port = url.removeprefix("http://").rsplit(":", 1)
    with socket.create_connection((host, int(port)), timeout=SOCKET_TIMEOUT_S) as s:
        s.sendall(raw)
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(65536)
            assert chunk, f"the connection closed without an answer: {data!r}"
            data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        headers = {k.strip().lower(): v.strip() for k, v in (x.split(":", 1) for x in lines[1:])}
        while len(body) < int(headers.get("content-length", 0)):
            chunk = s.recv(65536)
            assert chunk, "the connection closed in the middle of the body"
            body += chunk
    return int(lines[0].split()[1]), headers, body


def _post(path: str, body: bytes, extra: str = "", ctype: str = "application/json") -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: {{host}}\r\nContent-Type: {ctype}\r\nContent-Length: {len(body)}\r\n"
            f"{extra}Connection: close\r\n\r\n").encode() + body


def _post_json(path: str, obj) -> bytes:
    return _post(path, obj if isinstance(obj, bytes) else json.dumps(obj).encode())


def _get(target: str, extra: str = "") -> bytes:
    return f"GET {target} HTTP/1.1\r\nHost: {{host}}\r\n{extra}Connection: close\r\n\r\n".encode()


MALFORMED = {
    # bodies that are not JSON objects
    "not JSON": (_post_json("/api/joints", b"{not json"), 400),
    "JSON array": (_post_json("/api/joints", b"[1, 2]"), 400),
    "JSON string": (_post_json("/api/gripper", b'"open"'), 400),
    "not UTF-8": (_post_json("/api/joints", b"\xff\xfe\xfd{"), 400),
    "nested 20000 deep": (_post_json("/api/joints", b"[" * 20000 + b"]" * 20000), 400),
    "5000-digit number": (_post_json("/api/joints", b'{"deg": ' + b"1" * 5000 + b"}"), 400),
    # wrong types and values
    "joints a string": (_post_json("/api/joints", {"deg": "x"}), 400),
    "joints an object": (_post_json("/api/joints", {"deg": {"a": 1}}), 400),
    "joints nested": (_post_json("/api/joints", {"deg": [[1, 2, 3, 4, 5]]}), 400),
    "joints too large for a float": (_post_json("/api/joints", {"deg": [10**400] * 5}), 400),
    "joints NaN": (_post_json("/api/joints", b'{"deg": [NaN, 0, 0, 0, 0]}'), 400),
    "click u a string": (_post_json("/api/click", {"u": "a", "v": 1}), 400),
    "click u null": (_post_json("/api/click", {"u": None, "v": 1}), 400),
    "click u too large for a float": (_post_json("/api/click", {"u": 10**400, "v": 1}), 400),
    "gripper open a string": (_post_json("/api/gripper", {"open": "yes"}), 400),
    "torque on a number": (_post_json("/api/torque", {"on": 1}), 400),
    "backend name a number": (_post_json("/api/backend", {"name": 5}), 400),
    "task a list": (_post_json("/api/task", {"task": ["click_to_grab"]}), 400),
    "task an object": (_post_json("/api/scene", {"task": {"a": 1}}), 400),
    "level a word": (_post_json("/api/scene", {"task": "click_to_grab", "level": "two"}), 400),
    "level infinite": (_post_json("/api/scene", b'{"task": "click_to_grab", "level": Infinity}'), 400),
    "seed a list": (_post_json("/api/task", {"task": "click_to_grab", "seed": [1]}), 400),
    "seed negative": (_post_json("/api/scene", {"task": "click_to_grab", "level": 1, "seed": -1}), 400),
    "episodes a word": (_post_json("/api/record", {"task": "click_to_grab", "episodes": "x"}), 400),
    # missing fields
    **{f"{path} without {key}": (_post_json(path, {}), 400) for path, key in (
        ("/api/joints", "deg"), ("/api/gripper", "open"), ("/api/torque", "on"), ("/api/backend", "name"),
        ("/api/task", "task"), ("/api/scene", "task"), ("/api/record", "task"), ("/api/click", "u"))},
    # paths
    "POST to no action": (_post_json("/api/nope", {}), 404),
    "GET no page": (_get("/api/nope"), 404),
    "static file outside": (_get("/static/../server.py"), 404),
    "NUL in the path": (_get("/%00"), 404),
    "asterisk": (_get("*"), 404),
    "absolute URL to no page": (_get("http://127.0.0.1/api/nope"), 404),
    "unknown view": (_get("/api/frame/side.jpg"), 400),
    "empty view": (_get("/api/frame/.jpg"), 400),
    "unknown plot": (_get("/api/plot/pie.png"), 400),
    "request line too long": (_get("/" + "a" * 70000), 414),
    # query strings
    "world u a word": (_get("/api/world?u=abc&v=1"), 400),
    "world u infinite": (_get("/api/world?u=1e999&v=1"), 400),
    "world u not UTF-8": (_get("/api/world?u=%ff&v=1"), 400),
    "world query of punctuation": (_get("/api/world?%%%&&=="), 400),
    "world v missing": (_get("/api/world?u=1"), 400),
    "world bad view, uncalibrated": (_get("/api/world?u=1&v=1&view=%00"), 409),
    # Content-Length and Content-Type
    "Content-Length a word": (_post("/api/sleep", b"{}").replace(b"Content-Length: 2", b"Content-Length: abc"), 400),
    "Content-Length -1": (_post("/api/sleep", b"{}").replace(b"Content-Length: 2", b"Content-Length: -1"), 400),
    "Content-Length -5": (_post("/api/sleep", b"{}").replace(b"Content-Length: 2", b"Content-Length: -5"), 400),
    "Content-Length 1e3": (_post("/api/sleep", b"{}").replace(b"Content-Length: 2", b"Content-Length: 1e3"), 400),
    "Content-Length twice": (_post("/api/sleep", b"{}", "Content-Length: 2\r\n"), 400),
    "Content-Length too large": (_post("/api/sleep", b"{}").replace(b"Content-Length: 2",
                                                                    b"Content-Length: 1000000"), 413),
    "chunked body": (b"POST /api/sleep HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
                     b"Transfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n0\r\n\r\n", 411),
    "no Content-Type": (_post("/api/sleep", b"{}", ctype=""), 415),
    "form post": (_post("/api/sleep", b"a=1", ctype="application/x-www-form-urlencoded"), 415),
    # request lines and headers that are not HTTP/1.x
    "HTTP/0.9 GET": (b"GET /\r\n", 400),
    "HTTP/0.9 POST": (b"POST /api/sleep\r\n", 400),
    "one word": (b"HELLO\r\n\r\n", 400),
    "four words": (b"GET / HTTP/1.1 extra\r\n\r\n", 400),
    "HTTP/2.0 as text": (b"GET / HTTP/2.0\r\n\r\n", 400),
    "not a version": (b"GET / FOO/1.1\r\n\r\n", 400),
    "TLS hello": (b"\x16\x03\x01\x00\xa5\x01\x00\x00\xa1\x03\x03" + bytes(range(32)) + b"\r\n\r\n", 400),
    "binary line": (bytes(range(1, 10)) + b"\xff\xfe\r\n\r\n", 400),
    "PUT": (b"PUT /api/state HTTP/1.1\r\nHost: {host}\r\nContent-Length: 0\r\n\r\n", 405),
    "DELETE": (b"DELETE /api/teach HTTP/1.1\r\nHost: {host}\r\n\r\n", 405),
    "OPTIONS preflight": (b"OPTIONS /api/joints HTTP/1.1\r\nHost: {host}\r\nOrigin: http://evil.example\r\n"
                          b"Access-Control-Request-Method: POST\r\n\r\n", 405),
    "made-up method": (b"BREW /pot HTTP/1.1\r\nHost: {host}\r\n\r\n", 405),
    "header line too long": (_get("/api/state", "X-Long: " + "a" * 70000 + "\r\n"), 431),
    "too many headers": (_get("/api/state", "".join(f"X-{i}: 1\r\n" for i in range(120))), 431),
}


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_requests_get_a_4xx_json_error(panel, capfd, name):
    raw, expected = MALFORMED[name]
    host, port = panel.server.server_address[:2]
    status, headers, body = _exchange(panel.url, raw.replace(b"{host}", f"{host}:{port}".encode()))
    assert status == expected, (status, body[:300])
    assert headers["content-type"] == "application/json" and "error" in json.loads(body)
    assert "Traceback" not in capfd.readouterr().err


@pytest.fixture
def capped_server(panel):
    """An HTTP server on the module's controller: 1 s socket timeout, 2 s request deadline, 2 connections at once."""
    server = make_server(panel.controller, "127.0.0.1", 0, timeout_s=1.0, deadline_s=2.0, max_connections=2)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield server
    server.shutdown()
    server.server_close()


def _closed_by_server(sock) -> bool:
    sock.setblocking(False)
    try:
        return sock.recv(1) == b""
    except BlockingIOError:
        return False
    except OSError:
        return True
    finally:
        sock.setblocking(True)


def test_a_trickling_client_is_dropped_at_the_deadline(capped_server):
    """A request sent a byte every 0.3 s (each byte within the 1 s socket timeout) is dropped once it has taken
    longer than the 2 s deadline to arrive."""
    host, port = capped_server.server_address[:2]
    trickler = socket.create_connection((host, port), timeout=SOCKET_TIMEOUT_S)
    try:
        t0 = time.monotonic()
        dropped = None
        for byte in b"GET /api/state HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"a" * 200:
            try:
                trickler.sendall(bytes([byte]))
            except OSError:
                dropped = time.monotonic() - t0
                break
            time.sleep(0.3)
            if _closed_by_server(trickler):
                dropped = time.monotonic() - t0
                break
        assert dropped is not None, "the trickling client was never dropped (it sent 240 bytes over 72 s)"
        assert dropped >= 2.0, dropped  # not before the deadline
    finally:
        trickler.close()


def test_connections_beyond_the_cap_wait_for_a_free_one(capped_server):
    """Two silent connections fill the two slots; a third client is answered only once the socket timeout has
    dropped one of them (1 s), not before, and not refused."""
    host, port = capped_server.server_address[:2]
    holders = [socket.create_connection((host, port), timeout=SOCKET_TIMEOUT_S) for _ in range(2)]
    try:
        time.sleep(0.2)  # both accepted and holding their slots
        t0 = time.monotonic()
        with urllib.request.urlopen(f"http://{host}:{port}/api/state", timeout=SOCKET_TIMEOUT_S) as r:
            assert r.status == 200
        assert time.monotonic() - t0 >= 0.6, "answered while both slots were held: no cap"
    finally:
        for h in holders:
            h.close()

"""The control panel against careless and hostile clients: the state snapshot and the listen backlog, connections
that send nothing or less body than they announce, and POSTs from other origins."""

from __future__ import annotations

import json
import math
import socket
import threading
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
               {"Origin": f"https://127.0.0.1:{port}"}, {"Origin": "null"}, {"Origin": "http://127.0.0.1:port"},
               {"Sec-Fetch-Site": "cross-site"}, {"Sec-Fetch-Site": "same-site"},
               {"Origin": f"http://127.0.0.1:{port}", "Sec-Fetch-Site": "cross-site"}]
    for headers in foreign:
        status, err = _request(client, "/api/joints", {"deg": [40, -10, 10, 30, 0]}, **headers)
        assert status == 403 and "own page" in err["error"], (headers, status, err)
        s = client.state()
        assert s["busy"] is None and s["last_run"] == before["last_run"], headers  # nothing was queued
    assert client.state()["arm"]["target_deg"] == before["arm"]["target_deg"]


@pytest.mark.parametrize("headers", [{}, {"Origin": "http://127.0.0.1:{port}"},
                                     {"Origin": "http://127.0.0.1:{port}", "Sec-Fetch-Site": "same-origin"},
                                     {"Sec-Fetch-Site": "none"}],
                         ids=["no-origin", "own-origin", "own-origin-same-origin", "typed"])
def test_posts_from_the_panels_own_page_move_the_arm(client, panel, headers):
    port = panel.server.server_address[1]
    client.wait_idle()
    goal = [20.0, -10.0, 10.0, 30.0, 0.0] if client.state()["arm"]["target_deg"][0] < 10 else [0.0] * 5
    status, plan = _request(client, "/api/joints", {"deg": goal},
                            **{k: v.format(port=port) for k, v in headers.items()})
    assert status == 200, plan
    s = client.wait_idle()
    assert s["last_run"]["name"] == "move joints" and abs(s["arm"]["q_deg"][0] - goal[0]) < 1.5

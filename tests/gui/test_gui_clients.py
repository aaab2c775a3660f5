"""The control panel under load and against careless clients: the state snapshot, the listen backlog, and
connections that send nothing or less body than they announce."""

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

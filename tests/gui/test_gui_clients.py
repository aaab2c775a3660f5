"""The control panel under load and against careless clients: the state snapshot and the listen backlog."""

from __future__ import annotations

import math

from rx200_learn.gui.server import StateSnapshot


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

"""Stop signals: SIGTERM (a service manager), SIGHUP (a closed terminal) and Ctrl-C (SIGINT) end a process the same
way, and a second one while it stops does not cut the stop short.

    with stops_as_ctrl_c():      # SIGTERM / SIGHUP raise KeyboardInterrupt here, as Ctrl-C does
        work()
    with shielded("rx200-gui"):  # while stopping: further stop signals are noted, not raised
        panel.close()
    with deferred("rx200_follower"):  # noted, then delivered once the block ends (a library's safe stop)
        robot.disconnect()
    previous = unhandled_as_ctrl_c()  # while a library holds hardware: a host without handlers stops as on Ctrl-C
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def raise_interrupt(signum, frame):
    """A signal handler: raise KeyboardInterrupt (what Python does for SIGINT)."""
    raise KeyboardInterrupt


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def install(handler, signals=(signal.SIGTERM, signal.SIGHUP)) -> dict:
    """Set ``handler`` for ``signals`` (main thread only); returns the previous handlers for ``restore``."""
    if not _main_thread():
        return {}
    return {s: signal.signal(s, handler) for s in signals}


def restore(previous: dict) -> None:
    for s, h in previous.items():
        signal.signal(s, h)


@contextlib.contextmanager
def stops_as_ctrl_c():
    """Inside the block SIGTERM and SIGHUP raise KeyboardInterrupt, as Ctrl-C does (a no-op off the main thread)."""
    previous = install(raise_interrupt)
    try:
        yield
    finally:
        restore(previous)


def unhandled_as_ctrl_c() -> dict:
    """SIGTERM and SIGHUP raise KeyboardInterrupt, as Ctrl-C does, where the process leaves them at their default
    action (which ends Python with no clean-up at all); a host's own handlers and ignored signals are left alone.
    Returns what it replaced, for ``restore``. For a library object that holds hardware (the follower) in a host
    such as lerobot-record, whose Ctrl-C path disconnects it. A no-op off the main thread."""
    if not _main_thread():
        return {}
    unhandled = [s for s in (signal.SIGTERM, signal.SIGHUP) if signal.getsignal(s) is signal.SIG_DFL]
    return install(raise_interrupt, unhandled)


def _note(prog: str, what: str, signum: int) -> None:
    print(f"{prog}: already {what} (signal {signal.Signals(signum).name} noted; hold on)", file=sys.stderr, flush=True)


@contextlib.contextmanager
def shielded(prog: str, what: str = "stopping"):
    """Inside the block every stop signal is noted on stderr and otherwise ignored, so a second Ctrl-C (or a
    SIGTERM after it) cannot cut a safe stop short."""

    previous = install(lambda signum, frame: _note(prog, what, signum), STOP_SIGNALS)
    try:
        yield
    finally:
        restore(previous)


@contextlib.contextmanager
def deferred(prog: str, what: str = "stopping"):
    """Inside the block every stop signal is noted on stderr and held back; the first one is raised again once the
    block ends, to the handlers that were in place before. For a library's safe stop (a LeRobot robot's
    ``disconnect``): it runs to its end, and the host still gets the signal it was sent (its Ctrl-C, its
    SIGTERM handler or the default exit), only later. A no-op off the main thread."""
    caught: list[int] = []

    def hold_back(signum, frame):
        _note(prog, what, signum)
        caught.append(signum)

    previous = install(hold_back, STOP_SIGNALS)
    try:
        yield
    finally:
        restore(previous)
        if caught:
            signal.raise_signal(caught[0])


def run_child(cmd: list[str], prog: str, env: dict | None = None, grace_s: float = 30.0) -> int | None:
    """Run ``cmd`` to its end; its exit code, or None when Ctrl-C, SIGTERM or SIGHUP stopped this process. The stop
    is passed on to the child as SIGINT at once, so it ends as after a Ctrl-C (its own clean-up: an episode's
    commit, a checkpoint); further signals are noted, and the child is killed only if it has not ended ``grace_s``
    (s) after the first. (The handler only sets a flag: no moment is left where a second signal could end this
    process before its child.)"""
    child: subprocess.Popen | None = None
    stopped_at: list[float] = []
    passed: list[bool] = []  # SIGINT was sent to the child

    def on_stop(signum, frame):
        if stopped_at:
            _note(prog, "stopping", signum)
            return
        stopped_at.append(time.monotonic())
        if child is not None and child.poll() is None:
            passed.append(True)
            child.send_signal(signal.SIGINT)

    previous = install(on_stop, STOP_SIGNALS)  # before the child starts: a stop meanwhile cannot orphan it
    try:
        child = subprocess.Popen(cmd, env=env)
        if stopped_at and not passed:  # the stop came while it started
            child.send_signal(signal.SIGINT)
        while True:
            try:
                rc = child.wait(timeout=0.2)
                break
            except subprocess.TimeoutExpired:
                if stopped_at and time.monotonic() - stopped_at[0] > grace_s:
                    child.kill()
                    rc = child.wait()
                    break
    finally:
        restore(previous)
    return None if stopped_at else rc

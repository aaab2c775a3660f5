"""Stop signals: SIGTERM (a service manager), SIGHUP (a closed terminal) and Ctrl-C (SIGINT) end a process the same
way, and a second one while it stops does not cut the stop short.

    with stops_as_ctrl_c():      # SIGTERM / SIGHUP raise KeyboardInterrupt here, as Ctrl-C does
        work()
    with shielded("rx200-gui"):  # while stopping: further stop signals are noted, not raised
        panel.close()
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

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


@contextlib.contextmanager
def shielded(prog: str, what: str = "stopping"):
    """Inside the block every stop signal is noted on stderr and otherwise ignored, so a second Ctrl-C (or a
    SIGTERM after it) cannot cut a safe stop short."""

    def note(signum, frame):
        print(f"{prog}: already {what} (signal {signal.Signals(signum).name} noted; hold on)", file=sys.stderr,
              flush=True)

    previous = install(note, STOP_SIGNALS)
    try:
        yield
    finally:
        restore(previous)

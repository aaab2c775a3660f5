"""The recording progress bar: episodes, success so far and throughput (tqdm, on stderr)."""

from __future__ import annotations

import time

from tqdm import tqdm


class _Bar(tqdm):
    monitor_interval = 0  # no monitor thread: the recorder forks its workers only from a single-threaded process


class Progress:
    """``update(record)`` after each episode; shows successes, episodes per minute, frames per second and
    simulated seconds per wall second since the start."""

    def __init__(self, total: int, enabled: bool = True):
        self.bar = _Bar(total=total, desc="episodes", unit="ep", disable=not enabled, mininterval=0.5)
        self.t0 = time.perf_counter()
        self.n = self.successes = self.frames = 0
        self.sim_seconds = 0.0

    def skip(self, n: int) -> None:
        """Episodes already recorded by an earlier run (counted, not timed)."""
        if n:
            self.bar.update(n)

    def update(self, rec: dict) -> None:
        self.n += 1
        self.successes += bool(rec["success"])
        self.frames += int(rec["frames"])
        self.sim_seconds += float(rec["sim_seconds"])
        dt = max(time.perf_counter() - self.t0, 1e-9)
        self.bar.set_postfix_str(f"success {self.successes}/{self.n}, {60 * self.n / dt:.1f} ep/min, "
                                 f"{self.frames / dt:.0f} frames/s, {self.sim_seconds / dt:.1f}x real time",
                                 refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()

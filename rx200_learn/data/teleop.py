"""rx200-record's keyboard source: the keys of ``rx200_learn.hardware.keyboard`` (a plain terminal, SSH too) jog the
tool target, and a one-line readout shows the target, the gripper and the task's score. Actions have the expert's
format (5 joint targets, rad + gripper 0..1), so datasets from any source mix.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from rx200_learn.data.sources import Source
from rx200_learn.hardware.keyboard import HELP, KeyboardJog


class KeyboardTeleop:
    """Policy: a KeyboardJog driven by key presses, one command per control step (paced to ``fps`` when
    ``realtime``)."""

    def __init__(self, keys, step_mm: float = 5.0, step_deg: float = 3.0, fps: float = 30.0,
                 realtime: bool = True, score=None, out=None):
        self.keys, self.fps, self.realtime = keys, fps, realtime
        self.score = score or (lambda: float("nan"))
        self.out = out if out is not None else sys.stderr
        self.jog = KeyboardJog(step_mm, step_deg)
        self._started = False
        self._t = None

    def reset(self, seed=None) -> None:
        self.jog.reset()
        self._started, self._t = False, None

    @property
    def done(self) -> bool:
        return self.jog.done

    @property
    def target(self) -> np.ndarray:
        return self.jog.target

    def select_action(self, obs) -> np.ndarray:
        if not self._started:
            self.jog.reset(q_ref=np.asarray(obs["agent_pos"], float)[:5])
            self._started = True
        self.jog.press(self.keys.read())
        self.out.write(self.jog.readout(self.score()))
        self.out.flush()
        if self.realtime:
            now = time.perf_counter()
            if self._t is not None:
                time.sleep(max(0.0, self._t + 1.0 / self.fps - now))
            self._t = time.perf_counter()
        return self.jog.command()


class KeyboardSource(Source):
    name = "keyboard"

    def __init__(self, keys, step_mm: float = 5.0, step_deg: float = 3.0, realtime: bool = True, out=None):
        self.keys, self.step_mm, self.step_deg, self.realtime, self.out = keys, step_mm, step_deg, realtime, out

    def policy(self, backend, seed, index):
        u = backend.unwrapped
        fps = float(getattr(u, "control_hz", 30.0))
        last = getattr(u, "last_result", None)
        score = (lambda: float(u.last_result.score)) if last is not None else None
        out = self.out if self.out is not None else sys.stderr
        print(f"\nepisode {index} (seed {seed}): {getattr(u, 'task_description', '')}\n{HELP}", file=out)
        return KeyboardTeleop(self.keys, self.step_mm, self.step_deg, fps, self.realtime, score, out)

    def close(self) -> None:
        self.keys.close()

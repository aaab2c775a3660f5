"""Keyboard end-effector teleop in a plain terminal (SSH too): keys jog the tool target, the analytic IK turns it
into joint targets, and a one-line readout shows the target, the gripper and the task's score.

Keys: w/s +y/-y (forward/back), d/a +x/-x (right/left), r/f up/down (z), i/k pitch up/down, l/j roll,
space toggles the gripper (o open, c close), Enter ends the episode. Units: mm and degrees per press.
Actions have the expert's format (5 joint targets, rad + gripper 0..1), so datasets from any source mix.
"""

from __future__ import annotations

import math
import os
import select
import sys
import time
from collections.abc import Iterable

import numpy as np

from rx200_learn.data.sources import Source
from rx200_learn.errors import ConfigError, UnreachableError

HOME = (0.0, 250.0, 150.0, -90.0, 0.0)  # x, y, z (mm), pitch, roll (deg): above the board centre, pointing down
MOVES = {"w": (1, +1), "s": (1, -1), "d": (0, +1), "a": (0, -1), "r": (2, +1), "f": (2, -1),
         "i": (3, +1), "k": (3, -1), "l": (4, +1), "j": (4, -1)}
HELP = "keys: w/s a/d r/f move, i/k pitch, j/l roll, space gripper, Enter ends the episode"


class TerminalKeys:
    """Non-blocking key presses from the terminal on stdin (cbreak mode while in use)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdin
        self._saved = None

    def read(self) -> str:
        if self._saved is None:
            self._enter()
        fd = self.stream.fileno()
        out = ""
        while select.select([fd], [], [], 0)[0]:
            ch = os.read(fd, 64).decode(errors="ignore")
            if not ch:
                break
            out += ch
        return out

    def _enter(self) -> None:
        import termios
        import tty

        if not self.stream.isatty():
            raise ConfigError("--source.type=keyboard needs a terminal on stdin (run rx200-record in a shell)")
        fd = self.stream.fileno()
        self._saved = termios.tcgetattr(fd)
        tty.setcbreak(fd)

    def close(self) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None


class ScriptedKeys:
    """Keys fed programmatically: one string per control step (tests, scripted demos)."""

    def __init__(self, per_step: Iterable[str]):
        self._it = iter(per_step)

    def read(self) -> str:
        return next(self._it, "")

    def close(self) -> None:
        pass


class KeyboardTeleop:
    """Policy: the end-effector target moved by key presses, solved with ``rx200_learn.robot.inverse``."""

    def __init__(self, keys, step_mm: float = 5.0, step_deg: float = 3.0, fps: float = 30.0,
                 realtime: bool = True, score=None, out=None):
        from rx200_learn.robot import default_model

        self.keys, self.step_mm, self.step_deg, self.fps, self.realtime = keys, step_mm, step_deg, fps, realtime
        self.score = score or (lambda: float("nan"))
        self.out = out if out is not None else sys.stderr
        self.robot = default_model()
        self.reset()

    def reset(self, seed=None) -> None:
        self.target = np.array(HOME, float)
        self.grip, self.q, self.done, self.note = 1.0, None, False, ""
        self._t = None

    def _solve(self, target) -> np.ndarray:
        from rx200_learn.robot import inverse

        x, y, z, pitch, roll = target
        return inverse([x, y, z], math.radians(pitch), math.radians(roll), q_ref=self.q, model=self.robot)[0]

    def select_action(self, obs) -> np.ndarray:
        if self.q is None:
            self.q = np.asarray(obs["agent_pos"], float)[:5].copy()
            self.q = self._solve(self.target)
        for ch in self.keys.read():
            self._press(ch)
        self._readout()
        if self.realtime:
            now = time.perf_counter()
            if self._t is not None:
                time.sleep(max(0.0, self._t + 1.0 / self.fps - now))
            self._t = time.perf_counter()
        return np.append(self.q, self.grip).astype(np.float32)

    def _press(self, ch: str) -> None:
        if ch in ("\n", "\r"):
            self.done = True
        elif ch == " ":
            self.grip = 0.0 if self.grip > 0.5 else 1.0
        elif ch in ("o", "c"):
            self.grip = 1.0 if ch == "o" else 0.0
        elif ch in MOVES:
            axis, sign = MOVES[ch]
            t = self.target.copy()
            t[axis] += sign * (self.step_mm if axis < 3 else self.step_deg)
            try:
                self.q, self.target, self.note = self._solve(t), t, ""
            except UnreachableError as exc:
                self.note = f"unreachable: {exc}"

    def _readout(self) -> None:
        x, y, z, pitch, roll = self.target
        line = (f"\rx {x:7.1f} y {y:7.1f} z {z:6.1f} mm  pitch {pitch:6.1f} roll {roll:6.1f} deg  gripper "
                f"{'open' if self.grip > 0.5 else 'closed'}  score {self.score():.2f}  {self.note[:60]}")
        self.out.write(line.ljust(110))
        self.out.flush()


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

"""Keyboard end-effector jogging in a plain terminal (SSH too): keys move a tool target (mm, deg), the analytic IK
turns it into joint targets (rad) and the gripper command (0 closed .. 1 open). One home for the keys, used by
rx200-record's keyboard source and by the LeRobot teleoperator ``rx200_keyboard``.

Keys: w/s +y/-y (forward/back), d/a +x/-x (right/left), r/f up/down (z), i/k pitch up/down, l/j roll,
space toggles the gripper (o open, c close), Enter ends the episode. Units: mm and degrees per press.
"""

from __future__ import annotations

import math
import os
import select
import sys
from collections.abc import Iterable

import numpy as np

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
            raise ConfigError("keyboard teleop needs a terminal on stdin (run the command in a shell, not piped)")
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


class KeyboardJog:
    """The tool target (x, y, z mm, pitch, roll deg) moved by key presses, solved with the analytic IK; ``q`` (5,)
    rad and ``grip`` (0..1) are the command. An unreachable press leaves the target where it was (``note`` says
    why); Enter sets ``done``."""

    def __init__(self, step_mm: float = 5.0, step_deg: float = 3.0):
        from rx200_learn.kinematics import default_model

        self.step_mm, self.step_deg = float(step_mm), float(step_deg)
        self.robot = default_model()
        self.reset()

    def reset(self, q_ref=None) -> None:
        """Back to HOME, gripper open; ``q_ref`` (5,) rad picks the IK branch nearest the arm's pose."""
        self.target = np.array(HOME, float)
        self.grip, self.done, self.note = 1.0, False, ""
        self.q = None if q_ref is None else np.asarray(q_ref, float)[:5].copy()
        self.q = self._solve(self.target)

    def _solve(self, target) -> np.ndarray:
        from rx200_learn.kinematics import inverse

        x, y, z, pitch, roll = target
        return inverse([x, y, z], math.radians(pitch), math.radians(roll), q_ref=self.q, model=self.robot)[0]

    def press(self, keys: str) -> None:
        for ch in keys:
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

    def command(self) -> np.ndarray:
        """(6,) float32: the 5 joint targets (rad) and the gripper command."""
        return np.append(self.q, self.grip).astype(np.float32)

    def readout(self, score: float = float("nan")) -> str:
        """One status line: target, gripper, score, the last note."""
        x, y, z, pitch, roll = self.target
        return (f"\rx {x:7.1f} y {y:7.1f} z {z:6.1f} mm  pitch {pitch:6.1f} roll {roll:6.1f} deg  gripper "
                f"{'open' if self.grip > 0.5 else 'closed'}  score {score:.2f}  {self.note[:60]}").ljust(110)

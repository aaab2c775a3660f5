"""RX200Keyboard: LeRobot Teleoperator ``rx200_keyboard``; key presses jog the tool target, the analytic IK gives
absolute joint targets (rad) and the gripper command (0 closed .. 1 open), in the follower's action keys."""

from __future__ import annotations

import sys
from functools import cached_property

from lerobot.teleoperators.teleoperator import Teleoperator

from rx200_learn.errors import ConfigError
from rx200_learn.schema import ACTION_NAMES
from rx200_learn.teleoperators.rx200_keyboard.config_rx200_keyboard import RX200KeyboardConfig
from rx200_learn.teleoperators.rx200_keyboard.keyboard import HELP, KeyboardJog, ScriptedKeys, TerminalKeys


class RX200Keyboard(Teleoperator):
    """The keyboard as a LeRobot teleoperator. The target starts at HOME (above the board centre, pointing down);
    the follower and the sim arm limit the speed of the move there. Enter does nothing here (LeRobot's tools end
    episodes by time or with their own keys)."""

    config_class = RX200KeyboardConfig
    name = "rx200_keyboard"

    def __init__(self, config: RX200KeyboardConfig, out=None):
        super().__init__(config)
        self.config = config
        self.out = out if out is not None else sys.stderr
        self.keys = None
        self._stream = None  # the terminal device when config.terminal is given
        self.jog = KeyboardJog(config.step_mm, config.step_deg)

    @cached_property
    def action_features(self) -> dict[str, type]:
        return dict.fromkeys(ACTION_NAMES, float)

    @cached_property
    def feedback_features(self) -> dict[str, type]:
        return {}

    @property
    def is_connected(self) -> bool:
        return self.keys is not None

    @property
    def is_calibrated(self) -> bool:
        return True

    def connect(self, calibrate: bool = True) -> None:
        """Take the terminal (cbreak mode) or the script; raises ConfigError when the terminal is none."""
        if self.config.script:
            self.keys = ScriptedKeys(self.config.script)
        else:
            stream = None
            if self.config.terminal:
                try:
                    stream = open(self.config.terminal, "rb", buffering=0)  # noqa: SIM115 (closed in disconnect)
                except OSError as e:
                    raise ConfigError(f"teleop.terminal={self.config.terminal}: {e.strerror}; give the device "
                                      f"that `tty` prints in the terminal to read the keys from") from e
            keys = TerminalKeys(stream)
            try:
                keys.read()  # enters cbreak mode now, so a missing terminal fails at connect, not mid-episode
            except BaseException:
                if stream is not None:
                    stream.close()
                raise
            self.keys, self._stream = keys, stream
        self.jog.reset()
        if self.config.readout:
            print(HELP, file=self.out)

    def calibrate(self) -> None:
        """Nothing to calibrate."""

    def configure(self) -> None:
        """Nothing to configure."""

    def get_action(self) -> dict[str, float]:
        if self.keys is None:
            raise RuntimeError(f"{self} is not connected: call connect() first")
        self.jog.press(self.keys.read())
        if self.config.readout:
            self.out.write(self.jog.readout())
            self.out.flush()
        return dict(zip(ACTION_NAMES, (float(x) for x in self.jog.command()), strict=True))

    def send_feedback(self, feedback: dict[str, float]) -> None:
        """No feedback (``feedback_features`` is empty)."""

    def disconnect(self) -> None:
        """Give the terminal back (its saved mode)."""
        if self.keys is not None:
            self.keys.close()
            self.keys = None
        if self._stream is not None:
            self._stream.close()
            self._stream = None

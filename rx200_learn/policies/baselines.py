"""Baseline policies for evaluation tables: ``random`` (uniform actions) and ``hold`` (never moves)."""

from __future__ import annotations

import numpy as np


class RandomPolicy:
    """Uniformly random absolute targets inside the action bounds (rad, gripper 0..1), a new one every
    ``hold_steps`` steps; seeded by ``reset(seed)``."""

    def __init__(self, low, high, hold_steps: int = 15):
        self.low, self.high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        if self.low.shape != (6,) or self.high.shape != (6,) or np.any(self.high < self.low):
            raise ValueError(f"RandomPolicy needs 6 lower and upper bounds with low <= high, got {low!r}, {high!r}")
        self.hold_steps = max(1, int(hold_steps))
        self._rng = np.random.default_rng()
        self._action, self._k = None, 0

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._action, self._k = None, 0

    def select_action(self, obs) -> np.ndarray:
        if self._action is None or self._k % self.hold_steps == 0:
            self._action = self._rng.uniform(self.low, self.high).astype(np.float32)
        self._k += 1
        return self._action.copy()


class HoldPolicy:
    """Holds the first observed joint angles and gripper opening for the whole episode."""

    def __init__(self):
        self._action = None

    def reset(self, seed: int | None = None) -> None:
        self._action = None

    def select_action(self, obs) -> np.ndarray:
        if self._action is None:
            self._action = np.asarray(obs["agent_pos"], np.float32).reshape(6).copy()
        return self._action.copy()

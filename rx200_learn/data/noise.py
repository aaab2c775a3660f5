"""Noise on the executed action, for DART-style expert data (Laskey et al. 2017, "DART: Noise Injection for
Robust Imitation Learning"): the arm executes the expert's joint targets plus Gaussian noise, the dataset records
the expert's own targets, so the data shows the expert's correction from the states a slightly-off policy visits.

``ExecutionNoise(env, joint_std)`` is a gym wrapper: ``step(a)`` steps the env with ``a[:5] + N(0, joint_std^2)``
(rad; the gripper command unchanged, the result clipped to the action space). Each episode's noise is drawn from
``reset(seed=...)``'s seed, so a recording is repeatable; replaying the recorded actions open loop does not
reproduce its states (they were not the executed ones).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

NOISE_STREAM = 13  # the noise's RNG stream next to the episode seed (other wrappers use other numbers)


class ExecutionNoise(gym.Wrapper):
    """Executes ``action[:5] + N(0, joint_std^2)`` rad; ``joint_std`` >= 0 (0: unchanged)."""

    def __init__(self, env, joint_std: float):
        super().__init__(env)
        if not joint_std >= 0.0:
            raise ValueError(f"joint noise std must be >= 0 rad, got {joint_std!r}")
        self.joint_std = float(joint_std)
        self.rng = np.random.default_rng(0)
        self.executed: np.ndarray | None = None  # the last action the env stepped with

    def reset(self, *, seed: int | None = None, options=None):
        self.rng = np.random.default_rng([0 if seed is None else int(seed), NOISE_STREAM])
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        a = np.array(action, np.float32, copy=True)
        if self.joint_std > 0.0:
            a[:5] += self.rng.normal(0.0, self.joint_std, 5).astype(np.float32)
            space = self.env.action_space
            if isinstance(space, gym.spaces.Box):
                a = np.clip(a, space.low, space.high).astype(np.float32)
        self.executed = a
        return self.env.step(a)

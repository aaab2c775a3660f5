"""DAgger's data: episodes that start where a learned policy has taken the arm, finished by the expert.

``PolicyPrefix`` wraps a sim env: ``reset(seed)`` resets it and then lets ``policy`` act for a number of steps
drawn from ``steps`` (seeded by the reset seed), so whoever records next (the scripted expert, which can take
over from any state) starts from a state the learned policy visits. Everything the recorder sees is the expert's:
the policy's prefix is not recorded.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class PolicyPrefix(gym.Wrapper):
    """A gym wrapper whose reset runs ``policy`` for k ~ U[steps[0], steps[1]] steps (fewer if the episode ends)."""

    def __init__(self, env, policy, steps: tuple[int, int] = (15, 90)):
        super().__init__(env)
        lo, hi = int(steps[0]), int(steps[1])
        if not 0 <= lo <= hi:
            raise ValueError(f"prefix steps must satisfy 0 <= low <= high, got {steps!r}")
        self.policy, self.steps = policy, (lo, hi)
        self.prefix_steps = 0  # steps the policy took before the last reset returned

    def reset(self, *, seed: int | None = None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        k = int(np.random.default_rng([0 if seed is None else seed, 7]).integers(self.steps[0], self.steps[1] + 1))
        self.policy.reset(seed)
        self.prefix_steps = 0
        for _ in range(k):
            obs, _r, terminated, truncated, info = self.env.step(self.policy.select_action(obs))
            self.prefix_steps += 1
            if terminated or truncated:
                break
        return obs, info

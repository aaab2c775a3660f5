"""PolicyPrefix: a reset that leaves the arm where a learned policy took it (DAgger's starting states)."""

import gymnasium as gym
import numpy as np

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.policies.baselines import RandomPolicy
from rx200_learn.policies.takeover import PolicyPrefix


def test_the_prefix_policy_acts_before_reset_returns_and_is_seeded():
    base = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    env = PolicyPrefix(base, RandomPolicy(base.action_space.low, base.action_space.high, hold_steps=5), (20, 40))
    try:
        obs0, _ = base.reset(seed=9)
        obs, _ = env.reset(seed=9)
        k = env.prefix_steps
        assert 20 <= k <= 40
        assert np.abs(obs["agent_pos"][:5] - obs0["agent_pos"][:5]).max() > 0.05  # the arm has moved
        again, _ = env.reset(seed=9)
        assert env.prefix_steps == k and np.allclose(again["agent_pos"], obs["agent_pos"], atol=1e-6)
    finally:
        env.close()

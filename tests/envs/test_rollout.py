"""run_policy's episode end: at success, or post_success_steps later, and a success undone in between fails."""

import numpy as np
import pytest

from rx200_learn.envs.rollout import run_policy
from rx200_learn.policies.baselines import HoldPolicy


class ScriptedSuccessEnv:
    """A stand-in env whose step k (1-based) reports success when k is in ``solved`` (terminated = success, as
    RX200Env); terminates without success at step ``fail_at``; truncates after ``limit`` steps."""

    metadata = {"render_fps": 30}

    def __init__(self, solved: set[int], limit: int = 100, fail_at: int | None = None):
        self.solved, self.limit, self.fail_at, self.k = solved, limit, fail_at, 0
        self.unwrapped = self

    def reset(self, seed=None):
        self.k = 0
        return {"agent_pos": np.zeros(6, np.float32)}, {}

    def step(self, action):
        self.k += 1
        ok = self.k in self.solved
        info = {"is_success": ok, "score": 1.0 if ok else 0.5, "reason": "" if ok else "block not at rest"}
        return {"agent_pos": np.zeros(6, np.float32)}, 0.0, ok or self.k == self.fail_at, self.k >= self.limit, info


def test_the_episode_ends_at_success_by_default():
    r = run_policy(ScriptedSuccessEnv(set(range(5, 100))), HoldPolicy, 0)
    assert (r.success, r.steps, r.reason) == (True, 5, "")


def test_post_success_steps_keep_the_episode_going_after_success():
    r = run_policy(ScriptedSuccessEnv(set(range(5, 100))), HoldPolicy, 0, post_success_steps=30)
    assert (r.success, r.steps) == (True, 35)


def test_a_success_undone_after_it_is_a_failure_that_says_so():
    r = run_policy(ScriptedSuccessEnv(set(range(5, 9))), HoldPolicy, 0, post_success_steps=30)
    assert not r.success and r.steps == 35
    assert r.reason.startswith("solved at step 5, undone within the 30 steps after: block not at rest")


def test_the_time_limit_still_ends_an_episode_in_its_post_success_steps():
    r = run_policy(ScriptedSuccessEnv(set(range(5, 100)), limit=12), HoldPolicy, 0, post_success_steps=30)
    assert (r.success, r.steps) == (True, 12)


@pytest.mark.parametrize("post", [0, 3])
def test_without_success_the_episode_runs_to_the_time_limit(post):
    r = run_policy(ScriptedSuccessEnv(set(), limit=20), HoldPolicy, 0, post_success_steps=post)
    assert (r.success, r.steps, r.reason) == (False, 20, "block not at rest")


def test_an_env_that_terminates_without_success_ends_the_episode_as_a_failure():
    r = run_policy(ScriptedSuccessEnv(set(), fail_at=7), HoldPolicy, 0, post_success_steps=30)
    assert (r.success, r.steps, r.reason) == (False, 7, "block not at rest")

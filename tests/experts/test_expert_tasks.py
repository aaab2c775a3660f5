"""The scripted expert solves the tasks through the camera, over fixed seeds (the full grid is rx200-eval's job)."""

import gymnasium as gym
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.eval.metrics import wilson_interval
from rx200_learn.tasks.registry import task_names
from scripted_experts.runner import run_episode


@pytest.mark.parametrize("level", [1, 2])
def test_click_to_grab_over_seeds(level):
    env = gym.make(env_id("click_to_grab"), level=level)
    try:
        results = [run_episode(env, seed) for seed in range(4)]
    finally:
        env.close()
    assert all(r.success for r in results), [(r.seed, r.reason) for r in results]
    assert all(r.sim_seconds < 30 for r in results)


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(task_names()))
def test_every_task_at_level_1(task):
    env = gym.make(env_id(task), level=1, render_pixels=False)
    try:
        r = run_episode(env, 100)
    finally:
        env.close()
    assert r.success, r.reason
    assert r.sim_seconds < env.unwrapped.task.max_episode_seconds


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(task_names()))
def test_every_task_at_level_4_over_fixed_seeds(task):
    """Distractors, three-high initial stacks, repeated colours: the hardest level, through the camera."""
    env = gym.make(env_id(task), level=4, render_pixels=False)
    try:
        results = [run_episode(env, seed) for seed in (0, 1)]
    finally:
        env.close()
    assert all(r.success for r in results), [(r.seed, r.reason) for r in results]
    assert all(r.sim_seconds < env.unwrapped.task.max_episode_seconds for r in results)


def test_the_expert_can_use_the_oracle_for_ablations():
    env = gym.make(env_id("pick_and_stack"), level=1)
    try:
        r = run_episode(env, 3, oracle=True)
    finally:
        env.close()
    assert r.success, r.reason


def test_wilson_interval():
    lo, hi = wilson_interval(95, 100)
    assert lo == pytest.approx(0.8882, abs=1e-3) and hi == pytest.approx(0.9785, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)

"""The env's perceived object state against the simulator's truth, over whole expert episodes (fixed seeds).

Tolerances from benchmarks/results/perceived_state (level 1, 20 episodes per task): p95 of the error 1.0-1.2 mm
(seen), 1.1-4.8 mm (occluded), 1.2-2.2 mm (held); the worst frame 3-16 mm (a face partly hidden by the arm, for one
look). The bounds: p95 at about twice the benchmark's, every frame under 20 mm; a regression of the detector or the
tracker shows, the detector's noise does not."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.envs.rollout import run_policy
from scripted_experts.runner import make_expert

B = 16
P95_MM = {"seen": 2.5, "held": 4.5, "occluded": 8.0}
WORST_MM = 20.0


def _split(env, obs):
    u = env.unwrapped
    s = obs["environment_state"]
    slots = s[:5 * B].reshape(B, 5)
    goal = s[5 * B:5 * B + u.goal_size]
    status = s[5 * B + u.goal_size:5 * B + u.goal_size + 3 * B].reshape(B, 3)
    return slots, goal, status


def _episode(task: str, seed: int):
    """Per frame: (slots, goal, status, true cube centres, truth goal); and whether the expert succeeded."""
    env = gym.make(env_id(task), level=1, render_pixels=False)
    frames = []

    def grab(obs, info):
        cubes = np.array([b.position for b in env.unwrapped.world.block_states()])
        frames.append((*_split(env, obs), cubes, info["truth_state"][5 * B:]))

    try:
        obs, info = env.reset(seed=seed)
        grab(obs, info)
        rec = run_policy(env, lambda: make_expert(env), seed, on_step=lambda o, a, i: grab(o, i))
    finally:
        env.close()
    return frames, rec.success


@pytest.mark.slow
@pytest.mark.parametrize("task, seed", [("click_to_grab", 0), ("pick_and_sort", 1)])
def test_the_perceived_state_follows_the_truth_through_an_expert_episode(task, seed):
    frames, success = _episode(task, seed)
    assert success
    slots0, _, status0, cubes0, _ = frames[0]
    n = len(cubes0)
    assert (slots0[:, 4] > 0).sum() == n and status0[:n, 0].all()  # every cube seen at the start, nothing else
    # each slot's cube: the nearest at the first look; it must stay that cube (no swaps)
    owner = [int(np.argmin(np.linalg.norm(cubes0 - slots0[i, :3], axis=1))) for i in range(n)]
    assert sorted(owner) == list(range(n))
    errors: dict[str, list[float]] = {k: [] for k in P95_MM}
    for slots, goal, status, cubes, truth_goal in frames:
        np.testing.assert_allclose(goal, truth_goal, atol=3.0)  # the clicked points, located by the camera
        assert (slots[n:] == 0).all()  # no false cubes
        for i in range(n):
            if slots[i, 4] == 0:
                continue
            flag = "held" if status[i, 1] else "seen" if status[i, 0] else "occluded"
            errors[flag].append(float(np.linalg.norm(slots[i, :3] - cubes[owner[i]])))
    assert all(errors.values())  # the episode exercised all three
    for flag, bound in P95_MM.items():
        p95, worst = np.percentile(errors[flag], 95), max(errors[flag])
        assert p95 < bound and worst < WORST_MM, (flag, p95, worst)


def test_the_perceived_state_is_the_same_for_the_same_seed():
    a, b = (gym.make(env_id("click_to_grab"), level=1, render_pixels=False) for _ in range(2))
    try:
        oa, _ = a.reset(seed=11)
        ob, _ = b.reset(seed=11)
        for _ in range(8):
            np.testing.assert_array_equal(oa["environment_state"], ob["environment_state"])
            act = oa["agent_pos"] + np.array([0.05, 0.1, -0.1, 0.0, 0.0, -0.5], np.float32)
            oa, *_ = a.step(act)
            ob, *_ = b.step(act)
    finally:
        a.close()
        b.close()

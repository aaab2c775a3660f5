"""The scripted expert solves the tasks through the camera, over fixed seeds (the full grid is rx200-eval's job).

The slow cases (every task at levels 1 and 4) are independent episodes: the ones this pytest run selected are run
once, by a pool of two processes, and each test checks its own result.
"""

from __future__ import annotations

import math
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import gymnasium as gym
import pytest

import rx200_learn  # noqa: F401
from rx200_learn.envs.registration import env_id
from rx200_learn.eval.metrics import wilson_interval
from rx200_learn.tasks.registry import task_names
from scripted_experts.runner import run_episode

LEVEL_SEEDS = {1: (100,), 4: (0, 1)}  # the seeds of each slow level
POOL_WORKERS = 2


def _episode(task: str, level: int, seed: int) -> dict:
    """One expert episode without the observation render: what the tests below check of it."""
    env = gym.make(env_id(task), level=level, render_pixels=False)
    try:
        r = run_episode(env, seed)
        limit = env.unwrapped.task.max_episode_seconds
    finally:
        env.close()
    return {"success": r.success, "reason": r.reason, "sim_seconds": r.sim_seconds, "limit": limit}


def _selected_cases(session) -> list[tuple[str, int, int]]:
    cases = []
    for item in session.items:
        spec = getattr(item, "callspec", None)
        if item.module.__name__ == __name__ and spec is not None and "slow_level" in spec.params:
            level = spec.params["slow_level"]
            cases += [(spec.params["task"], level, seed) for seed in LEVEL_SEEDS[level]]
    return sorted(set(cases))


@pytest.fixture(scope="module")
def slow_results(request) -> dict:
    """{(task, level, seed): result} for every slow case this run selected, run in parallel (spawned processes:
    the test process may hold a GL context)."""
    cases = _selected_cases(request.session)
    with ProcessPoolExecutor(POOL_WORKERS, mp_context=mp.get_context("spawn")) as pool:
        futures = {case: pool.submit(_episode, *case) for case in cases}
        return {case: f.result() for case, f in futures.items()}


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
@pytest.mark.parametrize("slow_level", sorted(LEVEL_SEEDS))
@pytest.mark.parametrize("task", sorted(task_names()))
def test_every_task(task, slow_level, slow_results):
    """Level 1, and level 4: distractors, three-high initial stacks, repeated colours, through the camera."""
    results = {seed: slow_results[(task, slow_level, seed)] for seed in LEVEL_SEEDS[slow_level]}
    assert all(r["success"] for r in results.values()), {s: r["reason"] for s, r in results.items()}
    assert all(r["sim_seconds"] < r["limit"] for r in results.values())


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


def test_the_expert_sees_every_cube_through_the_realism_profiles_lens():
    """Under the realism profile the expert's camera carries the checkerboard calibration's K and lens distortion
    (as the env's perceived state does): one look finds every cube of the layout within a few mm."""
    from scripted_experts.perception import CameraPerception, SimCamera

    env = gym.make(env_id("pick_and_sort"), level=1, render_pixels=False, realism=True)
    try:
        env.reset(seed=0)
        world = env.unwrapped.world
        camera = SimCamera(world)
        assert camera.distortion is not None and abs(camera.distortion[0]) > 0.01  # the estimated radial term
        blocks, _ = CameraPerception(camera, world.board).look()
        truth = [s.position for s in world.block_states() if s.block.spec.kind == "cube"]
    finally:
        env.close()
    assert len(blocks) == len(truth)
    for p in truth:  # each true cube has a detection within 6 mm (xy): the grid protocol's worst is 4.5 mm
        assert min(math.hypot(b.position[0] - p[0], b.position[1] - p[1]) for b in blocks) < 6.0

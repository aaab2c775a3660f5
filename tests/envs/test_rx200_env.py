"""The gymnasium envs: registration, spaces, determinism, time limit, rendering, info, depth, errors."""

import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from rx200_testtasks import InstantTask, ReachTask

import rx200_learn  # noqa: F401  (registers the gym ids)
from rx200_learn.envs import TASK_ENV_NAMES, env_id, register_task
from rx200_learn.envs.rx200_env import MAX_BLOCKS, RX200Env, make_env
from rx200_learn.tasks.base import TaskError

HERE = Path(__file__).parent
REACH = register_task(ReachTask)
INSTANT = register_task(InstantTask)
ACTION_SPACE_HINT = "symmetric and normalized"  # check_env's advice for non-[-1, 1] actions: joint targets are rad


def registry_tasks() -> dict:
    from rx200_learn.tasks.registry import TASKS

    return TASKS


@pytest.fixture(scope="module")
def env():
    e = gym.make(REACH)
    yield e
    e.close()


def run_check_env(e: gym.Env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e.unwrapped)
    return [str(w.message) for w in caught if ACTION_SPACE_HINT not in str(w.message)]


def test_import_registers_ids_cheaply():
    code = ("import sys, gymnasium, rx200_learn; "
            "ids = [k for k in gymnasium.registry if k.startswith('rx200_learn/')]; "
            "heavy = [m for m in ('mujoco', 'lerobot', 'torch') if m in sys.modules]; print(ids, heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    for name in TASK_ENV_NAMES.values():
        assert f"rx200_learn/{name}-v0" in out
    assert out.strip().endswith("[]"), out
    assert env_id("pick_and_sort") == "rx200_learn/PickAndSort-v0" == env_id("PickAndSort")


def test_works_without_the_task_registry():
    code = ("import sys; sys.modules['rx200_learn.tasks.registry'] = None\n"
            "import gymnasium as gym, rx200_learn, rx200_testtasks\n"
            "from rx200_learn.envs import register_task\n"
            "env = gym.make(register_task(rx200_testtasks.ReachTask)); env.reset(seed=0); env.close()\n"
            "try:\n    gym.make('rx200_learn/PickAndSort-v0')\n"
            "except Exception as e:\n    print(type(e).__name__, e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=HERE)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("TaskError task 'pick_and_sort': the task registry"), out.stdout


def test_ids_match_task_registry():
    tasks = registry_tasks()
    assert set(tasks) == set(TASK_ENV_NAMES)
    for name, cls in tasks.items():
        assert cls.name == name and cls.env_name == TASK_ENV_NAMES[name]


def test_check_env_test_task(env):
    assert run_check_env(env) == []


def test_check_env_click_to_grab():
    from rx200_learn.envs.backend import ArmBackend, is_sim

    e = gym.make("rx200_learn/ClickToGrab-v0")
    try:
        assert run_check_env(e) == []
        assert isinstance(e, ArmBackend) and is_sim(e)  # the one backend interface, as the real arm's
    finally:
        e.close()


def test_spaces_and_dtypes(env):
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert set(obs) == {"pixels", "agent_pos", "environment_state"}
    img = obs["pixels"]["overhead"]
    assert img.shape == (180, 320, 3) and img.dtype == np.uint8
    assert obs["agent_pos"].shape == (6,) and obs["agent_pos"].dtype == np.float32
    state = obs["environment_state"]  # perceived: slots, goal (1 value: no tool features), [seen, held, large]
    assert u.env_state == "perceived" and not u.tool_state
    assert state.dtype == np.float32 and state.shape == (5 * MAX_BLOCKS + 1 + 3 * MAX_BLOCKS,)
    block = u.world.block_states()[0]
    np.testing.assert_allclose(state[:3], block.position, atol=3.0)  # the camera's view of the cube
    assert abs((state[3] - block.yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4) < np.radians(3) and state[4] == 1.0
    assert not state[5:5 * MAX_BLOCKS].any()  # empty slots
    assert state[5 * MAX_BLOCKS] == 50.0  # the goal vector
    assert state[5 * MAX_BLOCKS + 1] == 1.0 and state[5 * MAX_BLOCKS + 2] == 0.0  # seen, not held
    truth = info["truth_state"]  # the simulator's truth, outside the observation
    assert truth.shape == (5 * MAX_BLOCKS + 1,)
    np.testing.assert_allclose(truth[:5], [*block.position, block.yaw, 1.0], atol=1e-3)
    assert not truth[5:5 * MAX_BLOCKS].any() and truth[-1] == 50.0
    a = env.action_space
    assert a.shape == (6,) and a.dtype == np.float32
    np.testing.assert_allclose(a.low, [*u.world.robot.joint_lower, 0.0], atol=1e-6)
    np.testing.assert_allclose(a.high, [*u.world.robot.joint_upper, 1.0], atol=1e-6)
    assert u.metadata["render_fps"] == 30


def test_reset_pose_and_episode(env):
    u = env.unwrapped
    obs, _ = env.reset(seed=11)
    np.testing.assert_allclose(obs["agent_pos"][:5], u.world.robot.sleep_pose, atol=1e-6)
    assert obs["agent_pos"][5] == pytest.approx(1.0, abs=1e-3)  # gripper open
    expected = u.task.sample_episode(np.random.default_rng(11))
    assert u.episode.layout == expected.layout and u.episode.goal == expected.goal and u.episode.seed == 11
    assert isinstance(u.task, ReachTask) and u.world.layout == u.episode.layout


def test_same_seed_same_episode_and_images(env):
    other = gym.make(REACH)
    try:
        actions = [env.action_space.low + (env.action_space.high - env.action_space.low) * f for f in (0.4, 0.6)]
        runs = []
        for e in (env, other, env):
            obs, _ = e.reset(seed=7)
            seq = [obs]
            for a in actions:
                seq.append(e.step(a)[0])
            runs.append(seq)
        for seq in runs[1:]:
            for o1, o2 in zip(runs[0], seq, strict=True):
                assert np.array_equal(o1["pixels"]["overhead"], o2["pixels"]["overhead"])
                assert np.array_equal(o1["agent_pos"], o2["agent_pos"])
                assert np.array_equal(o1["environment_state"], o2["environment_state"])
        assert not np.array_equal(env.reset(seed=8)[0]["environment_state"], runs[0][0]["environment_state"])
    finally:
        other.close()


@pytest.mark.parametrize("hz, steps", [(10, 10), (30, 30)])
def test_time_limit(hz, steps):
    e = gym.make(REACH, control_hz=hz)
    try:
        assert e.get_wrapper_attr("_max_episode_steps") == steps == e.unwrapped.max_episode_steps
        assert e.unwrapped.metadata["render_fps"] == hz
        e.reset(seed=0)
        hold = e.unwrapped.world.robot.sleep_pose.tolist() + [1.0]
        for i in range(1, steps + 1):
            _, _, terminated, truncated, _ = e.step(np.array(hold, np.float32))
            assert not terminated and truncated == (i == steps)
        assert e.unwrapped.world.time == pytest.approx(steps / hz, abs=0.0011)  # 1 s on the 1/hz grid
    finally:
        e.close()


def test_render_and_info(env):
    obs, info = env.reset(seed=3)
    assert np.array_equal(env.render(), obs["pixels"]["overhead"])
    assert set(info) == {"is_success", "score", "reason", "task", "truth_state"}
    assert info["task"] == env.unwrapped.task_description == f"lift the {env.unwrapped.episode.goal['colour']} block"
    assert info["is_success"] is False and info["reason"] == "block not lifted"
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.array_equal(env.render(), obs["pixels"]["overhead"])
    assert isinstance(reward, float) and reward == pytest.approx(info["score"] - 0.0)
    assert set(info) == {"is_success", "score", "reason", "task", "truth_state"}


def test_terminated_on_success():
    e = gym.make(INSTANT, reward="score", render_mode=None)
    try:
        obs, info = e.reset(seed=0)
        assert info["is_success"] and info["truth_state"].shape == (5 * MAX_BLOCKS,)  # no goal vector
        assert obs["environment_state"].shape == (e.unwrapped.state_size,)
        assert e.render() is None
        _, reward, terminated, truncated, info = e.step(e.unwrapped.world.robot.sleep_pose.tolist() + [1.0])
        assert terminated and not truncated and info["is_success"] and info["reason"] == "" and reward == 1.0
    finally:
        e.close()


def test_include_depth_and_resolution():
    e = gym.make(REACH, include_depth=True, obs_width=160, obs_height=90)
    try:
        obs, _ = e.reset(seed=0)
        assert obs in e.observation_space
        assert obs["pixels"]["overhead"].shape == (90, 160, 3)
        depth = obs["depth"]["overhead"]
        assert depth.shape == (90, 160, 1) and depth.dtype == np.uint16
        assert 500 < np.median(depth) < 2000  # mm, camera above the board
    finally:
        e.close()


def test_bad_arguments_give_clear_errors(env):
    with pytest.raises(TypeError, match="bogus"):
        gym.make(REACH, bogus=1)
    with pytest.raises(TaskError, match="level must be one of"):
        make_env(ReachTask, level=7)
    with pytest.raises(ValueError, match="aspect ratio"):
        RX200Env(ReachTask, obs_width=320, obs_height=320)
    with pytest.raises(ValueError, match="control_hz"):
        RX200Env(ReachTask, control_hz=0)
    with pytest.raises(ValueError, match="reward"):
        RX200Env(ReachTask, reward="sparse")
    with pytest.raises(TaskError, match="nope"):
        RX200Env("nope")
    with pytest.raises(KeyError, match="unknown rx200 task"):
        env_id("nope")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="6 finite values"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="6 finite values"):
        env.step([np.nan] * 6)


def test_out_of_range_actions_are_clipped(env):
    env.reset(seed=0)
    env.step(np.full(6, 10.0))
    w = env.unwrapped.world
    np.testing.assert_allclose(w.joint_targets(), w.robot.joint_upper)
    assert w.gripper_command() == 1.0


def test_episode_option_replays_an_episode(env):
    first, first_info = env.reset(seed=5)
    ep = env.unwrapped.episode
    env.reset(seed=6)
    obs, info = env.reset(options={"episode": ep})
    assert env.unwrapped.episode is ep
    np.testing.assert_allclose(info["truth_state"], first_info["truth_state"], atol=1e-4)
    # the camera's depth noise is drawn anew (no seed given): the perceived state agrees to the detector's noise
    np.testing.assert_allclose(obs["environment_state"], first["environment_state"], atol=2.0)


def test_block_overflow_is_a_clear_error():
    e = RX200Env(ReachTask, max_blocks=1)
    try:
        e.reset(seed=0)
        ep = e.episode
        two = ep.layout.of([*ep.layout.blocks, dataclasses.replace(ep.layout.blocks[0], x=-200.0, y=350.0)])
        with pytest.raises(TaskError, match="max_blocks=1"):
            e.reset(options={"episode": dataclasses.replace(ep, layout=two)})
    finally:
        e.close()


@pytest.mark.parametrize("level", [1, 2, 3])
def test_registry_layouts_fit_the_default_block_slots(level):
    from rx200_learn.envs.rx200_env import goal_vector, resolve_task

    for name in registry_tasks():
        task = resolve_task(name, level)
        sizes = set()
        for seed in range(20):
            ep = task.sample_episode(np.random.default_rng(seed))
            assert len(ep.layout.blocks) <= MAX_BLOCKS, (name, level, seed)
            sizes.add(goal_vector(task, ep).shape)
        assert len(sizes) == 1, (name, sizes)


@pytest.mark.parametrize("name", sorted(TASK_ENV_NAMES))
def test_every_registry_env_resets_and_steps(name):
    e = gym.make(env_id(name), obs_width=160, obs_height=90)
    try:
        obs, info = e.reset(seed=0)
        assert obs in e.observation_space and info["task"]
        assert e.get_wrapper_attr("_max_episode_steps") == math.ceil(e.unwrapped.task.max_episode_seconds * 30)
        obs, *_ = e.step(np.append(e.unwrapped.world.robot.sleep_pose, 1.0))
        assert obs in e.observation_space
    finally:
        e.close()


def test_render_pixels_false_skips_the_observation_render_but_render_still_works():
    import gymnasium as gym


    env = gym.make("rx200_learn/ClickToGrab-v0", render_pixels=False, obs_width=64, obs_height=36)
    try:
        obs, _ = env.reset(seed=3)
        assert obs["pixels"]["overhead"].shape == (36, 64, 3)
        assert not obs["pixels"]["overhead"].any()
        assert env.render().any()  # render() draws the scene on demand
        assert env.observation_space.contains(obs)
    finally:
        env.close()

"""Tool features (rx200_learn.envs.tool_state): the tool point is forward kinematics, each present block's offset is
its centre minus the tool point, absent slots are zero, each goal point's offset is its xy minus the tool's; the env
appends the same numbers when asked to."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rx200_learn  # noqa: F401  (registers the gym ids)
from rx200_learn.envs.registration import env_id
from rx200_learn.envs.tool_state import NEAR_FIELD_MM, tool_state, tool_state_names, tool_state_size
from rx200_learn.errors import ConfigError
from rx200_learn.kinematics import default_model, forward

JOINTS = st.lists(st.floats(-1.5, 1.5), min_size=5, max_size=5)


def _state(blocks: list[tuple[float, float, float] | None], goal: int = 4) -> np.ndarray:
    s = np.zeros(5 * len(blocks) + goal, np.float32)
    for i, b in enumerate(blocks):
        if b is not None:
            s[5 * i:5 * i + 5] = (*b, 0.3, 1.0)
    s[5 * len(blocks):] = np.arange(goal) * 10.0 + 100.0  # goal points (100, 110), (120, 130), ...
    return s


@settings(max_examples=30, deadline=None)
@given(JOINTS, st.floats(-300, 300), st.floats(50, 400), st.floats(0, 100))
def test_tool_point_is_forward_kinematics_and_offsets_are_differences(q, x, y, z):
    s = _state([(x, y, z), None, (0.0, 200.0, 12.5)])
    f = tool_state(np.array([*q, 0.7]), s, max_blocks=3)
    tip = forward(np.array(q), default_model())[:3, 3]
    assert f.shape == (tool_state_size(3, 4),) == (16,) and f.dtype == np.float32
    np.testing.assert_allclose(f[:3], tip, atol=1e-3)
    np.testing.assert_allclose(f[3:6], np.array([x, y, z]) - tip, atol=1e-3)
    assert np.all(f[6:9] == 0)  # no block in slot 1
    np.testing.assert_allclose(f[9:12], np.array([0.0, 200.0, 12.5]) - tip, atol=1e-3)
    np.testing.assert_allclose(f[12:], np.array([100.0, 110.0, 120.0, 130.0]) - np.tile(tip[:2], 2), atol=1e-3)


@settings(max_examples=30, deadline=None)
@given(JOINTS, st.floats(-300, 300), st.floats(50, 400), st.floats(0, 100))
def test_near_field_group_is_tanh_of_the_offsets_and_of_each_goal_relative_to_each_block(q, x, y, z):
    s = _state([(x, y, z), None, (0.0, 200.0, 12.5)])
    plain = tool_state(np.array(q), s, max_blocks=3)
    f = tool_state(np.array(q), s, max_blocks=3, near_field=True)
    assert f.shape == (tool_state_size(3, 4, True),) == (41,) and f.dtype == np.float32
    np.testing.assert_array_equal(f[:16], plain)
    np.testing.assert_allclose(f[16:29], np.tanh(plain[3:] / NEAR_FIELD_MM), atol=1e-6)
    to_goal = f[29:].reshape(3, 2, 2)  # (block, goal point, xy)
    points = np.array([[100.0, 110.0], [120.0, 130.0]])
    np.testing.assert_allclose(to_goal[0], np.tanh((points - [x, y]) / NEAR_FIELD_MM), atol=1e-6)
    assert np.all(to_goal[1] == 0)  # no block in slot 1
    np.testing.assert_allclose(to_goal[2], np.tanh((points - [0.0, 200.0]) / NEAR_FIELD_MM), atol=1e-6)
    assert np.all(np.abs(f[16:]) <= 1)


def test_batches_match_rows_and_shapes_are_checked():
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, (7, 6))
    s = np.stack([_state([tuple(rng.uniform(0, 200, 3)), None]) for _ in range(7)])
    batch = tool_state(q, s, 2)
    assert batch.shape == (7, 13)
    for i in range(7):
        np.testing.assert_array_equal(batch[i], tool_state(q[i], s[i], 2))
    with pytest.raises(ValueError, match="same leading shape"):
        tool_state(q[:3], s, 2)
    with pytest.raises(ValueError, match=">= 5"):
        tool_state(q[:, :4], s, 2)
    with pytest.raises(ValueError, match=">= 15"):
        tool_state(q, s[:, :14], 3)
    with pytest.raises(ValueError, match="even"):
        tool_state(q, s[:, :13], 2)  # 3 goal values are not xy points


@given(st.integers(1, 64), st.integers(0, 12).map(lambda n: 2 * n))
def test_names_and_size_agree(max_blocks, goal):
    assert len(tool_state_names(max_blocks, goal)) == tool_state_size(max_blocks, goal) == 3 + 3 * max_blocks + goal
    near = tool_state_names(max_blocks, goal, near_field=True)
    assert len(near) == tool_state_size(max_blocks, goal, True) == 3 + 2 * (3 * max_blocks + goal) + max_blocks * goal
    assert near[:3 + 3 * max_blocks + goal] == tool_state_names(max_blocks, goal) and len(set(near)) == len(near)
    with pytest.raises(ValueError, match="even"):
        tool_state_size(max_blocks, goal + 1)


def test_env_appends_the_tool_features_after_the_goal():
    plain = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth")
    tool = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth", tool_state=True)
    try:
        n, m = plain.unwrapped.state_size, plain.unwrapped.max_blocks
        g = plain.unwrapped.goal_size
        assert tool.observation_space["environment_state"].shape == (n + tool_state_size(m, g),)
        a, _ = plain.reset(seed=4)
        b, _ = tool.reset(seed=4)
        action = a["agent_pos"] + np.array([0.1, -0.2, 0.1, 0.0, 0.0, 0.0], np.float32)
        for _ in range(5):
            a, *_ = plain.step(action)
            b, *_ = tool.step(action)
        np.testing.assert_array_equal(b["environment_state"][:n], a["environment_state"])
        np.testing.assert_array_equal(b["environment_state"][n:],
                                      tool_state(b["agent_pos"], b["environment_state"][:n], m))
        assert tool.observation_space.contains(b)
        # the cube is where the tool features say: its world position minus the tool point
        cube = tool.unwrapped.world.block_states()[0].position
        tip = forward(b["agent_pos"][:5].astype(float), default_model())[:3, 3]
        np.testing.assert_allclose(b["environment_state"][n + 3:n + 6], cube - tip, atol=1e-2)
        place = tool.unwrapped.episode.goal["place_xy"]  # click_to_grab's goal: [pick xy, place xy]
        np.testing.assert_allclose(b["environment_state"][-2:], np.asarray(place) - tip[:2], atol=1e-2)
    finally:
        plain.close()
        tool.close()


def test_env_appends_the_near_field_group_only_with_the_tool_features():
    with pytest.raises(ValueError, match="tool_state=True"):
        gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth", near_field=True)
    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state="truth", tool_state=True,
                   near_field=True)
    try:
        n, m, g = env.unwrapped.state_size, env.unwrapped.max_blocks, env.unwrapped.goal_size
        plain = n - tool_state_size(m, g, True)
        assert env.observation_space["environment_state"].shape == (n,)
        ob, _ = env.reset(seed=4)
        np.testing.assert_array_equal(ob["environment_state"][plain:],
                                      tool_state(ob["agent_pos"], ob["environment_state"][:plain], m, True))
        assert env.observation_space.contains(ob)
    finally:
        env.close()


def test_lerobot_env_config_carries_the_option():
    from rx200_learn.envs.lerobot_config import RX200EnvConfig

    plain = RX200EnvConfig(task="click_to_grab", env_state="truth")
    cfg = RX200EnvConfig(task="click_to_grab", env_state="truth", tool_state=True)
    extra = tool_state_size(cfg.max_blocks, 4)
    assert cfg.features["environment_state"].shape[0] == plain.features["environment_state"].shape[0] + extra
    assert cfg.gym_kwargs["tool_state"] is True and plain.gym_kwargs["tool_state"] is False
    names = cfg.dataset_features()["observation.environment_state"]["names"]
    assert len(names) == cfg.features["environment_state"].shape[0] and names[-extra:] == tool_state_names(16, 4)
    near = RX200EnvConfig(task="click_to_grab", env_state="truth", tool_state=True, near_field=True)
    assert near.gym_kwargs["near_field"] is True and cfg.gym_kwargs["near_field"] is False
    assert near.features["environment_state"].shape[0] == plain.features["environment_state"].shape[0] + \
        tool_state_size(16, 4, near_field=True)
    with pytest.raises(ConfigError, match="tool_state=true"):
        RX200EnvConfig(task="click_to_grab", env_state="truth", near_field=True)

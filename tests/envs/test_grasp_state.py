"""Grasp-pose features (rx200_learn.envs.grasp_state): each present block slot's five joints are the planner's
straight-down solution at its centre with the roll that aligns the jaws with its faces (forward kinematics gives
the point back), each goal point's at GOAL_POINT_Z_MM; absent slots and points out of reach are zeros; the env,
the real backend's layout and the LeRobot env config append the same group when asked to."""

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import rx200_learn  # noqa: F401  (registers the gym ids)
from rx200_learn.envs.grasp_state import GOAL_POINT_Z_MM, grasp_state, grasp_state_names, grasp_state_size
from rx200_learn.envs.registration import env_id
from rx200_learn.envs.state_layout import environment_state_names
from rx200_learn.errors import ConfigError, UnreachableError
from rx200_learn.kinematics import default_model, forward
from rx200_learn.kinematics.fk import tool_pitch
from rx200_learn.kinematics.ik import inverse, top_down_roll
from rx200_learn.kinematics.pick_place import solve_down


def _state(blocks, goal=(100.0, 250.0, -150.0, 200.0)) -> np.ndarray:
    """Block slots [x, y, z, yaw, present] (None: empty) then the goal's xy points."""
    s = np.zeros(5 * len(blocks) + len(goal), np.float32)
    for i, b in enumerate(blocks):
        if b is not None:
            s[5 * i:5 * i + 5] = (*b, 1.0)
    s[5 * len(blocks):] = goal
    return s


@settings(max_examples=40, deadline=None)
@given(st.floats(-300, 300), st.floats(-150, 350), st.floats(10, 60), st.floats(-0.78, 0.78))  # yaw inside the fold
def test_a_block_slot_holds_the_planners_straight_down_grasp_at_its_centre(x, y, z, yaw):
    roll = top_down_roll((x, y), yaw)
    try:
        inverse([x, y, z], -math.pi / 2, roll)
    except UnreachableError:
        assume(False)  # the straight-down case; the tilted fallback below
    f = grasp_state(_state([(x, y, z, yaw), None]), max_blocks=2)
    assert f.shape == (grasp_state_size(2, 4),) == (20,) and f.dtype == np.float32
    q = f[:5].astype(float)
    expected = solve_down(x, y, z, roll)
    np.testing.assert_allclose(q, expected, atol=1e-5)
    T = forward(q, default_model())
    np.testing.assert_allclose(T[:3, 3], [x, y, z], atol=0.05)  # mm (float32 joints)
    assert tool_pitch(T) == pytest.approx(-math.pi / 2, abs=1e-4)  # the tool points straight down
    assert np.all(f[5:10] == 0)  # the empty slot


def test_a_point_far_out_gets_the_steepest_reachable_tilt():
    x, y, z = 0.0, 400.0, 19.0
    with pytest.raises(UnreachableError):
        inverse([x, y, z], -math.pi / 2, 0.0)
    f = grasp_state(_state([(x, y, z, 0.0)]), max_blocks=1)
    T = forward(f[:5].astype(float), default_model())
    np.testing.assert_allclose(T[:3, 3], [x, y, z], atol=0.05)
    assert -math.pi / 2 < tool_pitch(T) < 0


def test_goal_points_at_a_cubes_centre_height_and_zeros_out_of_reach():
    f = grasp_state(_state([None], goal=(100.0, 250.0, 2000.0, 0.0)), max_blocks=1)
    assert np.all(f[:5] == 0)
    T = forward(f[5:10].astype(float), default_model())
    np.testing.assert_allclose(T[:3, 3], [100.0, 250.0, GOAL_POINT_Z_MM], atol=0.05)
    assert np.all(f[10:15] == 0)  # 2 m away: nothing reaches


def test_batches_give_the_rows_results_and_names_match_the_size():
    rows = np.stack([_state([(200.0, 150.0, 19.0, 0.2), None, (-250.0, -80.0, 19.0, -0.1)]),
                     _state([None, (0.0, 300.0, 50.0, 0.0), None])])
    batch = grasp_state(rows[None], max_blocks=3)
    assert batch.shape == (1, 2, grasp_state_size(3, 4))
    for i, r in enumerate(rows):
        np.testing.assert_array_equal(batch[0, i], grasp_state(r, max_blocks=3))
    names = grasp_state_names(3, 4)
    assert len(names) == grasp_state_size(3, 4) and names[0] == "grasp.block0.waist"
    assert names[-1] == "grasp.goal_point1.wrist_rotate"
    with pytest.raises(ValueError, match="even-length goal"):
        grasp_state(np.zeros(16), max_blocks=3)


def test_a_cube_behind_the_base_gets_the_wrapped_waist_and_roll():
    """Beside and behind the base (the region the learned policy missed): waist = atan2(-x, y) past 90 deg and the
    roll folded into [-45, 45) deg, as the expert grasps there."""
    f = grasp_state(_state([(-208.0, -85.0, 19.0, 0.0)]), max_blocks=1)
    assert f[0] == pytest.approx(math.atan2(208.0, -85.0), abs=1e-5)
    assert f[4] == pytest.approx(math.atan2(208.0, -85.0) - math.pi / 2, abs=1e-5)


@pytest.mark.parametrize("env_state", ["perceived", "truth"])
def test_env_appends_the_group_last(env_state):
    plain = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state=env_state)
    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False, env_state=env_state, grasp_state=True)
    try:
        n, m, g = plain.unwrapped.state_size, env.unwrapped.max_blocks, env.unwrapped.goal_size
        assert env.unwrapped.state_size == n + grasp_state_size(m, g)
        assert env.observation_space["environment_state"].shape == (n + grasp_state_size(m, g),)
        a, _ = plain.reset(seed=3)
        b, _ = env.reset(seed=3)
        np.testing.assert_array_equal(b["environment_state"][:n], a["environment_state"])
        np.testing.assert_array_equal(b["environment_state"][n:],
                                      grasp_state(a["environment_state"][:5 * m + g], m))
        cube = env.unwrapped.world.block_states()[0].position
        tip = forward(b["environment_state"][n:n + 5].astype(float), default_model())[:3, 3]
        assert np.linalg.norm(tip - cube) < 3.0  # mm: the grasp pose of the cube as seen (perceived: ~0.4 mm off)
        assert env.observation_space.contains(b)
        names = environment_state_names(m, g, env_state, env.unwrapped.tool_state, False, True)
        assert len(names) == env.unwrapped.state_size and names[n] == "grasp.block0.waist"
    finally:
        plain.close()
        env.close()
    with pytest.raises(ValueError, match="grasp_state must be True or False"):
        gym.make(env_id("click_to_grab"), level=1, render_pixels=False, grasp_state="yes")


def test_lerobot_env_config_carries_the_option():
    from rx200_learn.envs.lerobot_config import RX200EnvConfig

    plain = RX200EnvConfig(task="click_to_grab")
    cfg = RX200EnvConfig(task="click_to_grab", grasp_state=True)
    extra = grasp_state_size(cfg.max_blocks, 4)
    assert cfg.features["environment_state"].shape[0] == plain.features["environment_state"].shape[0] + extra
    assert cfg.gym_kwargs["grasp_state"] is True and plain.gym_kwargs["grasp_state"] is False
    with pytest.raises(ConfigError, match="env.grasp_state must be true or false"):
        RX200EnvConfig(task="click_to_grab", grasp_state="maybe")

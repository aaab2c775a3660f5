"""Move-end labels (rx200-train --action_labels=move_end): each frame labelled with the joint targets where its move
comes to rest; executed open loop, such labels still solve the expert's episode (the servos' profile moves the arm)."""

import numpy as np
import pytest

from rx200_learn.training.labels import REST_RAD_PER_FRAME, move_end_actions


def _two_moves() -> np.ndarray:
    """10 frames: a move of joint 0 to 1.0 rad (rest at frame 4), a move of joint 1 to -0.5 (rest at frame 9),
    the gripper closing at frame 6."""
    a = np.zeros((10, 6))
    a[:5, 0] = [0.2, 0.5, 0.8, 1.0, 1.0]
    a[5:, 0] = 1.0
    a[5:, 1] = [-0.1, -0.3, -0.45, -0.5, -0.5]
    a[:, 5] = [1, 1, 1, 1, 1, 1, 0, 0, 0, 0]
    return a


def test_each_frame_gets_the_end_of_its_move_and_the_gripper_is_kept():
    a = _two_moves()
    out = move_end_actions(a)
    np.testing.assert_array_equal(out[:4, :5], np.tile(a[3, :5], (4, 1)))  # frame 3 -> 4 moves 0: at rest
    np.testing.assert_array_equal(out[4:, :5], np.tile(a[8, :5], (6, 1)))
    np.testing.assert_array_equal(out[:, 5], a[:, 5])
    assert out is not a and a[0, 0] == 0.2  # the input is not changed


def test_rest_is_a_step_below_the_threshold_and_the_last_frame_ends_every_move():
    a = np.zeros((4, 6))
    a[:, 2] = [0.0, REST_RAD_PER_FRAME * 0.9, REST_RAD_PER_FRAME * 5, REST_RAD_PER_FRAME * 9]
    out = move_end_actions(a)
    assert out[0, 2] == a[0, 2]  # moves less than the threshold to frame 1: at rest already
    assert out[1, 2] == out[2, 2] == out[3, 2] == a[3, 2]  # still moving: the episode's last frame ends the move
    one = move_end_actions(a[:1])
    np.testing.assert_array_equal(one, a[:1])


@pytest.mark.parametrize("shape", [(5,), (3, 5), (0, 6)])
def test_bad_shapes_are_refused(shape):
    with pytest.raises(ValueError, match=r"\(T, 6\)"):
        move_end_actions(np.zeros(shape))


def test_the_experts_move_ends_solve_its_episode_open_loop():
    """The expert's click_to_grab episode, its actions relabelled with move ends and replayed open loop from the
    same seed: the arm still grasps the cube and puts it at the point (what a policy predicting move ends relies
    on: the servos' set-point profile, not the expert's trajectory, moves the arm between waypoints)."""
    import gymnasium as gym

    from rx200_learn.envs.registration import env_id
    from scripted_experts.runner import run_episode

    env = gym.make(env_id("click_to_grab"), level=1, render_pixels=False)
    try:
        actions = []
        rec = run_episode(env, 7, on_step=lambda obs, a, info: actions.append(a))
        assert rec.success
        labels = move_end_actions(np.array(actions))
        assert len({tuple(r) for r in labels[:, :5].round(6)}) < len(labels) // 5  # waypoints, not a trajectory
        env.reset(seed=7)
        solved = False
        for t in range(len(labels) + 30):  # then hold the last target for 1 s
            *_, info = env.step(labels[min(t, len(labels) - 1)].astype(np.float32))
            solved = solved or bool(info["is_success"])
        assert solved, info["reason"]
    finally:
        env.close()

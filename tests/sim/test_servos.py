"""Servo and gripper behaviour: position tracking, velocity limits, the normalised gripper command."""

import numpy as np
import pytest

from rx200_learn.kinematics import default_model, plan_fast
from rx200_learn.sim.layout import Layout

M = default_model()


def test_holds_poses_against_gravity(world):
    for q in (M.sleep_pose, np.zeros(5), np.array([0.5, 0.6, -0.3, 1.0, 0.2])):
        world.reset(Layout(), q0=q)
        world.step(1.0)
        assert np.max(np.abs(world.joint_positions() - q)) < 2e-3  # rad


def test_targets_are_reached_and_velocity_limits_respected(world):
    world.reset(Layout())
    goal = np.array([1.2, 0.5, -0.4, 1.0, 1.5])
    world.set_joint_targets(goal)
    peak = np.zeros(5)
    for _ in range(300):
        world.step(0.01)
        peak = np.maximum(peak, np.abs(world.joint_velocities()))
    assert np.max(np.abs(world.joint_positions() - goal)) < 2e-3
    assert np.all(peak <= M.velocity_limits * 1.1), peak  # servo transients overshoot a few per cent


def test_fast_profile_is_tracked_closely(world):
    world.reset(Layout())
    goal = np.array([-1.0, 0.3, 0.2, 0.9, -0.8])
    traj = plan_fast([M.sleep_pose, goal])
    _, qs = traj.sample(100.0)
    err = 0.0
    for q in qs[1:]:
        world.set_joint_targets(q)
        world.step(0.01)
        err = max(err, float(np.max(np.abs(world.joint_positions() - q))))
    assert err < 0.02  # rad of lag while moving at the limits


@pytest.mark.parametrize("command, gap", [(1.0, 56.0), (0.5, 34.0), (0.0, 12.0)])
def test_gripper_command_sets_the_jaw_gap(world, command, gap):
    world.reset(Layout(), gripper=1.0)
    world.set_gripper(command)
    world.step(0.8)
    assert world.gripper_gap() == pytest.approx(gap, abs=0.3)
    assert world.gripper_position() == pytest.approx(command, abs=0.01)


def test_bad_commands_are_rejected(world):
    with pytest.raises(ValueError, match="5 finite"):
        world.set_joint_targets([0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        world.set_gripper(float("nan"))
    with pytest.raises(ValueError, match="inside the limits"):
        world.reset(Layout(), q0=np.array([0, 3.0, 0, 0, 0]))

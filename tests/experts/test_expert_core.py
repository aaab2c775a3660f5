"""The expert's machinery on the camera path: calibrate, detect, pick with verification, place at the measured
height; stacking four blocks of both sizes and recovering when a block is taken away mid-episode."""

import math

import numpy as np
import pytest

from rx200_learn.sim import BlockSpec, Layout, PlacedBlock, SimWorld
from scripted_experts import CameraPerception, OraclePerception, PickPlace, ScriptedExpert, SimCamera


class StackOn:
    """Test strategy: stack every cube on one spot, large ones first."""

    def __init__(self, xy):
        self.xy = xy

    def next_move(self, blocks, expert):
        todo = [b for b in blocks if math.hypot(b.position[0] - self.xy[0], b.position[1] - self.xy[1]) > 15]
        todo.sort(key=lambda b: (b.size != "large", b.position[0]))
        return PickPlace(todo[0], self.xy) if todo else None


def run(world, expert, limit_s=120.0, on_step=None):
    expert.reset(0)
    while not expert.done and world.time < limit_s:
        obs = {"agent_pos": np.concatenate([world.joint_positions(), [world.gripper_position()]])}
        a = expert.select_action(obs)
        assert a.shape == (6,) and a.dtype == np.float32
        world.set_joint_targets(a[:5])
        world.set_gripper(float(a[5]))
        world.step(1 / 30)
        if on_step:
            on_step()


LAYOUT = Layout.of([
    PlacedBlock(BlockSpec("cube", "large", "red"), -200, 200, yaw=0.3),
    PlacedBlock(BlockSpec("cube", "large", "blue"), 200, 250, yaw=-0.5),
    PlacedBlock(BlockSpec("cube", "small", "green"), -100, 320, yaw=0.7),
    PlacedBlock(BlockSpec("cube", "small", "yellow"), 150, 150),
])


@pytest.fixture(scope="module")
def world():
    w = SimWorld()
    yield w
    w.close()


@pytest.mark.parametrize("oracle", [False, True])
def test_stacks_four_blocks_through_the_camera(world, oracle):
    world.reset(LAYOUT, seed=0)
    perception = OraclePerception(world, world.board) if oracle else CameraPerception(SimCamera(world), world.board)
    expert = ScriptedExpert(StackOn((0.0, 250.0)), perception)
    run(world, expert)
    assert expert.done and expert.failures == 0 and expert.moves == 4
    states = world.block_states()
    order = sorted(states, key=lambda s: s.position[2])
    expected_z = [19.0, 57.0, 88.5, 113.5]  # large, large, small, small
    for s, z in zip(order, expected_z, strict=True):
        assert math.hypot(s.position[0], s.position[1] - 250) < 3.0
        assert abs(s.position[2] - z) < 1.5
        assert s.tilt < math.radians(3)
    assert world.time < 60.0


def test_a_missed_grasp_is_detected_and_retried(world):
    """Take the block away (teleporting it out of reach of the fingers) just before the grasp closes: the
    expert must notice the empty gripper from the finger opening and go on with the next look."""
    layout = Layout.of([PlacedBlock(BlockSpec("cube", "large", "red"), -150, 250)])
    world.reset(layout, seed=1)
    expert = ScriptedExpert(StackOn((150.0, 250.0)), CameraPerception(SimCamera(world), world.board))
    moved = []

    def sabotage():
        # the first time the fingers start closing, slide the block 60 mm away (a test-only intervention)
        if not moved and expert._grip == 0.0:
            slot = world._active[0]
            world._set_free_pose(slot, np.array([-150.0, 310.0, 19.0]), 0.0)
            moved.append(world.time)

    run(world, expert, on_step=sabotage)
    assert moved and expert.failures == 1 and expert.moves == 1
    s = world.block_states()[0]
    assert math.hypot(s.position[0] - 150, s.position[1] - 250) < 3.0


def test_surface_height_of_a_tall_stack_seen_obliquely(world):
    """A 5-high small stack at the far tag: the ray through the board point meets the stack's side first; the
    measured top must still be the top (pressing a stack down by the difference topples it)."""
    blocks = [PlacedBlock(BlockSpec("cube", "small", c), -250, -25, 25.0 * k)
              for k, c in enumerate(["red", "orange", "yellow", "green", "blue"])]
    world.reset(Layout.of(blocks), seed=2)
    perception = CameraPerception(SimCamera(world), world.board)
    _, depth = perception.look()
    assert perception.surface_height(depth, -250.0, -25.0) == pytest.approx(125.0, abs=3.0)

"""The goal's cubes first (rx200_learn.envs.goal_cubes): which slots the view keeps, frame by frame."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rx200_learn.envs.goal_cubes import GoalCubesFirst, GoalCubesLayout, goal_cube_slots, goal_cubes_first
from rx200_learn.envs.state_layout import environment_state_names
from rx200_learn.envs.tool_state import tool_state
from rx200_learn.errors import ConfigError
from rx200_learn.schema import ENV_STATE_KEY

B = 16
LAYOUT = GoalCubesLayout(B, 4)
PICK, PLACE = (150.0, 250.0), (-120.0, 200.0)
JOINTS = np.array([0.3, -0.2, 0.4, 0.9, 0.1, 0.5], np.float32)


def _state(cubes: dict[int, tuple], held: int | None = None) -> np.ndarray:
    """A perceived environment_state with cubes {slot: (x, y, z)}, the goal [PICK, PLACE], the tool features."""
    slots, status = np.zeros((B, 5), np.float32), np.zeros((B, 3), np.float32)
    for i, (x, y, z) in cubes.items():
        slots[i] = (x, y, z, 0.0, 1.0)
        status[i] = (1.0, float(i == held), 1.0)
    base = np.concatenate([slots.ravel(), [*PICK, *PLACE]]).astype(np.float32)
    return np.concatenate([base, status.ravel(), tool_state(JOINTS, base, B)]).astype(np.float32)


def _slots(state):
    return state[:5 * B].reshape(B, 5)


def test_the_layout_of_the_perceived_state_and_refusals():
    names = environment_state_names(B, 4, "perceived", tool_state=True)
    assert GoalCubesLayout.from_names(names) == LAYOUT and LAYOUT.size == len(names) == 187
    assert GoalCubesLayout.from_names(environment_state_names(B, 4, "truth")) == GoalCubesLayout(B, 4, False, False)
    with pytest.raises(ConfigError, match="pick and a place point"):
        GoalCubesLayout.from_names(environment_state_names(B, 2, "perceived", tool_state=True))
    with pytest.raises(ConfigError, match="near-field"):
        GoalCubesLayout.from_names(environment_state_names(B, 4, "perceived", tool_state=True, near_field=True))


def test_before_the_grasp_the_pick_cube_and_the_stacks_top():
    s = _state({0: (-121.0, 201.0, 19.0), 1: (-120.0, 200.0, 57.0), 2: (40.0, 300.0, 19.0), 5: (151.0, 249.0, 19.0)})
    assert goal_cube_slots(_slots(s), s[5 * B:5 * B + 4], None) == (5, 1)
    out = goal_cubes_first(s, LAYOUT)
    np.testing.assert_array_equal(_slots(out)[:2], _slots(s)[[5, 1]])
    assert not _slots(out)[2:].any()
    # every feature is that of the view's own slots (the tool offsets recomputed from them agree)
    base = out[:5 * B + 4]
    np.testing.assert_allclose(out[5 * B + 4 + 3 * B:], tool_state(JOINTS, base, B), atol=1e-4)
    np.testing.assert_array_equal(goal_cubes_first(out, LAYOUT), out)  # applied twice: the same


def test_carried_and_put_down_the_cube_stays_in_slot_0():
    carried = _state({0: (-121.0, 201.0, 19.0), 3: (0.0, 230.0, 120.0)}, held=3)
    assert goal_cube_slots(_slots(carried), carried[5 * B:5 * B + 4], carried[5 * B + 4:5 * B + 4 + 3 * B]
                           .reshape(B, 3)[:, 1]) == (3, 0)
    placed = _state({0: (-121.0, 201.0, 19.0), 3: (-120.0, 200.0, 57.0)})  # on the support, let go
    np.testing.assert_array_equal(_slots(goal_cubes_first(placed, LAYOUT))[:2], _slots(placed)[[3, 0]])
    alone = _state({4: (-119.0, 199.0, 19.0)})  # click_to_grab: put on the board, nothing under it
    out = goal_cubes_first(alone, LAYOUT)
    np.testing.assert_array_equal(_slots(out)[0], _slots(alone)[4])
    assert not _slots(out)[1:].any()


def test_the_processor_step_rewrites_each_batch_row():
    rows = np.stack([_state({2: (151.0, 249.0, 19.0), 6: (-120.0, 200.0, 19.0)}),
                     _state({0: (-121.0, 201.0, 19.0), 3: (0.0, 230.0, 120.0)}, held=3)])
    step = GoalCubesFirst(**GoalCubesFirst(B, 4).get_config())
    out = step.observation({ENV_STATE_KEY: torch.as_tensor(rows), "observation.state": torch.zeros(2, 6)})
    np.testing.assert_array_equal(out[ENV_STATE_KEY].numpy(), goal_cubes_first(rows, LAYOUT))
    assert out["observation.state"].shape == (2, 6)

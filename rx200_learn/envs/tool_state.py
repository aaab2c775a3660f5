"""Tool-relative features appended to ``environment_state`` (env option ``tool_state=True``, training input group
``tool``): the tool point by forward kinematics of the measured joints, every block's centre relative to it, and
every goal point relative to it (a task's goal vector is a flat list of xy points, mm):

    [tool.x, tool.y, tool.z,  block0.dx, block0.dy, block0.dz, ..., block{B-1}.dz,  goal_point0.dx, goal_point0.dy, ...]

in mm, world axes; B = max_blocks, G = the goal vector's length (G / 2 points). A slot without a block (present = 0)
has zero offsets. A policy that sees only joint angles and world poses must learn the arm's forward kinematics to
know how far the gripper is from a cube or from the place point; with these features the distances are inputs, so
it need not infer the phase of a reach (or when to let go) from its own, possibly lagging, joint state.
The same function serves the env (live), the training view of a recorded dataset (``lowdim_view(tool_state=True)``)
and the LeRobot policy adapter, so the three agree to the bit. The nominal RX200 model is used, not a calibrated one.
"""

from __future__ import annotations

import numpy as np

from rx200_learn.robot import default_model, forward

TOOL_FIELDS = ("x", "y", "z")
OFFSET_FIELDS = ("dx", "dy", "dz")
N_JOINTS = 5
BLOCK_STRIDE = 5  # [x, y, z, yaw, present] per block slot in environment_state (rx200_env.BLOCK_FIELDS)


def _check_goal_size(goal_size: int) -> int:
    if not (isinstance(goal_size, int | np.integer) and goal_size >= 0 and goal_size % 2 == 0):
        raise ValueError(f"goal_size must be an even number >= 0 (the goal vector is xy points), got {goal_size!r}")
    return int(goal_size)


def tool_state_size(max_blocks: int, goal_size: int) -> int:
    """Number of values ``tool_state`` appends: 3 for the tool point, 3 per block slot, 2 per goal point."""
    return len(TOOL_FIELDS) + len(OFFSET_FIELDS) * int(max_blocks) + _check_goal_size(goal_size)


def tool_state_names(max_blocks: int, goal_size: int) -> list[str]:
    """Feature names of the appended values (``tool.x`` ... ``block{i}.dz`` ... ``goal_point{j}.dy``)."""
    return ([f"tool.{f}" for f in TOOL_FIELDS] + [f"block{i}.{f}" for i in range(max_blocks) for f in OFFSET_FIELDS]
            + [f"goal_point{j}.{f}" for j in range(_check_goal_size(goal_size) // 2) for f in OFFSET_FIELDS[:2]])


def tool_state(joints: np.ndarray, environment_state: np.ndarray, max_blocks: int) -> np.ndarray:
    """Tool features (..., tool_state_size(max_blocks, G)) float32 for joint angles (..., >= 5) rad (the first five
    are used, so ``agent_pos`` / ``observation.state`` with the gripper works) and environment_state (..., 5 *
    max_blocks + G): the block slots [x, y, z, yaw, present], then the goal vector (G values, xy points, mm)."""
    q = np.asarray(joints, np.float64)
    s = np.asarray(environment_state, np.float64)
    n_blocks = BLOCK_STRIDE * max_blocks
    if q.shape[-1] < N_JOINTS or s.shape[-1] < n_blocks or q.shape[:-1] != s.shape[:-1]:
        raise ValueError(f"tool_state needs joints (..., >= {N_JOINTS}) and environment_state (..., >= "
                         f"{n_blocks}) with the same leading shape, got {q.shape} and {s.shape}")
    _check_goal_size(s.shape[-1] - n_blocks)
    tip = forward(q[..., :N_JOINTS], default_model())[..., :3, 3]
    blocks = s[..., :n_blocks].reshape(*s.shape[:-1], max_blocks, BLOCK_STRIDE)
    offsets = (blocks[..., :3] - tip[..., None, :]) * (blocks[..., 4:5] > 0.5)
    goals = s[..., n_blocks:].reshape(*s.shape[:-1], -1, 2) - tip[..., None, :2]
    lead = s.shape[:-1]
    return np.concatenate([tip, offsets.reshape(*lead, -1), goals.reshape(*lead, -1)], axis=-1).astype(np.float32)

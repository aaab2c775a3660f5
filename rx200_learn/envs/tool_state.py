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

``near_field=True`` (env option ``near_field``, training input group ``near``) appends a second group that makes the
last centimetres visible: tanh(offset / NEAR_FIELD_MM) of every block and goal offset above, then of every goal
point relative to every block (xy):

    [near.block0.dx, ..dy, ..dz, ...,  near.goal_point0.dx, ..dy, ...,  near.block0_to_goal_point0.dx, ..dy, ...]

Normalised by a dataset's std (hundreds of mm: the transits), the plain offsets put a 15 mm placement error at
~0.05 std; through tanh it is ~0.5 of the feature's range, and a block-to-goal offset is the quantity a place is
judged by, not a difference the policy has to compute from two large numbers. Absent block slots are zero.
"""

from __future__ import annotations

import numpy as np

from rx200_learn.errors import ConfigError
from rx200_learn.kinematics import default_model, forward

TOOL_FIELDS = ("x", "y", "z")
OFFSET_FIELDS = ("dx", "dy", "dz")
NEAR_FIELD_MM = 30.0  # scale of the near-field group: tanh(offset / 30 mm) is 0.46 at 15 mm, 0.96 at 60 mm
N_JOINTS = 5
BLOCK_STRIDE = 5  # [x, y, z, yaw, present] per block slot in environment_state (rx200_env.BLOCK_FIELDS)


def _check_goal_size(goal_size: int) -> int:
    if not (isinstance(goal_size, int | np.integer) and goal_size >= 0 and goal_size % 2 == 0):
        raise ValueError(f"goal_size must be an even number >= 0 (the goal vector is xy points), got {goal_size!r}")
    return int(goal_size)


def check_near_field(tool_state: bool, near_field: bool) -> None:
    """ConfigError (a ValueError) when the near-field group is asked for without the tool features it extends."""
    if near_field and not tool_state:
        raise ConfigError("near_field extends the tool features: pass tool_state=True (--env.tool_state=true) with "
                          "near_field")


def tool_state_size(max_blocks: int, goal_size: int, near_field: bool = False) -> int:
    """Number of values ``tool_state`` appends: 3 for the tool point, 3 per block slot, 2 per goal point; with
    ``near_field`` as many again plus 2 per (block slot, goal point) pair."""
    goal, blocks = _check_goal_size(goal_size), int(max_blocks)
    plain = len(TOOL_FIELDS) + len(OFFSET_FIELDS) * blocks + goal
    return plain + (len(OFFSET_FIELDS) * blocks + goal + blocks * goal if near_field else 0)


def tool_state_names(max_blocks: int, goal_size: int, near_field: bool = False) -> list[str]:
    """Feature names of the appended values (``tool.x`` ... ``block{i}.dz`` ... ``goal_point{j}.dy``, then with
    ``near_field`` ``near.block{i}.dx`` ... ``near.goal_point{j}.dy`` ... ``near.block{i}_to_goal_point{j}.dy``)."""
    points = range(_check_goal_size(goal_size) // 2)
    offsets = ([f"block{i}.{f}" for i in range(max_blocks) for f in OFFSET_FIELDS]
               + [f"goal_point{j}.{f}" for j in points for f in OFFSET_FIELDS[:2]])
    near = ([f"near.{n}" for n in offsets] + [f"near.block{i}_to_goal_point{j}.{f}" for i in range(max_blocks)
                                              for j in points for f in OFFSET_FIELDS[:2]]) if near_field else []
    return [f"tool.{f}" for f in TOOL_FIELDS] + offsets + near


def tool_state(joints: np.ndarray, environment_state: np.ndarray, max_blocks: int,
               near_field: bool = False) -> np.ndarray:
    """Tool features (..., tool_state_size(max_blocks, G, near_field)) float32 for joint angles (..., >= 5) rad (the
    first five are used, so ``agent_pos`` / ``observation.state`` with the gripper works) and environment_state
    (..., 5 * max_blocks + G): the block slots [x, y, z, yaw, present], then the goal vector (G values, xy points,
    mm)."""
    q = np.asarray(joints, np.float64)
    s = np.asarray(environment_state, np.float64)
    n_blocks = BLOCK_STRIDE * max_blocks
    if q.shape[-1] < N_JOINTS or s.shape[-1] < n_blocks or q.shape[:-1] != s.shape[:-1]:
        raise ValueError(f"tool_state needs joints (..., >= {N_JOINTS}) and environment_state (..., >= "
                         f"{n_blocks}) with the same leading shape, got {q.shape} and {s.shape}")
    _check_goal_size(s.shape[-1] - n_blocks)
    tip = forward(q[..., :N_JOINTS], default_model())[..., :3, 3]
    blocks = s[..., :n_blocks].reshape(*s.shape[:-1], max_blocks, BLOCK_STRIDE)
    present = blocks[..., 4:5] > 0.5
    offsets = (blocks[..., :3] - tip[..., None, :]) * present
    points = s[..., n_blocks:].reshape(*s.shape[:-1], -1, 2)
    goals = points - tip[..., None, :2]
    lead = s.shape[:-1]
    parts = [tip, offsets.reshape(*lead, -1), goals.reshape(*lead, -1)]
    if near_field:
        to_goal = (points[..., None, :, :] - blocks[..., :, None, :2]) * present[..., None]  # (..., B, P, 2)
        parts += [np.tanh(p.reshape(*lead, -1) / NEAR_FIELD_MM) for p in (offsets, goals, to_goal)]
    return np.concatenate(parts, axis=-1).astype(np.float32)

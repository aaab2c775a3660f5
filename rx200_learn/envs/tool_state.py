"""Tool-relative features appended to ``environment_state`` (env option ``tool_state=True``, training input group
``tool``): the tool point by forward kinematics of the measured joints, and every block's centre relative to it.

    [tool.x, tool.y, tool.z,  block0.dx, block0.dy, block0.dz,  ...,  block{max_blocks-1}.dz]   (mm, world axes)

A slot without a block (present = 0) has zero offsets. A policy that sees only joint angles and world block poses
must learn the arm's forward kinematics to know how far the gripper is from a cube; with these features the
distance is an input, so it need not infer the phase of a reach from its own (possibly lagging) joint state.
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


def tool_state_size(max_blocks: int) -> int:
    """Number of values ``tool_state`` appends: 3 for the tool point + 3 per block slot."""
    return len(TOOL_FIELDS) + len(OFFSET_FIELDS) * int(max_blocks)


def tool_state_names(max_blocks: int) -> list[str]:
    """Feature names of the appended values (``tool.x`` ... ``block{i}.dz``)."""
    return [f"tool.{f}" for f in TOOL_FIELDS] + [f"block{i}.{f}" for i in range(max_blocks) for f in OFFSET_FIELDS]


def max_blocks_for_extra(extra: int) -> int | None:
    """The max_blocks whose tool features are ``extra`` values long (None when no max_blocks gives that length)."""
    n, r = divmod(extra - len(TOOL_FIELDS), len(OFFSET_FIELDS))
    return n if extra > len(TOOL_FIELDS) and r == 0 else None


def tool_state(joints: np.ndarray, environment_state: np.ndarray, max_blocks: int) -> np.ndarray:
    """Tool features (..., tool_state_size(max_blocks)) float32 for joint angles (..., >= 5) rad (the first five are
    used, so ``agent_pos`` / ``observation.state`` with the gripper works) and environment_state (..., >= 5 *
    max_blocks) whose first 5 * max_blocks values are the block slots [x, y, z, yaw, present]."""
    q = np.asarray(joints, np.float64)
    s = np.asarray(environment_state, np.float64)
    if q.shape[-1] < N_JOINTS or s.shape[-1] < BLOCK_STRIDE * max_blocks or q.shape[:-1] != s.shape[:-1]:
        raise ValueError(f"tool_state needs joints (..., >= {N_JOINTS}) and environment_state (..., >= "
                         f"{BLOCK_STRIDE * max_blocks}) with the same leading shape, got {q.shape} and {s.shape}")
    tip = forward(q[..., :N_JOINTS], default_model())[..., :3, 3]
    blocks = s[..., :BLOCK_STRIDE * max_blocks].reshape(*s.shape[:-1], max_blocks, BLOCK_STRIDE)
    offsets = (blocks[..., :3] - tip[..., None, :]) * (blocks[..., 4:5] > 0.5)
    return np.concatenate([tip, offsets.reshape(*s.shape[:-1], -1)], axis=-1).astype(np.float32)

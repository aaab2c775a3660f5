"""Grasp-pose features (training input group ``grasp``, env option ``grasp_state=True``): for every block slot and
every goal point of ``environment_state``, the five joint angles (rad) that put the tool point straight down on it,
by the analytic IK (``rx200_learn.kinematics``), appended after everything else in environment_state:

    [grasp.block0.waist, ..., grasp.block0.wrist_rotate, ..., grasp.goal_point0.waist, ..., grasp.goal_point{P-1}...]

A policy that outputs joint targets from positions in mm has to learn the inverse kinematics, and it learns it
worst where the map bends most: beside and behind the base (|waist| > 100 deg), where the waist is ``atan2(-x, y)``
of a point near y = 0 and the wrist roll wraps every 90 deg. There the shipped click_to_grab ACT misses the
expert's targets on its own training frames by 6.1 mm (median; 3.0 mm in front, ``benchmarks/training_fit.py``)
and lands a finger on the cube. With these features the joint targets of a grasp and of a place are inputs the
policy can pass on.

Block slot i: at the slot's centre (x, y, z mm), the wrist roll that aligns the jaws with its faces
(``top_down_roll`` of its yaw); goal point j: at (x, y, GOAL_POINT_Z_MM), the roll for a cube of yaw 0. Straight
down where that reaches, else the steepest reachable pitch; the elbow-up solution first (``inverse_batch``). An
absent slot or a point out of reach at every pitch gives zeros. Everything here is computed from the perceived state
(or the truth, for that ablation) with the nominal RX200 model, as on the real arm.
"""

from __future__ import annotations

import numpy as np

from rx200_learn.envs.tool_state import BLOCK_STRIDE
from rx200_learn.kinematics import default_model
from rx200_learn.kinematics.ik import inverse_batch, top_down_rolls
from rx200_learn.kinematics.model import JOINT_NAMES

GOAL_POINT_Z_MM = 19.0  # a goal point's height: the centre of a large cube (38 mm) standing on the board
ARM_JOINTS = tuple(JOINT_NAMES[:5])


def grasp_state_size(max_blocks: int, goal_size: int) -> int:
    """Number of values the grasp group appends: 5 per block slot and 5 per goal point (``goal_size / 2``)."""
    return len(ARM_JOINTS) * (int(max_blocks) + int(goal_size) // 2)


def grasp_state_names(max_blocks: int, goal_size: int) -> list[str]:
    """``grasp.block{i}.{joint}`` for each slot, then ``grasp.goal_point{j}.{joint}``."""
    return ([f"grasp.block{i}.{j}" for i in range(max_blocks) for j in ARM_JOINTS]
            + [f"grasp.goal_point{p}.{j}" for p in range(int(goal_size) // 2) for j in ARM_JOINTS])


def _down_joints(points: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(N, 5) joints rad putting the tool point at ``points`` (N, 3) mm, straight down or at the steepest reachable
    pitch; zeros where nothing reaches."""
    model = default_model()
    q = np.zeros((len(points), len(ARM_JOINTS)))
    if not len(points):
        return q
    sol = inverse_batch(points, -np.pi / 2, roll, model=model)
    q[sol.reachable] = sol.best()[sol.reachable]
    rest = np.nonzero(~sol.reachable)[0]
    if len(rest):
        again = inverse_batch(points[rest], None, roll[rest], model=model)
        q[rest[again.reachable]] = again.best()[again.reachable]
    return q


def grasp_state(environment_state: np.ndarray, max_blocks: int) -> np.ndarray:
    """Grasp-pose features (..., grasp_state_size(max_blocks, G)) float32 from environment_state (..., >= 5 *
    max_blocks + G) whose first values are the block slots [x, y, z, yaw, present] and then the goal vector (G values,
    xy points, mm); anything after them (the status flags, the tool features) is not read, so pass ``goal_size``-long
    prefixes: ``environment_state[..., :5 * max_blocks + G]``."""
    s = np.asarray(environment_state, np.float64)
    n_blocks = BLOCK_STRIDE * int(max_blocks)
    goal = s.shape[-1] - n_blocks
    if goal < 0 or goal % 2:
        raise ValueError(f"grasp_state needs the block slots (5 x {max_blocks}) and an even-length goal vector, got "
                         f"{s.shape[-1]} values")
    lead = s.shape[:-1]
    flat = s.reshape(-1, s.shape[-1])
    blocks = flat[:, :n_blocks].reshape(-1, int(max_blocks), BLOCK_STRIDE)
    present = blocks[..., 4] > 0.5
    q_blocks = np.zeros((len(flat), int(max_blocks), len(ARM_JOINTS)))
    b = blocks[present]
    q_blocks[present] = _down_joints(b[:, :3], top_down_rolls(b[:, 0], b[:, 1], b[:, 3]))
    points = flat[:, n_blocks:].reshape(len(flat), -1, 2)
    p = points.reshape(-1, 2)
    xyz = np.concatenate([p, np.full((len(p), 1), GOAL_POINT_Z_MM)], axis=1)
    rolls = top_down_rolls(p[:, 0], p[:, 1], np.zeros(len(p)))
    q_goals = _down_joints(xyz, rolls).reshape(len(flat), -1, len(ARM_JOINTS))
    out = np.concatenate([q_blocks.reshape(len(flat), -1), q_goals.reshape(len(flat), -1)], axis=1)
    return out.reshape(*lead, -1).astype(np.float32)

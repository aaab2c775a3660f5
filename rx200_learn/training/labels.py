"""What a policy is trained to predict from a recorded episode's joint targets (rx200-train ``--action_labels``).

``recorded``: the targets as recorded (the expert's planned trajectory, one point per frame). ``move_end``: each
frame's joint targets replaced by those at the end of the move the frame belongs to, the next frame at which the
recorded targets come to rest (no joint's target moves more than ``REST_RAD_PER_FRAME`` to the next frame); the
gripper command is kept as recorded. The expert's moves are time-scaled point-to-point motions that stop (or all
but stop) between moves, so a move-end label is a waypoint: a pre-grasp pose, the grasp pose, a lift. A policy
that predicts it has to know the goal of the move, not where along it the arm should be at this frame, and the
servos' own set-point profile (rx200_learn.configs.sim ``profile_acceleration_factor``; a Dynamixel's profile on
the real arm) moves the arm there. The checkpoint still outputs absolute joint targets: it runs wherever one
trained on the recorded targets does.
"""

from __future__ import annotations

import numpy as np

ACTION_LABELS = ("recorded", "move_end")
REST_RAD_PER_FRAME = 0.002  # rad: a target that moves less than this to the next frame is at rest (the expert's
# moves peak at 0.02-0.06 rad per frame at 30 fps and dip to 0-0.0015 between moves)


def move_end_actions(actions: np.ndarray, rest: float = REST_RAD_PER_FRAME) -> np.ndarray:
    """One episode's actions (T, 6): joint targets (rad) and the gripper, with every frame's joint targets those of
    the first frame at or after it whose targets are at rest (the last frame is at rest by definition)."""
    a = np.asarray(actions)
    if a.ndim != 2 or a.shape[1] < 6 or len(a) == 0:
        raise ValueError(f"expected an episode's actions as (T, 6) joint targets and gripper, got shape {a.shape}")
    step = np.abs(np.diff(a[:, :5], axis=0)).max(axis=1) if len(a) > 1 else np.zeros(0)
    at_rest = np.flatnonzero(np.append(step < rest, True))  # frame t at rest: no joint moves > rest to t + 1
    end = at_rest[np.searchsorted(at_rest, np.arange(len(a)))]
    out = a.copy()
    out[:, :5] = a[end, :5]
    return out

"""Checks of a whole joint trajectory before the real arm moves: joint limits, velocity limits, the board.

Every frame is checked; the verdict lists each problem with its frame, time and value, so an unsafe episode is
refused with a message that says exactly what is wrong. Units: rad, rad/s, mm (board surface z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rx200_learn.hardware.errors import UnsafeMotionError
from rx200_learn.kinematics.fk import forward_batch
from rx200_learn.kinematics.model import JOINT_NAMES, RobotModel, default_model

LIMIT_TOLERANCE = 1e-6  # rad (float32 datasets round the limits)
MAX_LISTED = 8  # problems spelled out in the message (all are counted)


@dataclass(frozen=True)
class SafetyLimits:
    """What a replayed trajectory must respect. ``velocity_margin``: allowed excess over the model's velocity
    limits (recorded frames jitter); heights in mm above the board."""

    velocity_margin: float = 1.05
    min_tool_height_mm: float = 2.0  # fingertips (the expert grasps a 25 mm cube 7.5 mm above the board)
    min_wrist_height_mm: float = 30.0  # wrist pitch axis


def wrist_points(poses: np.ndarray, model: RobotModel) -> np.ndarray:
    """Wrist pitch axis positions (N, 3) mm from tool poses (N, 4, 4): back along the tool's forward (y) axis."""
    return poses[:, :3, 3] - model.links.wrist_to_tool * poses[:, :3, 1]


def trajectory_problems(actions: np.ndarray, fps: float, time_scale: float = 1.0, model: RobotModel | None = None,
                        limits: SafetyLimits | None = None) -> list[str]:
    """Every reason the action trajectory (N, 6: 5 joints rad + gripper 0..1) at ``fps`` Hz, played ``time_scale``
    times as fast (< 1: slower), is unsafe; empty when it is safe."""
    model, limits = model or default_model(), limits or SafetyLimits()
    a = np.asarray(actions, float)
    if a.ndim != 2 or a.shape[1] != 6 or len(a) == 0:
        return [f"actions must be (N, 6) with N >= 1, got {a.shape}"]
    if not np.all(np.isfinite(a)):
        rows = np.unique(np.nonzero(~np.isfinite(a))[0])
        return [f"non-finite values in {len(rows)} frames (first: frame {rows[0]})"]
    out = []
    q = a[:, :5]
    for j, name in enumerate(JOINT_NAMES):
        lo, hi = model.joint_lower[j] - LIMIT_TOLERANCE, model.joint_upper[j] + LIMIT_TOLERANCE
        bad = np.nonzero((q[:, j] < lo) | (q[:, j] > hi))[0]
        if len(bad):
            k = bad[np.argmax(np.abs(q[bad, j] - np.clip(q[bad, j], lo, hi)))]
            out.append(f"{name} outside its limits [{lo:.3f}, {hi:.3f}] rad in {len(bad)} frames (worst: frame {k}, "
                       f"t={k / fps:.2f} s, {q[k, j]:.3f} rad)")
    g = a[:, 5]
    bad = np.nonzero((g < -1e-6) | (g > 1 + 1e-6))[0]
    if len(bad):
        out.append(f"gripper command outside [0, 1] in {len(bad)} frames (first: frame {bad[0]}, {g[bad[0]]:.3f})")
    if len(q) > 1:
        v = np.abs(np.diff(q, axis=0)) * fps * time_scale
        allowed = model.velocity_limits * limits.velocity_margin
        for j, name in enumerate(JOINT_NAMES):
            bad = np.nonzero(v[:, j] > allowed[j])[0]
            if len(bad):
                k = bad[np.argmax(v[bad, j])]
                out.append(f"{name} too fast in {len(bad)} steps (worst: frames {k}->{k + 1}, t={k / fps:.2f} s, "
                           f"{v[k, j]:.2f} rad/s > {allowed[j]:.2f}); slow the replay with --velocity_scale="
                           f"{min(1.0, time_scale * allowed[j] / v[k, j]):.2f}")
    poses = forward_batch(np.clip(q, model.joint_lower, model.joint_upper), model)
    for label, z, floor in (("tool", poses[:, 2, 3], limits.min_tool_height_mm),
                            ("wrist", wrist_points(poses, model)[:, 2], limits.min_wrist_height_mm)):
        bad = np.nonzero(z < floor)[0]
        if len(bad):
            k = bad[np.argmin(z[bad])]
            out.append(f"the {label} goes below {floor:.0f} mm above the board in {len(bad)} frames (lowest: frame "
                       f"{k}, t={k / fps:.2f} s, z={z[k]:.1f} mm)")
    return out


def check_trajectory(actions: np.ndarray, fps: float, time_scale: float = 1.0, model: RobotModel | None = None,
                     limits: SafetyLimits | None = None, what: str = "the trajectory") -> None:
    """Raise UnsafeMotionError listing every problem of ``trajectory_problems``; nothing has moved then."""
    problems = trajectory_problems(actions, fps, time_scale, model, limits)
    if problems:
        shown = "\n  - ".join(problems[:MAX_LISTED])
        more = f"\n  (+{len(problems) - MAX_LISTED} more)" if len(problems) > MAX_LISTED else ""
        raise UnsafeMotionError(f"refusing to move: {what} is unsafe ({len(problems)} problems):\n  - {shown}{more}")

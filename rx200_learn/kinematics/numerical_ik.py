"""Numerical IK by damped least squares on the space Jacobian: a cross-check and a baseline for the
analytic solver (``benchmarks/kinematics.py`` compares the two). mm and rad."""

from __future__ import annotations

import numpy as np

from rx200_learn.kinematics.fk import forward, space_jacobian
from rx200_learn.kinematics.lie import rot_x, rot_y, rot_z, skew
from rx200_learn.kinematics.model import RobotModel, default_model


def target_pose(position, pitch: float, roll: float = 0.0) -> np.ndarray:
    """The tool pose (4, 4) that ``inverse(position, pitch, roll)`` reaches (see ik's conventions)."""
    x, y, z = (float(v) for v in position)
    waist = np.arctan2(-x, y) if np.hypot(x, y) > 1e-9 else 0.0
    T = np.eye(4)
    T[:3, :3] = rot_z(waist) @ rot_x(pitch) @ rot_y(roll)
    T[:3, 3] = (x, y, z)
    return T


def _rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (rad) of R_target R^T (world frame)."""
    E = R_target @ R.T
    cos = np.clip((np.trace(E) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    vec = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 2
    if angle < 1e-9:
        return vec
    s = np.sin(angle)
    if s < 1e-6:  # near pi: axis from the symmetric part
        w = np.sqrt(np.clip((np.diag(E) + 1) / 2, 0, None))
        k = int(np.argmax(w))
        w = w * np.sign(np.where(np.arange(3) == k, 1.0, E[k] + E[:, k]))
        return angle * w / np.linalg.norm(w)
    return angle * vec / s


def inverse_numerical(
    T_target: np.ndarray, q0=None, *, model: RobotModel | None = None, damping: float = 1e-3,
    rotation_weight: float = 100.0, tol_mm: float = 1e-6, tol_rad: float = 1e-9,
    max_iterations: int = 200, max_step: float = 0.5,
) -> tuple[np.ndarray, bool, int]:
    """Damped-least-squares IK toward a full tool pose. Returns (q, converged, iterations).

    ``rotation_weight`` (mm/rad) scales orientation error against position error; joint limits are
    enforced by clipping after each step, and no joint moves more than ``max_step`` rad a step.
    Starts from ``q0`` (default: the home pose, all zeros).
    """
    model = model or default_model()
    q = np.zeros(model.n_joints) if q0 is None else np.array(q0, dtype=float)
    W = np.diag([rotation_weight] * 3 + [1.0] * 3)
    for it in range(1, max_iterations + 1):
        T = forward(q, model)
        p = T[:3, 3]
        e_w = _rotation_error(T_target[:3, :3], T[:3, :3])
        e_p = T_target[:3, 3] - p
        if np.linalg.norm(e_p) < tol_mm and np.linalg.norm(e_w) < tol_rad:
            return q, True, it
        Js = space_jacobian(q, model)
        J = np.vstack([Js[:3], Js[3:] - skew(p) @ Js[:3]])  # geometric: (w, dp/dt)
        Jw, e = W @ J, W @ np.concatenate([e_w, e_p])
        dq = Jw.T @ np.linalg.solve(Jw @ Jw.T + damping**2 * np.eye(6), e)
        big = np.max(np.abs(dq))
        if big > max_step:
            dq *= max_step / big
        q = np.clip(q + dq, model.joint_lower, model.joint_upper)
    return q, False, max_iterations

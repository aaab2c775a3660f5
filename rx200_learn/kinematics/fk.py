"""Forward kinematics by the product of exponentials (the paper's Section II-B1), mm and rad.

T(q) = exp([S1] q1) exp([S2] q2) ... exp([S5] q5) M, tool point at the fingertip. The tool frame's +y axis is
the approach axis (it points forward at home) and its +x axis is the jaw-closing axis.
"""

from __future__ import annotations

import numpy as np

from rx200_learn.kinematics.lie import adjoint, screw_exp
from rx200_learn.kinematics.model import RobotModel, default_model


def _check_q(q: np.ndarray, n: int) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (n,):
        raise ValueError(f"joint vector must have shape (..., {n}) (rad), got {q.shape}")
    return q


def forward(q: np.ndarray, model: RobotModel | None = None) -> np.ndarray:
    """Tool pose (4, 4) in the world frame (mm) for joint angles q (5,) in rad. Also accepts (..., 5)."""
    model = model or default_model()
    q = _check_q(q, model.n_joints)
    if q.ndim == 1:
        T = screw_exp(model.screw_axes[0], q[0])
        for i in range(1, model.n_joints):
            T = T @ screw_exp(model.screw_axes[i], q[i])
        return T @ model.home_matrix
    T = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    for i in range(model.n_joints):
        T = T @ screw_exp(model.screw_axes[i], q[..., i])
    return T @ model.home_matrix


def forward_batch(q: np.ndarray, model: RobotModel | None = None) -> np.ndarray:
    """Tool poses (N, 4, 4) for joint vectors q (N, 5); same numbers as ``forward`` row by row."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2:
        raise ValueError(f"forward_batch expects q of shape (N, 5), got {q.shape}")
    return forward(q, model)


def space_jacobian(q: np.ndarray, model: RobotModel | None = None) -> np.ndarray:
    """Space Jacobian (6, 5) at q: column i is Ad(exp(S1 q1)...exp(S_{i-1} q_{i-1})) S_i, rows (w, v)."""
    model = model or default_model()
    q = _check_q(q, model.n_joints)
    J = np.zeros(q.shape[:-1] + (6, model.n_joints))
    T = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    for i in range(model.n_joints):
        J[..., :, i] = (adjoint(T) @ model.screw_axes[i])
        T = T @ screw_exp(model.screw_axes[i], q[..., i])
    return J


def position_jacobian(q: np.ndarray, model: RobotModel | None = None) -> np.ndarray:
    """d(tool point)/dq (3, 5) in mm/rad: v_s + w_s x p for each column of the space Jacobian."""
    J = space_jacobian(q, model)
    p = forward(q, model)[..., :3, 3]
    w, v = J[..., :3, :], J[..., 3:, :]
    return v + np.cross(w, p[..., :, None], axis=-2)


def tool_pitch(T: np.ndarray) -> np.ndarray | float:
    """Pitch (rad) of the tool's approach axis from the horizontal, measured in the radial plane.

    pitch = atan2(a_z, a . u) where a is the approach axis (tool +y) and u the unit radial direction of the
    tool point from the base axis: 0 = horizontal pointing away from the base, -pi/2 = straight down, and
    |pitch| > pi/2 means it points back toward the base. Branch-independent (same for a waist-flipped
    solution). For a tool point on the base axis, u = +y.
    """
    T = np.asarray(T, dtype=float)
    a = T[..., :3, 1]
    p = T[..., :3, 3]
    r = np.hypot(p[..., 0], p[..., 1])
    safe = r > 1e-9
    ux = np.where(safe, p[..., 0] / np.where(safe, r, 1.0), 0.0)
    uy = np.where(safe, p[..., 1] / np.where(safe, r, 1.0), 1.0)
    out = np.arctan2(a[..., 2], a[..., 0] * ux + a[..., 1] * uy)
    return float(out) if np.ndim(out) == 0 else out


def tool_roll(T: np.ndarray) -> np.ndarray | float:
    """Roll (rad) of the gripper about its approach axis, the inverse of ``inverse(..., roll=...)``.

    Measured from the jaw axis a lateral direction l = z x u would have at roll 0 (u radial, as in tool_pitch);
    equals the wrist_rotate angle on the non-flipped waist branch.
    """
    T = np.asarray(T, dtype=float)
    x_axis, a = T[..., :3, 0], T[..., :3, 1]
    p = T[..., :3, 3]
    r = np.hypot(p[..., 0], p[..., 1])
    safe = r > 1e-9
    ux = np.where(safe, p[..., 0] / np.where(safe, r, 1.0), 0.0)
    uy = np.where(safe, p[..., 1] / np.where(safe, r, 1.0), 1.0)
    # At roll 0 the jaw axis is l = (uy, -ux, 0) and the tool z axis is z0 = l x a; rolling by r gives
    # x = cos(r) l - sin(r) z0.
    l_vec = np.stack([uy, -ux, np.zeros_like(ux)], -1)
    z0 = np.cross(l_vec, a)
    out = np.arctan2(-np.sum(x_axis * z0, -1), np.sum(x_axis * l_vec, -1))
    return float(out) if np.ndim(out) == 0 else out

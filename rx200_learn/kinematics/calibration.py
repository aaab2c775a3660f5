"""Joint zero-offset calibration: the fix the paper proposes for its 14.4 mm forward-kinematics error.

Model: the arm's true joint angles are q_cmd + offset. Given commanded joint vectors and the tool positions
observed for them (e.g. touching known board points, or a tracked marker), the offsets are the least-squares
solution of FK(q_cmd + offset) = p_obs, found by Gauss-Newton. To correct, command q_desired - offset.
The wrist_rotate offset cannot be seen from the tool point (it lies on the roll axis) and is left at 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rx200_learn.kinematics.fk import forward, position_jacobian
from rx200_learn.kinematics.model import RobotModel, default_model

#: Joints whose zero offset moves the tool point (all but wrist_rotate).
OBSERVABLE_JOINTS = (0, 1, 2, 3)


@dataclass(frozen=True)
class JointOffsetFit:
    """Result of ``estimate_joint_offsets``: offsets (5,) rad and the fit's residuals in mm."""

    offsets: np.ndarray
    std: np.ndarray  # (5,) rad, 1-sigma from the residuals and (J^T J)^-1 (0 for joints not fitted)
    rms_mm: float
    max_mm: float
    rms_before_mm: float
    n_poses: int
    joints: tuple[int, ...]


def estimate_joint_offsets(
    q_commanded, p_observed, *, joints=OBSERVABLE_JOINTS, model: RobotModel | None = None,
    iterations: int = 20,
) -> JointOffsetFit:
    """Least-squares joint offsets (rad) from N commanded joint vectors (N, 5) and observed tool points (N, 3) mm."""
    model = model or default_model()
    q = np.asarray(q_commanded, float)
    p = np.asarray(p_observed, float)
    if q.ndim != 2 or q.shape[1] != 5 or p.shape != (len(q), 3):
        raise ValueError(f"need q_commanded (N, 5) and p_observed (N, 3); got {q.shape} and {p.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise ValueError("q_commanded and p_observed must be finite")
    joints = tuple(joints)
    if 3 * len(q) < len(joints):
        raise ValueError(f"{len(q)} poses cannot determine {len(joints)} offsets; observe more poses")
    offset = np.zeros(5)
    before = np.linalg.norm(forward(q, model)[:, :3, 3] - p, axis=1)
    for _ in range(iterations):
        qc = q + offset
        resid = (p - forward(qc, model)[:, :3, 3]).reshape(-1)
        J = position_jacobian(qc, model)[:, :, list(joints)].reshape(-1, len(joints))
        sv = np.linalg.svd(J, compute_uv=False)
        if sv[-1] < 1e-6 * sv[0]:
            raise ValueError(
                "the poses do not determine the offsets (Jacobian rank-deficient): vary every joint "
                "across the poses, including the wrist angle")
        step, *_ = np.linalg.lstsq(J, resid, rcond=None)
        offset[list(joints)] += step
        if np.max(np.abs(step)) < 1e-12:
            break
    res = forward(q + offset, model)[:, :3, 3] - p
    err = np.linalg.norm(res, axis=1)
    J = position_jacobian(q + offset, model)[:, :, list(joints)].reshape(-1, len(joints))
    dof = max(res.size - len(joints), 1)
    sigma2 = float(np.sum(res**2)) / dof
    std = np.zeros(5)
    std[list(joints)] = np.sqrt(np.diag(np.linalg.inv(J.T @ J)) * sigma2)
    return JointOffsetFit(
        offsets=offset, std=std, rms_mm=float(np.sqrt(np.mean(err**2))), max_mm=float(err.max()),
        rms_before_mm=float(np.sqrt(np.mean(before**2))), n_poses=len(q), joints=joints,
    )


def suggest_calibration_poses(
    n: int, rng: np.random.Generator, *, model: RobotModel | None = None, min_height_mm: float = 20.0,
    candidates: int = 4000,
) -> np.ndarray:
    """n joint vectors (n, 5) rad that pin the offsets down well: a greedy A-optimal design over random
    poses inside the joint limits with the tool at least ``min_height_mm`` above the board and in front of
    the base (|waist| <= 90 deg). Each pose added minimises the trace of the offsets' covariance."""
    model = model or default_model()
    if n < 2:
        raise ValueError("need at least 2 poses")
    lo, hi = model.joint_lower.copy(), model.joint_upper.copy()
    lo[0], hi[0] = -np.pi / 2, np.pi / 2
    cand = rng.uniform(lo, hi, (candidates, 5))
    cand = cand[forward(cand, model)[:, 2, 3] >= min_height_mm]
    if len(cand) < n:
        raise ValueError(f"only {len(cand)} candidate poses clear the board; raise `candidates`")
    J = position_jacobian(cand, model)[:, :, list(OBSERVABLE_JOINTS)]
    info = np.einsum("nki,nkj->nij", J, J)
    chosen = [int(rng.integers(len(cand)))]
    F = info[chosen[0]].copy() + 1e-9 * np.eye(len(OBSERVABLE_JOINTS))
    for _ in range(n - 1):
        cost = np.trace(np.linalg.inv(F[None] + info), axis1=1, axis2=2)
        cost[chosen] = np.inf
        k = int(np.argmin(cost))
        chosen.append(k)
        F += info[k]
    return cand[chosen]

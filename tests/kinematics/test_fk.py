"""Forward kinematics: the paper's PoE, checked against an independent matrix exponential."""

import numpy as np
import pytest
from scipy.linalg import expm

from rx200_learn.kinematics import default_model, forward, forward_batch, position_jacobian, space_jacobian

M = default_model()


def _bracket(S):
    w, v = S[:3], S[3:]
    out = np.zeros((4, 4))
    out[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    out[:3, 3] = v
    return out


def reference_fk(q):
    """T = e^[S1]q1 ... e^[S5]q5 M with scipy's general matrix exponential (no shared code)."""
    T = np.eye(4)
    for S, qi in zip(M.screw_axes, q, strict=True):
        T = T @ expm(_bracket(np.asarray(S)) * qi)
    return T @ M.home_matrix


def _random_q(rng, n):
    return rng.uniform(M.joint_lower, M.joint_upper, (n, 5))


def test_forward_at_zero_is_the_home_matrix():
    np.testing.assert_allclose(forward(np.zeros(5)), M.home_matrix, atol=1e-12)


def test_forward_matches_independent_poe():
    rng = np.random.default_rng(0)
    for q in _random_q(rng, 200):
        np.testing.assert_allclose(forward(q), reference_fk(q), atol=1e-9)


def test_known_poses():
    # Waist +90 deg turns the home tool point to -x (waist angle of (x, y) is atan2(-x, y)).
    T = forward(np.array([np.pi / 2, 0, 0, 0, 0]))
    np.testing.assert_allclose(T[:3, 3], [-424.15, 0, 303.91], atol=1e-9)
    # Wrist angle +90 deg points the tool straight down from the wrist at (0, 250, 303.91).
    T = forward(np.array([0, 0, 0, np.pi / 2, 0]))
    np.testing.assert_allclose(T[:3, 3], [0, 250, 303.91 - 174.15], atol=1e-9)
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1], atol=1e-12)


def test_batch_equals_single():
    q = _random_q(np.random.default_rng(1), 50)
    Tb = forward_batch(q)
    for qi, Ti in zip(q, Tb, strict=True):
        np.testing.assert_allclose(Ti, forward(qi), atol=1e-12)
    with pytest.raises(ValueError):
        forward_batch(q[0])
    with pytest.raises(ValueError, match="shape"):
        forward(np.zeros(4))


def test_space_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    eps = 1e-6
    for q in _random_q(rng, 20):
        J = space_jacobian(q)
        T_inv = np.linalg.inv(forward(q))
        for i in range(5):
            dq = np.zeros(5)
            dq[i] = eps
            dT = (forward(q + dq) - forward(q - dq)) / (2 * eps)
            V = dT @ T_inv  # [V_s] = dT/dq_i T^-1
            twist = np.array([V[2, 1], V[0, 2], V[1, 0], V[0, 3], V[1, 3], V[2, 3]])
            np.testing.assert_allclose(J[:, i], twist, atol=1e-6)
        Jp = position_jacobian(q)
        num = np.stack([(forward(q + eps * e)[:3, 3] - forward(q - eps * e)[:3, 3]) / (2 * eps)
                        for e in np.eye(5)], 1)
        np.testing.assert_allclose(Jp, num, atol=1e-5)


def test_space_jacobian_at_zero_is_the_screw_axes():
    np.testing.assert_allclose(space_jacobian(np.zeros(5)), M.screw_axes.T, atol=1e-12)

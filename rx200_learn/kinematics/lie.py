"""SE(3) helpers in the Modern Robotics (Lynch & Park) conventions, vectorised over leading axes."""

from __future__ import annotations

import functools
import math

import numpy as np


def skew(w: np.ndarray) -> np.ndarray:
    """[w]: (..., 3) -> (..., 3, 3) skew-symmetric matrices, [w] x = w cross x."""
    w = np.asarray(w, dtype=float)
    z = np.zeros(w.shape[:-1])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], z, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], z], -1),
        ],
        -2,
    )


def screw_exp(screw: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """exp([S] theta) for a revolute screw S = (w, v) with |w| = 1: theta (...) -> (..., 4, 4).

    R = I + sin(t)[w] + (1 - cos(t))[w]^2,  p = (I t + (1 - cos t)[w] + (t - sin t)[w]^2) v.
    """
    W, W2, v, Wv, W2v = _screw_terms(np.asarray(screw, dtype=float).tobytes())
    theta = np.asarray(theta, dtype=float)
    if theta.ndim == 0:  # one angle: scalar sin / cos and fewer temporaries (FK runs twice per control step)
        t = float(theta)
        s, c1 = math.sin(t), 1.0 - math.cos(t)
        out = np.empty((4, 4))
        out[:3, :3] = _EYE3 + s * W + c1 * W2
        out[:3, 3] = t * v + c1 * Wv + (t - s) * W2v
        out[3] = (0.0, 0.0, 0.0, 1.0)
        return out
    s = np.sin(theta)[..., None]
    c1 = 1.0 - np.cos(theta)[..., None]
    t = theta[..., None]
    out = np.zeros(theta.shape + (4, 4))
    out[..., :3, :3] = _EYE3 + s[..., None] * W + c1[..., None] * W2
    out[..., :3, 3] = t * v + c1 * Wv + (t - s) * W2v
    out[..., 3, 3] = 1.0
    return out


_EYE3 = np.eye(3)


@functools.lru_cache(maxsize=64)
def _screw_terms(screw_bytes: bytes) -> tuple[np.ndarray, ...]:
    """The parts of exp([S] theta) that do not depend on theta: [w], [w]^2, v, [w] v, [w]^2 v (a robot has a
    handful of screws, so FK and the Jacobian look them up instead of rebuilding [w] at every call)."""
    screw = np.frombuffer(screw_bytes, dtype=float)
    w, v = screw[:3], screw[3:].copy()
    W = skew(w)
    W2 = W @ W
    return W, W2, v, W @ v, W2 @ v


def adjoint(T: np.ndarray) -> np.ndarray:
    """Adjoint representation [Ad_T] (..., 6, 6) of T (..., 4, 4), for twists ordered (w, v)."""
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    out = np.zeros(T.shape[:-2] + (6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = skew(p) @ R
    return out


def rot_x(a: float) -> np.ndarray:
    """Rotation about +x by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation about +y by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation about +z by a (rad)."""
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to (-pi, pi]."""
    out = np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)
    return float(out) if np.ndim(out) == 0 else out

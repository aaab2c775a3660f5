"""Analytic inverse kinematics of the RX200 (the paper's Section II-B2, generalised), mm and rad.

The arm is a waist joint followed by a planar shoulder-elbow-wrist chain and a wrist roll, so a target tool
point and an approach pitch fix the wrist centre; the planar two-link problem then has an elbow-up and an
elbow-down solution, and reaching over the top with the waist turned by pi (the "flipped" branch) gives two more.

Conventions (also those of ``fk.tool_pitch`` / ``fk.tool_roll``):
- ``pitch``: angle of the approach axis (tool +y) from the horizontal in the radial plane of the target;
  0 = horizontal pointing away from the base, -pi/2 = straight down.
- ``roll``: rotation of the gripper about its approach axis; it equals the wrist_rotate angle on the
  non-flipped branch, and every branch returned gives the same tool orientation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics.lie import wrap_angle
from rx200_learn.kinematics.model import RobotModel, default_model

#: Branch order used as the default preference: (waist flipped?, elbow up?).
BRANCHES = ((False, True), (False, False), (True, True), (True, False))
BRANCH_NAMES = ("elbow-up", "elbow-down", "flipped elbow-up", "flipped elbow-down")
PITCH_DOWN = -math.pi / 2
_PITCH_GRID = 46  # pitch search grid from straight down to horizontal (2 deg steps), then bisection
_BISECT_ITERS = 32  # a 2-deg bracket / 2^32 ~ 1e-11 rad
_LIMIT_TOL = 1e-9  # rad: solutions this close outside a limit are clipped onto it
_REACH_TOL = 1e-12  # cosine-law slack for targets exactly at full stretch
_SAME_TOL = 1e-9  # rad: elbow-up and elbow-down closer than this (full stretch) are one solution


@dataclass(frozen=True)
class _Geometry:
    h0: float  # shoulder height
    l1: float  # shoulder -> elbow
    l2: float  # elbow -> wrist
    beta: float  # upper-arm angle above horizontal at home
    lt: float  # wrist -> tool
    lower: tuple[float, ...]
    upper: tuple[float, ...]


def _geometry(model: RobotModel) -> _Geometry:
    cached = _GEOM_CACHE.get(id(model))
    if cached is not None and cached[0] is model:
        return cached[1]
    ln = model.links
    g = _Geometry(
        ln.shoulder_height, ln.upper_arm, ln.forearm, ln.upper_arm_angle, ln.wrist_to_tool,
        tuple(model.joint_lower.tolist()), tuple(model.joint_upper.tolist()),
    )
    _GEOM_CACHE[id(model)] = (model, g)
    return g


_GEOM_CACHE: dict[int, tuple[RobotModel, _Geometry]] = {}


def _wrap(a: float) -> float:
    return math.pi - math.fmod(math.pi - a + 4 * math.pi, 2 * math.pi) if not -math.pi < a <= math.pi else a


def _solve_fixed(g: _Geometry, x: float, y: float, z: float, pitch: float, roll: float):
    """All four branch solutions at one pitch: list of (branch index, q or None, reason)."""
    r = math.hypot(x, y)
    waist = math.atan2(-x, y) if r > 1e-9 else 0.0
    out = []
    for b, (flipped, elbow_up) in enumerate(BRANCHES):
        if flipped:
            s, phi, q1, q5 = -r, math.pi - pitch, _wrap(waist + math.pi), _wrap(roll + math.pi)
        else:
            s, phi, q1, q5 = r, pitch, waist, _wrap(roll)
        sw = s - g.lt * math.cos(phi)
        hw = z - g.lt * math.sin(phi) - g.h0
        d2 = sw * sw + hw * hw
        c = (d2 - g.l1 * g.l1 - g.l2 * g.l2) / (2 * g.l1 * g.l2)
        if c > 1 + _REACH_TOL or c < -1 - _REACH_TOL:
            d = math.sqrt(d2)
            out.append((b, None, f"out of reach: wrist centre {d:.1f} mm from the shoulder, the arm spans "
                                 f"{abs(g.l1 - g.l2):.1f}..{g.l1 + g.l2:.1f} mm"))
            continue
        c = min(1.0, max(-1.0, c))
        psi = -math.acos(c) if elbow_up else math.acos(c)
        a1 = math.atan2(hw, sw) - math.atan2(g.l2 * math.sin(psi), g.l1 + g.l2 * math.cos(psi))
        q2 = _wrap(g.beta - a1)
        q3 = _wrap(-psi - g.beta)
        q4 = _wrap(-phi - q2 - q3)
        q = [q1, q2, q3, q4, q5]
        bad = []
        for j in range(5):
            lo, hi = g.lower[j], g.upper[j]
            if q[j] < lo:
                if q[j] < lo - _LIMIT_TOL:
                    bad.append(j)
                q[j] = lo
            elif q[j] > hi:
                if q[j] > hi + _LIMIT_TOL:
                    bad.append(j)
                q[j] = hi
        if bad:
            out.append((b, None, bad))
        elif not elbow_up and out[-1][1] is not None and max(
                abs(u - v) for u, v in zip(out[-1][1], q, strict=True)) < _SAME_TOL:
            out.append((b, None, "same as elbow-up (full stretch)"))
        else:
            out.append((b, q, None))
    return out


def _describe_failure(model: RobotModel, results, x, y, z, pitch) -> str:
    parts = []
    for b, _q, reason in results:
        if reason is None or (isinstance(reason, str) and reason.startswith("same as")):
            continue
        if isinstance(reason, list):
            parts.append(f"{BRANCH_NAMES[b]}: {', '.join(model.joint_names[j] for j in reason)} limit")
        else:
            parts.append(f"{BRANCH_NAMES[b]}: {reason}")
    uniq = list(dict.fromkeys(p.split(": ", 1)[1] if "out of reach" in p else p for p in parts))
    return (f"tool point ({x:.1f}, {y:.1f}, {z:.1f}) mm at pitch {math.degrees(pitch):.1f} deg is unreachable: "
            + "; ".join(uniq))


def _order(solutions: list[tuple[int, list[float]]], q_ref) -> list[np.ndarray]:
    if q_ref is not None:
        ref = np.asarray(q_ref, dtype=float)
        solutions = sorted(solutions, key=lambda bq: (float(np.sum(np.abs(np.asarray(bq[1]) - ref))), bq[0]))
    return [np.array(q) for _b, q in solutions]


def _check_target(position) -> tuple[float, float, float]:
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite (x, y, z) in mm, got {position!r}")
    return float(p[0]), float(p[1]), float(p[2])


def inverse(
    position,
    pitch: float | None = None,
    roll: float = 0.0,
    *,
    q_ref=None,
    model: RobotModel | None = None,
) -> list[np.ndarray]:
    """Every joint solution (5,) in rad that puts the tool point at ``position`` (mm), best first.

    With ``pitch=None`` the steepest reachable pitch in [-pi/2, 0] is used (straight down if possible,
    tilting toward horizontal only as far as reach and the joint limits require). Order: by distance to
    ``q_ref`` if given, else elbow-up, elbow-down, flipped elbow-up, flipped elbow-down.
    Raises ``UnreachableError`` (with the reason) when no solution lies inside the joint limits.
    """
    model = model or default_model()
    g = _geometry(model)
    x, y, z = _check_target(position)
    roll = float(roll)
    if not math.isfinite(roll) or (pitch is not None and not math.isfinite(pitch)):
        raise ValueError(f"pitch and roll must be finite (rad), got pitch={pitch!r}, roll={roll!r}")
    if pitch is None:
        pitch = _search_pitch(model, g, x, y, z, roll)
    results = _solve_fixed(g, x, y, z, float(pitch), roll)
    found = [(b, q) for b, q, _ in results if q is not None]
    if not found:
        raise UnreachableError(_describe_failure(model, results, x, y, z, float(pitch)))
    return _order(found, q_ref)


def _feasible(g, x, y, z, pitch, roll) -> bool:
    return any(q is not None for _b, q, _ in _solve_fixed(g, x, y, z, pitch, roll))


def _search_pitch(model, g, x, y, z, roll) -> float:
    grid = np.linspace(PITCH_DOWN, 0.0, _PITCH_GRID)
    prev = None
    for k, p in enumerate(grid.tolist()):
        if _feasible(g, x, y, z, p, roll):
            if k == 0:
                return p
            lo, hi = prev, p  # lo infeasible, hi feasible
            for _ in range(_BISECT_ITERS):
                mid = 0.5 * (lo + hi)
                if _feasible(g, x, y, z, mid, roll):
                    hi = mid
                else:
                    lo = mid
            return hi
        prev = p
    down = _describe_failure(model, _solve_fixed(g, x, y, z, PITCH_DOWN, roll), x, y, z, PITCH_DOWN)
    flat = _describe_failure(model, _solve_fixed(g, x, y, z, 0.0, roll), x, y, z, 0.0)
    raise UnreachableError(f"no pitch between -90 and 0 deg reaches the target. {down}. {flat}.")


# ----------------------------------------------------------------------------------------------- batch


@dataclass(frozen=True)
class BatchSolution:
    """Batch IK result for N targets: ``q`` (N, 4, 5) rad, best first per row; ``valid`` (N, 4);
    ``pitch`` (N,) the pitch used. Invalid slots hold NaN and always come after the valid ones."""

    q: np.ndarray
    valid: np.ndarray
    pitch: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        """(N,) True where at least one solution exists."""
        return self.valid[:, 0]

    def best(self) -> np.ndarray:
        """(N, 5) first solution of each row (NaN rows where unreachable)."""
        return self.q[:, 0, :]


def _solve_fixed_batch(g: _Geometry, p: np.ndarray, pitch: np.ndarray, roll: np.ndarray):
    """Vectorised ``_solve_fixed``: q (N, 4, 5) clipped into limits, ok (N, 4)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    r = np.hypot(x, y)
    waist = np.where(r > 1e-9, np.arctan2(-x, y), 0.0)
    flipped = np.array([b[0] for b in BRANCHES])
    up = np.array([b[1] for b in BRANCHES])
    s = np.where(flipped, -r[:, None], r[:, None])
    phi = np.where(flipped, np.pi - pitch[:, None], pitch[:, None])
    q1 = np.where(flipped, wrap_angle(waist[:, None] + np.pi), waist[:, None])
    q5 = np.where(flipped, wrap_angle(roll[:, None] + np.pi), wrap_angle(roll)[:, None] + 0 * s)
    sw = s - g.lt * np.cos(phi)
    hw = z[:, None] - g.lt * np.sin(phi) - g.h0
    c = (sw * sw + hw * hw - g.l1 * g.l1 - g.l2 * g.l2) / (2 * g.l1 * g.l2)
    reach = (c <= 1 + _REACH_TOL) & (c >= -1 - _REACH_TOL)
    c = np.clip(c, -1.0, 1.0)
    psi = np.where(up, -np.arccos(c), np.arccos(c))
    a1 = np.arctan2(hw, sw) - np.arctan2(g.l2 * np.sin(psi), g.l1 + g.l2 * np.cos(psi))
    q2 = wrap_angle(g.beta - a1)
    q3 = wrap_angle(-psi - g.beta)
    q4 = wrap_angle(-phi - q2 - q3)
    q = np.stack([q1, q2, q3, q4, q5], -1)
    lo, hi = np.asarray(g.lower), np.asarray(g.upper)
    inside = np.all((q >= lo - _LIMIT_TOL) & (q <= hi + _LIMIT_TOL), -1)
    q = np.clip(q, lo, hi)
    ok = reach & inside
    # elbow-down equal to a valid elbow-up (full stretch) is the same solution: keep one
    same = np.max(np.abs(q[:, 1::2] - q[:, 0::2]), -1) < _SAME_TOL
    ok[:, 1::2] &= ~(same & ok[:, 0::2])
    return q, ok


def _broadcast(v, n: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (rad)")
    return arr


def _search_pitch_batch(g, p, roll) -> np.ndarray:
    n = len(p)
    grid = np.linspace(PITCH_DOWN, 0.0, _PITCH_GRID)
    k_pts = np.repeat(p, _PITCH_GRID, axis=0)
    _, ok = _solve_fixed_batch(g, k_pts, np.tile(grid, n), np.repeat(roll, _PITCH_GRID))
    feas = ok.any(-1).reshape(n, _PITCH_GRID)
    any_f = feas.any(-1)
    k = np.argmax(feas, axis=-1)
    out = np.where(any_f, grid[k], np.nan)
    need = any_f & (k > 0)
    if need.any():
        idx = np.nonzero(need)[0]
        lo, hi = grid[k[idx] - 1], grid[k[idx]]
        pp, rr = p[idx], roll[idx]
        for _ in range(_BISECT_ITERS):
            mid = 0.5 * (lo + hi)
            _, ok = _solve_fixed_batch(g, pp, mid, rr)
            f = ok.any(-1)
            hi = np.where(f, mid, hi)
            lo = np.where(f, lo, mid)
        out[idx] = hi
    return out


def inverse_batch(
    positions,
    pitch=None,
    roll=0.0,
    *,
    q_ref=None,
    model: RobotModel | None = None,
) -> BatchSolution:
    """Vectorised ``inverse`` over N targets (N, 3) mm; pitch / roll scalars or (N,) arrays (rad).

    Gives the same solutions, in the same order, as ``inverse`` on each row. Rows with no solution (or,
    with ``pitch=None``, no reachable pitch) have ``valid`` all False and NaN pitch; nothing is raised.
    """
    model = model or default_model()
    g = _geometry(model)
    p = np.asarray(positions, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"positions must be finite, of shape (N, 3) in mm; got shape {p.shape}")
    n = len(p)
    roll_a = _broadcast(roll, n, "roll")
    if pitch is None:
        pitch_a = _search_pitch_batch(g, p, roll_a)
    else:
        pitch_a = _broadcast(pitch, n, "pitch")
    solvable = np.isfinite(pitch_a)
    q, ok = _solve_fixed_batch(g, p, np.where(solvable, pitch_a, PITCH_DOWN), roll_a)
    ok &= solvable[:, None]
    if q_ref is None:
        key = np.broadcast_to(np.arange(4, dtype=float), ok.shape)
    else:
        ref = np.asarray(q_ref, dtype=float)
        key = np.abs(q - ref.reshape((-1, 1, 5)) if ref.ndim == 2 else q - ref).sum(-1)
    key = np.where(ok, key, np.inf)
    order = np.argsort(key, axis=-1, kind="stable")
    q = np.take_along_axis(q, order[..., None], axis=1)
    ok = np.take_along_axis(ok, order, axis=1)
    q = np.where(ok[..., None], q, np.nan)
    return BatchSolution(q=q, valid=ok, pitch=pitch_a)


def top_down_roll(position, block_yaw: float) -> float:
    """Wrist roll (rad, in [-pi/4, pi/4]) for a straight-down grasp of a cube with yaw ``block_yaw`` (rad).

    Pointing down, the jaw axis lies at world angle (waist - roll), waist = atan2(-x, y); a cube looks the
    same every pi/2, so the roll closest to zero that aligns the jaws with a pair of faces is chosen.
    """
    return float(top_down_rolls(np.array([float(position[0])]), np.array([float(position[1])]),
                                np.array([float(block_yaw)]))[0])


def top_down_rolls(x: np.ndarray, y: np.ndarray, block_yaw: np.ndarray) -> np.ndarray:
    """``top_down_roll`` over arrays of positions (mm) and yaws (rad)."""
    waist = np.where(np.hypot(x, y) > 1e-9, np.arctan2(-x, y), 0.0)
    return (waist - block_yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4

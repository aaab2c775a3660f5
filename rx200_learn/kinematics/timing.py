"""Motion timing: the paper's move-time rule and a faster limit-respecting profile, both trapezoidal.

A move between two joint vectors follows q(t) = q0 + (q1 - q0) s(t), with s a trapezoidal velocity profile
(accelerate for ``accel_time``, cruise, decelerate for ``accel_time``) — what a Dynamixel time-based profile
does with profile velocity = move time and profile acceleration = accel time. Times in s, angles in rad.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rx200_learn.kinematics.model import PaperTiming, RobotModel, default_model


def paper_move_time(q0, q1, timing: PaperTiming | None = None) -> tuple[float, float]:
    """(move time, accel time) by the paper's rule: T = max(k * max|q1 - q0|, T_min), t_acc = T / 6."""
    timing = timing or default_model().timing
    delta = float(np.max(np.abs(np.asarray(q1, float) - np.asarray(q0, float))))
    T = max(timing.seconds_per_radian * delta, timing.min_move_time)
    return T, timing.accel_fraction * T


MIN_MOVE_RAD = 1e-12  # a smaller joint change is no move (encoder steps are ~1.5e-3 rad)


def fast_move_time(q0, q1, velocity_limits, acceleration_limits) -> tuple[float, float]:
    """Shortest synchronised trapezoid (move time, accel time) keeping every joint inside its limits.

    All joints share one normalised profile s(t), so joint i peaks at |dq_i| / (T - t_a) rad/s and
    |dq_i| / (t_a (T - t_a)) rad/s^2. With Dv = max |dq_i| / v_i and Da = max |dq_i| / a_i the shortest
    T = (T - t_a) + t_a is a triangle (t_a = sqrt(Da)) when sqrt(Da) >= Dv, else a trapezoid with cruise
    (T - t_a = Dv, t_a = Da / Dv).
    """
    d = np.abs(np.asarray(q1, float) - np.asarray(q0, float))
    if float(np.max(d)) <= MIN_MOVE_RAD:  # no move (and no subnormal ramp whose peaks round above the limits)
        return 0.0, 0.0
    dv = float(np.max(d / np.asarray(velocity_limits, float)))
    da = float(np.max(d / np.asarray(acceleration_limits, float)))
    root = math.sqrt(da)
    if root >= dv:
        return 2.0 * root, root
    return dv + da / dv, da / dv


@dataclass(frozen=True)
class Segment:
    """One trapezoidal move from q0 to q1 (rad) lasting ``duration`` s with ``accel_time`` s ramps."""

    q0: np.ndarray
    q1: np.ndarray
    duration: float
    accel_time: float

    def _profile(self, t: np.ndarray):
        """Normalised (s, ds/dt, d2s/dt2) at times t (s, clipped to the segment)."""
        T, ta = self.duration, min(self.accel_time, self.duration / 2)
        t = np.clip(np.asarray(t, float), 0.0, T)
        if T <= 0.0:
            return np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        if ta <= 0.0:  # constant velocity (not produced by the planners, kept for completeness)
            return t / T, np.full_like(t, 1.0 / T), np.zeros_like(t)
        vc = 1.0 / (T - ta)
        acc = vc / ta
        rise, fall = t < ta, t > T - ta
        tail = T - t
        s = np.where(rise, 0.5 * acc * t**2, np.where(fall, 1.0 - 0.5 * acc * tail**2, vc * (t - 0.5 * ta)))
        v = np.where(rise, acc * t, np.where(fall, acc * tail, vc))
        a = np.where(rise, acc, np.where(fall, -acc, 0.0))
        return s, v, a

    def position(self, t) -> np.ndarray:
        s, _, _ = self._profile(t)
        return self.q0 + np.multiply.outer(s, self.q1 - self.q0)

    def velocity(self, t) -> np.ndarray:
        _, v, _ = self._profile(t)
        return np.multiply.outer(v, self.q1 - self.q0)

    def acceleration(self, t) -> np.ndarray:
        _, _, a = self._profile(t)
        return np.multiply.outer(a, self.q1 - self.q0)

    def peak_velocity(self) -> np.ndarray:
        """Per-joint peak |velocity| (rad/s)."""
        if self.duration <= 0:
            return np.zeros_like(self.q0)
        ta = min(self.accel_time, self.duration / 2)
        return np.abs(self.q1 - self.q0) / (self.duration - ta)

    def peak_acceleration(self) -> np.ndarray:
        """Per-joint peak |acceleration| (rad/s^2)."""
        ta = min(self.accel_time, self.duration / 2)
        if self.duration <= 0 or ta <= 0:
            return np.zeros_like(self.q0)
        return np.abs(self.q1 - self.q0) / (ta * (self.duration - ta))


@dataclass(frozen=True)
class Trajectory:
    """Waypoints joined by trapezoidal segments, stopping at each waypoint."""

    segments: tuple[Segment, ...]

    @property
    def duration(self) -> float:
        return float(sum(s.duration for s in self.segments))

    @property
    def start_times(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])[:-1]])

    def position(self, t) -> np.ndarray:
        """Joint positions (..., 5) at times t (s); before 0 the first waypoint, after the end the last."""
        t = np.asarray(t, float)
        starts = self.start_times
        idx = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)
        out = np.empty(t.shape + (len(self.segments[0].q0),))
        for k, seg in enumerate(self.segments):
            m = idx == k
            if np.any(m):
                out[m] = seg.position(t[m] - starts[k])
        return out

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """(times (K,), joint positions (K, 5)) at ``rate_hz``, including the final waypoint."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        n = int(math.floor(self.duration * rate_hz + 1e-9)) + 1
        t = np.arange(n) / rate_hz
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        return t, self.position(t)


def _waypoints(waypoints: Sequence) -> list[np.ndarray]:
    wps = [np.asarray(w, float) for w in waypoints]
    if len(wps) < 2:
        raise ValueError("a trajectory needs at least two waypoints")
    shape = wps[0].shape
    if any(w.shape != shape or w.ndim != 1 for w in wps) or not all(np.all(np.isfinite(w)) for w in wps):
        raise ValueError(f"waypoints must be finite joint vectors of one shape, got shapes {[w.shape for w in wps]}")
    return wps


def plan_paper(waypoints: Sequence, model: RobotModel | None = None) -> Trajectory:
    """Trajectory through joint waypoints timed by the paper's rule (at least 2 s a move)."""
    model = model or default_model()
    wps = _waypoints(waypoints)
    segs = [Segment(a, b, *paper_move_time(a, b, model.timing)) for a, b in zip(wps, wps[1:], strict=False)]
    return Trajectory(tuple(segs))


def plan_fast(waypoints: Sequence, model: RobotModel | None = None, velocity_scale: float = 1.0,
              acceleration_scale: float = 1.0) -> Trajectory:
    """Shortest trapezoidal trajectory through joint waypoints inside the (scaled) velocity and
    acceleration limits of the model. Scales in (0, 1] slow it down."""
    model = model or default_model()
    if not (0 < velocity_scale <= 1 and 0 < acceleration_scale <= 1):
        raise ValueError("velocity_scale and acceleration_scale must lie in (0, 1]")
    wps = _waypoints(waypoints)
    v = model.velocity_limits * velocity_scale
    a = model.acceleration_limits * acceleration_scale
    segs = [Segment(p, q, *fast_move_time(p, q, v, a)) for p, q in zip(wps, wps[1:], strict=False)]
    return Trajectory(tuple(segs))

"""Noise on the executed action, for DART-style expert data (Laskey et al. 2017, "DART: Noise Injection for
Robust Imitation Learning"): the arm executes the expert's joint targets plus Gaussian noise, the dataset records
the expert's own targets, so the data shows the expert's correction from the states a slightly-off policy visits.

``ExecutionNoise(env, joint_std, correlation_s=0)`` is a gym wrapper: ``step(a)`` steps the env with
``a[:5] + n_t`` (rad; the gripper command unchanged, the result clipped to the action space). ``n_t`` ~ N(0,
joint_std^2) per joint: independent per step for ``correlation_s`` = 0, else an Ornstein-Uhlenbeck process with that
correlation time (s), so the arm drifts off the expert's path (lags, leads, sideways) the way a learned policy's
compounding error does, instead of jittering about it. Each episode's noise is drawn from ``reset(seed=...)``'s
seed, so a recording is repeatable. ``fade_mm`` = (low, high) scales the noise with the commanded tool point's
height above the board (forward kinematics of the target): none below ``low``, all of it above ``high`` mm, so the
arm wanders in transit but the last approach to a grasp or a place stays the expert's (noise there mostly knocks
the cube over and the episode is dropped); replaying the recorded actions open loop does not reproduce its states
(they were not the executed ones).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

NOISE_STREAM = 13  # the noise's RNG stream next to the episode seed (other wrappers use other numbers)


class ExecutionNoise(gym.Wrapper):
    """Executes ``action[:5] + n_t`` rad, n_t stationary with std ``joint_std`` >= 0 (0: unchanged) and
    correlation time ``correlation_s`` >= 0 s (0: white) at ``control_hz`` steps per second."""

    def __init__(self, env, joint_std: float, correlation_s: float = 0.0, control_hz: float | None = None,
                 fade_mm: tuple[float, float] | None = None, robot=None):
        super().__init__(env)
        if not joint_std >= 0.0:
            raise ValueError(f"joint noise std must be >= 0 rad, got {joint_std!r}")
        if not correlation_s >= 0.0:
            raise ValueError(f"noise correlation time must be >= 0 s, got {correlation_s!r}")
        hz = float(control_hz or env.metadata.get("render_fps", 30))
        self.joint_std, self.correlation_s = float(joint_std), float(correlation_s)
        self.keep = float(np.exp(-1.0 / (hz * correlation_s))) if correlation_s > 0 else 0.0  # AR(1) coefficient
        if fade_mm is not None and not 0.0 <= fade_mm[0] < fade_mm[1]:
            raise ValueError(f"fade heights must satisfy 0 <= low < high mm, got {fade_mm!r}")
        self.fade_mm, self.robot = fade_mm, robot
        self.rng = np.random.default_rng(0)
        self.noise = np.zeros(5)
        self.executed: np.ndarray | None = None  # the last action the env stepped with

    def reset(self, *, seed: int | None = None, options=None):
        self.rng = np.random.default_rng([0 if seed is None else int(seed), NOISE_STREAM])
        self.noise = self.rng.normal(0.0, self.joint_std, 5)  # start in the stationary distribution
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        a = np.array(action, np.float32, copy=True)
        if self.joint_std > 0.0:
            k = self.keep
            self.noise = k * self.noise + np.sqrt(1.0 - k * k) * self.rng.normal(0.0, self.joint_std, 5)
            a[:5] += (self.noise * self.scale(a)).astype(np.float32)
            space = self.env.action_space
            if isinstance(space, gym.spaces.Box):
                a = np.clip(a, space.low, space.high).astype(np.float32)
        self.executed = a
        return self.env.step(a)

    def scale(self, action) -> float:
        """The share of the noise applied at this commanded action (1 without ``fade_mm``)."""
        if self.fade_mm is None:
            return 1.0
        from rx200_learn.kinematics import forward

        z = float(forward(np.asarray(action[:5], float), self.robot)[2, 3])
        lo, hi = self.fade_mm
        return float(np.clip((z - lo) / (hi - lo), 0.0, 1.0))

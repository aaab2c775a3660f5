"""One recorded episode: the shared rollout loop (``rx200_learn.envs.rollout.run_policy``) with a tap on the
backend that turns every control step into one dataset frame (the observation before the step, the action, the
step's reward / success) and marks the last frame done."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.data.features import make_frame
from rx200_learn.envs.rollout import SETTLE_STEPS, run_policy


@dataclass
class EpisodeOutcome:
    """seed, success and score at the end, frames written, simulated and wall seconds, the failure reason, the
    instruction, the actions sent (T, 6) and a wall-time breakdown (s): reset, policy, env step, frame writing."""

    seed: int
    success: bool
    score: float
    frames: int
    sim_seconds: float
    wall_seconds: float
    reason: str
    instruction: str
    actions: np.ndarray
    timing: dict = field(default_factory=dict)


class _Tap:
    """Wraps a backend (gym env or real arm): remembers the observation before each step and times reset / step."""

    def __init__(self, backend, fps: float):
        self.backend, self.fps = backend, fps
        self.obs = None
        self.obs_info: dict = {}  # the info returned with self.obs (the sim's truth_state)
        self.last = None
        self.instruction = ""
        self.t_reset = self.t_step = 0.0

    @property
    def unwrapped(self):
        return self.backend.unwrapped

    @property
    def metadata(self):
        return getattr(self.backend, "metadata", {"render_fps": self.fps})

    def reset(self, **kw):
        t = time.perf_counter()
        self.obs, info = self.backend.reset(**kw)
        self.obs_info = info
        self.instruction = str(info.get("task") or getattr(self.unwrapped, "task_description", "") or "")
        self.t_reset += time.perf_counter() - t
        return self.obs, info

    def step(self, action):
        t = time.perf_counter()
        nobs, reward, terminated, truncated, info = self.backend.step(action)
        self.t_step += time.perf_counter() - t
        self.last = (self.obs, self.obs_info, reward, info)
        self.obs, self.obs_info = nobs, info
        return nobs, reward, terminated, truncated, info


def run_episode(backend, make_policy: Callable, seed: int, fps: float, features: dict,
                on_frame: Callable[[dict], None], settle_steps: int = SETTLE_STEPS,
                post_success_steps: int = 0) -> EpisodeOutcome:
    """Run one episode with ``run_policy`` (``post_success_steps``: frames kept after the task is solved);
    ``on_frame(frame)`` receives each dataset frame in order (a frame is handed on once the next step shows it was
    not the last)."""
    tap = _Tap(backend, fps)
    actions: list[np.ndarray] = []
    pending: list[tuple] = []
    t_write = 0.0

    def emit(done: bool) -> None:
        nonlocal t_write
        t = time.perf_counter()
        obs, obs_info, action, reward, info = pending.pop()
        on_frame(make_frame(obs, action, float(reward), done, bool(info.get("is_success", False)),
                            tap.instruction, features, obs_info.get("truth_state")))
        t_write += time.perf_counter() - t

    def on_step(_next_obs, action, _info):
        if pending:
            emit(False)
        obs, obs_info, reward, info = tap.last
        pending.append((obs, obs_info, np.asarray(action, np.float32), reward, info))
        actions.append(np.asarray(action, np.float32))

    t0 = time.perf_counter()
    r = run_policy(tap, make_policy, seed, settle_steps=settle_steps, on_step=on_step,
                   post_success_steps=post_success_steps)
    if pending:
        emit(True)
    wall = time.perf_counter() - t0
    timing = {"reset_s": tap.t_reset, "env_step_s": tap.t_step, "write_s": t_write,
              "policy_s": wall - tap.t_reset - tap.t_step - t_write}
    return EpisodeOutcome(r.seed, r.success, r.score, r.steps, r.steps / float(fps), wall, r.reason,
                          tap.instruction, np.stack(actions) if actions else np.zeros((0, 6), np.float32), timing)

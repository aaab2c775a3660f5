"""One recorded episode: a Policy drives a backend from a seeded reset until success, the time limit, or the
policy being done (then ``settle_steps`` more steps for the blocks to come to rest, as the expert runner does).
Every control step becomes one dataset frame (the observation before the step, the action, its outcome)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.data.features import make_frame
from rx200_learn.policies.base import is_done
from scripted_experts.runner import SETTLE_STEPS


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


def run_episode(backend, make_policy: Callable, seed: int, fps: float, features: dict,
                on_frame: Callable[[dict], None], settle_steps: int = SETTLE_STEPS,
                on_step: Callable[[dict, np.ndarray, dict], None] | None = None) -> EpisodeOutcome:
    """Run one episode; ``make_policy()`` is called after the reset (experts read the episode from the env).
    ``on_frame(frame)`` receives each dataset frame; ``on_step(obs, action, info)`` (optional) each step."""
    t0 = time.perf_counter()
    obs, info = backend.reset(seed=seed)
    policy = make_policy()
    policy.reset(seed)
    settle = int(getattr(policy, "settle_steps", settle_steps))
    instruction = str(info.get("task") or getattr(backend.unwrapped, "task_description", "") or "")
    t_policy = t_env = t_write = 0.0
    t_reset = time.perf_counter() - t0
    actions, steps, after_done = [], 0, 0
    while True:
        a = time.perf_counter()
        action = np.asarray(policy.select_action(obs), np.float32).reshape(6)
        b = time.perf_counter()
        nobs, reward, terminated, truncated, info = backend.step(action)
        c = time.perf_counter()
        steps += 1
        stop = bool(terminated or truncated)
        if is_done(policy):
            after_done += 1
            stop = stop or after_done > settle
        on_frame(make_frame(obs, action, float(reward), stop, bool(info.get("is_success", False)), instruction,
                            features))
        if on_step is not None:
            on_step(nobs, action, info)
        t_policy, t_env, t_write = t_policy + b - a, t_env + c - b, t_write + time.perf_counter() - c
        actions.append(action)
        obs = nobs
        if stop:
            break
    success = bool(info.get("is_success", False))
    reason = str(info.get("reason", ""))
    if not success and not reason:
        reason = "time limit" if truncated else "policy finished without success"
    log = getattr(policy, "log", None)
    if log and not success:
        reason = f"{reason}; expert: {log[-1]}"
    return EpisodeOutcome(int(seed), success, float(info.get("score", 0.0)), steps, steps / float(fps),
                          time.perf_counter() - t0, reason, instruction, np.stack(actions),
                          {"reset_s": t_reset, "policy_s": t_policy, "env_step_s": t_env, "write_s": t_write})

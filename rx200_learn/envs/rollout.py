"""One seeded episode of any policy in an rx200 env: the loop every evaluator, recorder and demo shares.

A policy is anything with ``reset(seed)`` and ``select_action(obs) -> (6,)``. The episode ends at success (or
``post_success_steps`` steps later: recordings keep the expert's release and retreat, so a learned policy sees what
follows the last grasp or place), at the time limit, or when the policy's optional ``done`` flag is set (after
``settle_steps`` more steps for the blocks to come to rest). Optional ``failures`` / ``moves`` counters and a
``log`` (list of str) are reported (the scripted expert has them).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

SETTLE_STEPS = 15  # env steps a done policy waits for the blocks to come to rest before the episode ends


@dataclass(frozen=True)
class EpisodeRecord:
    """seed; success and score at the end; env steps; simulated and wall seconds; why it failed ('' on success);
    the policy's own failure and move counters (0 when it keeps none)."""

    seed: int
    success: bool
    score: float
    steps: int
    sim_seconds: float
    wall_seconds: float
    reason: str
    failures: int
    moves: int


def run_policy(env, make_policy: Callable[[], object], seed: int, settle_steps: int = SETTLE_STEPS,
               on_step: Callable[[dict, np.ndarray, dict], None] | None = None,
               post_success_steps: int = 0) -> EpisodeRecord:
    """Reset ``env`` with ``seed``, build the policy with ``make_policy()`` (after the reset: experts read the
    episode's goal from the env), and step until success (plus ``post_success_steps`` more steps), the time limit,
    or the policy being done and settled. ``on_step(obs, action, info)`` sees every step. The episode is a success
    if the last step is one: a success undone in the steps after it is a failure that says so."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy = make_policy()
    policy.reset(seed)
    steps, after_done, solved_at = 0, 0, None
    while True:
        action = np.asarray(policy.select_action(obs), np.float32).reshape(6)
        obs, _reward, terminated, truncated, info = env.step(action)
        steps += 1
        if on_step is not None:
            on_step(obs, action, info)
        if terminated and info.get("is_success") and solved_at is None:
            solved_at = steps
        if truncated or (terminated and solved_at is None):  # the time limit, or an end that is not a success
            break
        if solved_at is not None and steps - solved_at >= post_success_steps:
            break
        if getattr(policy, "done", False):
            after_done += 1
            if after_done > settle_steps:
                break
    success = bool(info.get("is_success"))
    reason = "" if success else str(info.get("reason", ""))
    if not success and not reason:
        reason = "time limit" if truncated else "policy finished without success"
    if not success and solved_at is not None:
        reason = f"solved at step {solved_at}, undone within the {post_success_steps} steps after: {reason}"
    log = getattr(policy, "log", None)
    if log and not success:
        reason = f"{reason}; policy: {log[-1]}"
    control_hz = getattr(env.unwrapped, "control_hz", None)
    if control_hz is None:
        control_hz = getattr(env, "metadata", {}).get("render_fps", 30)
    return EpisodeRecord(int(seed), success, float(info.get("score", 0.0)), steps, steps / float(control_hz),
                         time.perf_counter() - t0, reason, int(getattr(policy, "failures", 0)),
                         int(getattr(policy, "moves", 0)))

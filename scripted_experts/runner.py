"""Run the scripted expert in an rx200_learn env: ``make_expert(env)`` and ``run_episode(env, expert, seed)``."""

from __future__ import annotations

import time
from dataclasses import dataclass

from scripted_experts.expert import ExpertConfig, ScriptedExpert
from scripted_experts.perception import CameraPerception, OraclePerception, SimCamera
from scripted_experts.strategies import strategy_for

SETTLE_STEPS = 15  # env steps the expert waits, done, for the blocks to come to rest before giving up


def make_expert(env, oracle: bool = False, config: ExpertConfig | None = None) -> ScriptedExpert:
    """The expert for the env's current episode (call after env.reset). ``oracle=True`` swaps the camera for
    the simulator's true poses (ablations only)."""
    u = env.unwrapped
    world = u.world
    perception = OraclePerception(world, world.board) if oracle else CameraPerception(SimCamera(world), world.board)
    cfg = config or ExpertConfig(control_hz=float(u.metadata.get("render_fps", 30)))
    return ScriptedExpert(strategy_for(u.task, u.episode), perception, cfg, world.robot)


@dataclass(frozen=True)
class EpisodeRecord:
    seed: int
    success: bool
    score: float
    steps: int
    sim_seconds: float
    wall_seconds: float
    reason: str
    expert_failures: int
    expert_moves: int


def run_episode(env, seed: int, oracle: bool = False, on_step=None) -> EpisodeRecord:
    """One seeded episode with a fresh expert; stops on success, at the time limit, or when the expert is done
    and the task still fails after the blocks had time to settle."""
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    expert = make_expert(env, oracle)
    expert.reset(seed)
    steps, after_done = 0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        action = expert.select_action(obs)
        obs, _reward, terminated, truncated, info = env.step(action)
        steps += 1
        if on_step:
            on_step(obs, action, info)
        if expert.done:
            after_done += 1
            if after_done > SETTLE_STEPS:
                break
    world = env.unwrapped.world
    reason = info.get("reason", "")
    if not info.get("is_success") and not reason:
        reason = "time limit" if truncated else "expert finished without success"
    if expert.log and not info.get("is_success"):
        reason = f"{reason}; expert: {expert.log[-1]}"
    return EpisodeRecord(seed, bool(info.get("is_success")), float(info.get("score", 0.0)), steps, world.time,
                         time.perf_counter() - t0, reason, expert.failures, expert.moves)

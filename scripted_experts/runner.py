"""Run the scripted expert in an rx200_learn env: ``make_expert(env)`` and ``run_episode(env, seed)``."""

from __future__ import annotations

from rx200_learn.envs.rollout import SETTLE_STEPS, EpisodeRecord, run_policy
from rx200_learn.errors import ConfigError
from scripted_experts.expert import ExpertConfig, ScriptedExpert
from scripted_experts.perception import CameraPerception, OraclePerception, SimCamera
from scripted_experts.strategies import strategy_for

__all__ = ["SETTLE_STEPS", "EpisodeRecord", "make_expert", "run_episode"]


def make_expert(env, oracle: bool = False, config: ExpertConfig | None = None, skill=None) -> ScriptedExpert:
    """The expert for the env's current episode (call after env.reset). ``oracle=True`` swaps the camera for
    the simulator's true poses (ablations only). ``skill``: a Policy on click_to_grab observations that carries
    out the expert's moves (scripted_experts.skill; the env must give the perceived object state)."""
    u = env.unwrapped
    world = u.world
    perception = OraclePerception(world, world.board) if oracle else CameraPerception(SimCamera(world), world.board)
    cfg = config or ExpertConfig(control_hz=float(u.metadata.get("render_fps", 30)))
    strategy = strategy_for(u.task, u.episode)
    if skill is None:
        return ScriptedExpert(strategy, perception, cfg, world.robot)
    from scripted_experts.skill import SkillExpert

    if getattr(u, "env_state", None) != "perceived":
        raise ConfigError(f"the skill reads the perceived object state; the env gives env_state="
                          f"{getattr(u, 'env_state', None)!r}: make it with env_state='perceived'")
    return SkillExpert(strategy, perception, skill, u.max_blocks, u.goal_size, cfg, world.robot)


def run_episode(env, seed: int, oracle: bool = False, on_step=None) -> EpisodeRecord:
    """One seeded episode with a fresh expert (see rx200_learn.envs.rollout.run_policy)."""
    return run_policy(env, lambda: make_expert(env, oracle), seed, on_step=on_step)

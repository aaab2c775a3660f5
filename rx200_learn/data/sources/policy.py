"""Sources that run a learned checkpoint: ``policy`` (a LeRobot checkpoint drives the arm), ``skill`` (the expert's
task plan, each move carried out by a learned click_to_grab checkpoint) and ``dagger`` (the checkpoint drives for a
random number of steps, then the expert takes over and is recorded)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rx200_learn.data.sources.base import Source, SourceConfig, require_sim
from rx200_learn.errors import ConfigError


# ---------------------------------------------------------------------------------------------------- policy
@SourceConfig.register_subclass("policy")
@dataclass
class PolicySourceConfig(SourceConfig):
    path: str = ""  # a pretrained LeRobot policy directory (lerobot-train's checkpoints/<step>/pretrained_model)
    device: str = "cpu"

    def check(self, backend_type: str) -> None:
        if not self.path:
            raise ConfigError("--source.type=policy needs --source.path=CHECKPOINT/pretrained_model")
        from rx200_learn.policies.lerobot_policy import checkpoint_config

        checkpoint_config(self.path, "--source.path")

    def build(self):
        return PolicySource(self.path, self.device)


class PolicySource(Source):
    name = "policy"

    def __init__(self, path: str, device: str = "cpu"):
        from rx200_learn.policies.lerobot_policy import LeRobotPolicy

        self.adapter = LeRobotPolicy(path, device)
        self.name = f"policy:{Path(path).resolve()}"

    def policy(self, backend, seed, index):
        self.adapter.task = getattr(backend.unwrapped, "task_description", "")
        return self.adapter


# ---------------------------------------------------------------------------------------------------- skill
@SourceConfig.register_subclass("skill")
@dataclass
class SkillSourceConfig(SourceConfig):
    path: str = ""  # the click_to_grab checkpoint that carries out each move (default: models/click_to_grab_act)
    device: str = "cpu"
    temporal_ensemble_coeff: float | None = None  # ACT: predict every step, average the chunks (default: as saved)

    def spec(self):
        from rx200_learn.policies.factory import PolicySpec

        return PolicySpec(type="skill", path=self.path, device=self.device,
                          temporal_ensemble_coeff=self.temporal_ensemble_coeff)

    def check(self, backend_type: str) -> None:
        if backend_type != "sim":
            raise ConfigError("--source.type=skill runs the expert's plan with the simulator's camera; use "
                              "--backend=sim")
        self.spec().check()

    def check_env_state(self, env_state: str) -> None:
        self.spec().env_kwargs(env_state)  # the skill reads the perceived object state

    def build(self):
        return SkillSource(self.spec())


class SkillSource(Source):
    """The expert's task plan, each move carried out by a learned click_to_grab skill (scripted_experts.skill)."""

    def __init__(self, spec):
        self.spec, self.name = spec, spec.label
        self._made: tuple[int, object] | None = None  # (id of the backend, its policy factory)

    def policy(self, backend, seed, index):
        require_sim("skill", backend)
        if self._made is None or self._made[0] != id(backend):
            self._made = (id(backend), self.spec.factory(backend))
        return self._made[1]()


# ---------------------------------------------------------------------------------------------------- dagger
@SourceConfig.register_subclass("dagger")
@dataclass
class DaggerSourceConfig(SourceConfig):
    path: str = ""  # the learned policy whose states are labelled (a pretrained_model folder)
    device: str = "cpu"
    prefix_steps: list[int] = field(default_factory=lambda: [15, 150])  # the policy acts k ~ U[low, high] steps
    n_action_steps: int | None = None  # actions the policy executes per predicted chunk (default: the checkpoint's)
    temporal_ensemble_coeff: float | None = None  # ACT: predict every step, average the chunks (default: as saved)

    def check(self, backend_type: str) -> None:
        if backend_type != "sim":
            raise ConfigError("--source.type=dagger runs the learned policy and the expert in the simulator; use "
                              "--backend=sim")
        PolicySourceConfig(self.path, self.device).check(backend_type)
        if len(self.prefix_steps) != 2 or not 0 <= self.prefix_steps[0] <= self.prefix_steps[1]:
            raise ConfigError(f"--source.prefix_steps='[low, high]' with 0 <= low <= high, got {self.prefix_steps}")
        if self.n_action_steps is not None or self.temporal_ensemble_coeff is not None:
            from rx200_learn.policies.factory import PolicySpec

            PolicySpec(type="lerobot", path=self.path, n_action_steps=self.n_action_steps,
                       temporal_ensemble_coeff=self.temporal_ensemble_coeff).check()

    def build(self):
        return DaggerSource(self.path, self.device, tuple(self.prefix_steps), self.n_action_steps,
                            self.temporal_ensemble_coeff)


class DaggerSource(Source):
    """The expert recorded from where the learned policy left the arm (rx200_learn.policies.takeover)."""

    def __init__(self, path: str, device: str = "cpu", prefix_steps: tuple[int, int] = (15, 150),
                 n_action_steps: int | None = None, temporal_ensemble_coeff: float | None = None):
        from rx200_learn.policies.lerobot_policy import LeRobotPolicy

        self.learner = LeRobotPolicy(path, device, n_action_steps=n_action_steps,
                                     temporal_ensemble_coeff=temporal_ensemble_coeff)
        self.n_action_steps, self.temporal_ensemble_coeff = n_action_steps, temporal_ensemble_coeff
        self.prefix_steps = prefix_steps
        self.name = f"dagger:{Path(path).resolve()}"
        self._wrapped = None

    def wrap(self, backend):
        from rx200_learn.policies.takeover import PolicyPrefix

        self.learner.task = getattr(backend.unwrapped, "task_description", "")
        self._wrapped = PolicyPrefix(backend, self.learner, self.prefix_steps)
        return self._wrapped

    def policy(self, backend, seed, index):
        require_sim("dagger", backend)
        from scripted_experts.runner import make_expert

        return make_expert(backend)

    def episode_info(self) -> dict:
        info = {"prefix_steps": self._wrapped.prefix_steps if self._wrapped is not None else 0}
        if self.n_action_steps is not None:
            info["n_action_steps"] = self.n_action_steps
        if self.temporal_ensemble_coeff is not None:
            info["temporal_ensemble_coeff"] = self.temporal_ensemble_coeff
        return info


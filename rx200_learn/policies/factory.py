"""``PolicySpec`` (the ``--policy.*`` flags of rx200-eval and friends) -> a Policy for an env.

Types: ``expert`` (the scripted expert through the camera; ``oracle=true`` for ground truth, ablations only),
``lerobot`` (a pretrained LeRobot checkpoint, ``path`` = .../pretrained_model), ``skill`` (the expert's task plan,
each move carried out by a click_to_grab checkpoint, scripted_experts.skill; ``path`` defaults to the shipped
models/click_to_grab_act), ``replay`` (open loop: the actions recorded for the same task, level and seed in the
dataset at ``path``), ``random`` and ``hold`` baselines.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from rx200_learn.errors import ConfigError
from rx200_learn.schema import IMAGE_KEY

POLICY_TYPES = ("expert", "lerobot", "skill", "replay", "random", "hold")
CHECKPOINT_TYPES = ("lerobot", "skill")  # the types that run a LeRobot checkpoint
SHIPPED_CHECKPOINT = Path(__file__).resolve().parents[2] / "models" / "click_to_grab_act"  # shipped ACT


@dataclass
class PolicySpec:
    type: str = "expert"  # expert | lerobot | skill | replay | random | hold
    oracle: bool = False  # expert: true block poses instead of the camera (ablation)
    path: str = ""  # lerobot, skill: a pretrained_model folder; replay: a recorded dataset's root
    device: str = "cpu"  # lerobot, skill: torch device
    repo_id: str = "local/replay"  # replay: the dataset's repo id (local)
    n_action_steps: int | None = None  # lerobot, skill: actions executed per predicted chunk (default: checkpoint's)
    temporal_ensemble_coeff: float | None = None  # lerobot, skill ACT: predict every step, average the chunks

    @property
    def checkpoint(self) -> str:
        """The checkpoint folder a lerobot or skill policy runs (skill: the shipped click_to_grab ACT by default)."""
        return self.path or (str(SHIPPED_CHECKPOINT) if self.type == "skill" else "")

    @property
    def label(self) -> str:
        """A short name for tables: expert, expert_oracle, lerobot:<type>:<folder>[:k<n_action_steps>][:te<coeff>]
        (the checkpoint's folder, or its step folder for OUT/checkpoints/STEP/pretrained_model), skill:<type>:<folder>
        [...] likewise, replay, random, hold."""
        if self.type == "expert":
            return "expert_oracle" if self.oracle else "expert"
        if self.type in CHECKPOINT_TYPES:
            folder = Path(self.checkpoint).resolve()  # OUT/checkpoints/024000/pretrained_model -> 024000
            folder = folder.parent if folder.name == "pretrained_model" else folder
            label = f"{self.type}:{_checkpoint_config(self.checkpoint).get('type', '?')}:{folder.name}"
            label = label if self.n_action_steps is None else f"{label}:k{self.n_action_steps}"
            return label if self.temporal_ensemble_coeff is None else f"{label}:te{self.temporal_ensemble_coeff:g}"
        return self.type

    def check(self) -> None:
        """Raise ConfigError before any work if the spec cannot be built."""
        if self.type not in POLICY_TYPES:
            raise ConfigError(f"--policy.type must be one of {list(POLICY_TYPES)}, got {self.type!r}")
        if self.type in CHECKPOINT_TYPES:
            cfg = _checkpoint_config(self.checkpoint)
            if self.type == "skill":
                _check_skill(self.checkpoint, cfg)
            if self.n_action_steps is not None:
                chunk = cfg.get("chunk_size")  # ACT; Diffusion executes at most horizon - n_obs_steps + 1
                if chunk is None and "horizon" in cfg:
                    chunk = int(cfg["horizon"]) - int(cfg.get("n_obs_steps", 1)) + 1
                if "n_action_steps" not in cfg:
                    raise ConfigError(f"--policy.n_action_steps: a {cfg.get('type')} checkpoint has no action chunks")
                if not 1 <= self.n_action_steps <= (chunk or self.n_action_steps):
                    raise ConfigError(f"--policy.n_action_steps={self.n_action_steps}: must be in [1, {chunk}] (the "
                                      f"checkpoint predicts {chunk} usable actions per chunk)")
            if self.temporal_ensemble_coeff is not None:
                if "temporal_ensemble_coeff" not in cfg:
                    raise ConfigError(f"--policy.temporal_ensemble_coeff: a {cfg.get('type')} checkpoint has no "
                                      f"temporal ensembling (ACT has)")
                if self.n_action_steps not in (None, 1):
                    raise ConfigError("--policy.temporal_ensemble_coeff predicts every step: leave out "
                                      "--policy.n_action_steps or set it to 1")
        elif self.n_action_steps is not None or self.temporal_ensemble_coeff is not None:
            raise ConfigError("--policy.n_action_steps and --policy.temporal_ensemble_coeff are for "
                              "--policy.type=lerobot or skill")
        if self.type == "replay":
            from rx200_learn.data.integrity import read_info
            from rx200_learn.data.store import is_dataset, read_records

            if not self.path or not is_dataset(self.path):
                raise ConfigError(f"--policy.path={self.path!r} is not a recorded dataset (no meta/info.json); "
                                  f"replay needs the dataset the actions come from")
            read_info(self.path)
            read_records(self.path)

    def env_kwargs(self, env_state: str = "perceived") -> dict:
        """Env settings the policy needs: pixels only for policies that look at them, at the checkpoint's size; the
        ``env_state`` kind for a checkpoint (the others do not read environment_state: they get the truth layout,
        which costs no render)."""
        if self.type == "skill":
            if env_state != "perceived":
                raise ConfigError(f"--policy.type=skill reads the perceived object state; --env_state={env_state} "
                                  f"cannot be used with it")
            return {"render_pixels": False, "env_state": "perceived"}
        if self.type != "lerobot":
            return {"render_pixels": False, "env_state": "truth"}
        feats = _checkpoint_config(self.path).get("input_features", {})
        extra = sorted(k for k in feats if k.startswith("observation.images.") and k != IMAGE_KEY)
        if extra:
            raise ConfigError(f"{self.path}: the checkpoint reads {extra}; rx200 envs provide only {IMAGE_KEY}")
        if IMAGE_KEY not in feats:
            return {"render_pixels": False, "env_state": env_state}
        _c, h, w = feats[IMAGE_KEY]["shape"]
        return {"obs_width": int(w), "obs_height": int(h), "obs_crop": Fraction(w, h) != Fraction(16, 9),
                "env_state": env_state}

    def factory(self, env) -> Callable[[], object]:
        """``make_policy()`` for one env, called after each reset (adapters that are costly to load are loaded
        once here and reused across episodes)."""
        u = env.unwrapped
        if self.type == "expert":
            from scripted_experts.runner import make_expert

            return lambda: make_expert(env, self.oracle)
        if self.type == "lerobot":
            from rx200_learn.policies.lerobot_policy import LeRobotPolicy

            adapter = LeRobotPolicy(self.path, self.device, n_action_steps=self.n_action_steps,
                                    temporal_ensemble_coeff=self.temporal_ensemble_coeff,
                                    max_blocks=getattr(u, "max_blocks", None), env_state=getattr(u, "env_state", None),
                                    goal_size=getattr(u, "goal_size", None))

            def lerobot():
                adapter.task = u.task_description
                return adapter
            return lerobot
        if self.type == "skill":
            from rx200_learn.policies.lerobot_policy import LeRobotPolicy
            from scripted_experts.runner import make_expert
            from scripted_experts.skill import SKILL_GOAL_SIZE

            _check_skill(self.checkpoint, _checkpoint_config(self.checkpoint), getattr(u, "max_blocks", None))
            skill = LeRobotPolicy(self.checkpoint, self.device, task="click_to_grab",
                                  n_action_steps=self.n_action_steps,
                                  temporal_ensemble_coeff=self.temporal_ensemble_coeff,
                                  max_blocks=getattr(u, "max_blocks", None), env_state="perceived",
                                  goal_size=SKILL_GOAL_SIZE)
            return lambda: make_expert(env, skill=skill)
        if self.type == "replay":
            return _replay_factory(self.path, self.repo_id, env)
        if self.type == "random":
            from rx200_learn.policies.baselines import RandomPolicy

            return lambda: RandomPolicy(env.action_space.low, env.action_space.high)
        from rx200_learn.policies.baselines import HoldPolicy

        return HoldPolicy


def _check_skill(path: str, cfg: dict, max_blocks: int | None = None) -> None:
    """ConfigError unless the checkpoint reads what the skill gives it: the joint state and a perceived
    click_to_grab environment_state (for ``max_blocks`` slots when given; with the grasp poses or without), no
    images."""
    from rx200_learn.envs.state_layout import environment_state_size
    from scripted_experts.skill import SKILL_GOAL_SIZE

    feats = cfg.get("input_features", {})
    images = sorted(k for k in feats if k.startswith("observation.images."))
    size = (feats.get("observation.environment_state") or {}).get("shape", [None])[0]
    blocks = [max_blocks] if max_blocks else range(1, 65)
    sizes = {environment_state_size(b, SKILL_GOAL_SIZE, "perceived", True, False, grasp): b
             for b in blocks for grasp in (False, True)}
    if images or size not in sizes:
        raise ConfigError(f"--policy.path={path}: a skill checkpoint reads observation.state and the perceived "
                          f"click_to_grab observation.environment_state ({', '.join(map(str, sorted(sizes)[:3]))} "
                          f"... values), no images; this one reads {sorted(feats)} (environment_state of {size}): "
                          f"train it with rx200-train --inputs=state,environment_state on a click_to_grab dataset")


def _checkpoint_config(path: str) -> dict:
    from rx200_learn.policies.lerobot_policy import checkpoint_config

    return checkpoint_config(path)


def _replay_factory(root: str, repo_id: str, env) -> Callable[[], object]:
    """Replays the recorded episode whose task, level and seed match the env's current episode."""
    from rx200_learn.data.store import read_records
    from rx200_learn.policies.replay import ReplayPolicy, episode_actions

    u = env.unwrapped
    index = {(r["task"], int(r["level"]), int(r["seed"])): int(r["episode_index"]) for r in read_records(root)}

    def replay():
        key = (u.task.name, u.task.level, u.episode.seed)
        if key not in index:
            raise ConfigError(f"{root}: no recorded episode for task {key[0]} level {key[1]} seed {key[2]}; "
                              f"evaluate replay on the seeds the dataset was recorded with")
        return ReplayPolicy(episode_actions(root, index[key], repo_id))
    return replay

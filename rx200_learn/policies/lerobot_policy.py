"""A LeRobot checkpoint (e.g. ``lerobot-train`` output ``.../checkpoints/last/pretrained_model``) as a Policy.

Loaded offline with LeRobot's inference recipe: config + policy class + the saved pre/post-processors.
Observations are the env's (``pixels/overhead`` HWC uint8, ``agent_pos``, optional ``environment_state``),
converted with ``lerobot.envs.utils.preprocess_observation``; only the features the checkpoint was trained on
are passed. Actions come back as (6,) float32 in the env's units (rad, gripper 0..1). A checkpoint trained with
``rx200-train --inputs=...,tool`` expects environment_state with the tool features appended (``...,tool,near``: and
their near-field group), one trained with ``...,grasp`` the grasp-pose features last; when the env does not append
them (``tool_state=False``, ``near_field=False`` or ``grasp_state=False``) the adapter does, with the same
functions, the layout told apart by the checkpoint's environment_state size (the perceived layout holds the tool
features: only their near-field group is appended to it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from rx200_learn.errors import ConfigError

WEIGHTS_FILE = "model.safetensors"


def checkpoint_config(path: str | Path, flag: str = "--policy.path") -> dict:
    """The ``config.json`` of a LeRobot pretrained_model folder, checked to name a policy type and to sit beside
    its weights; ConfigError naming the file and the fix otherwise."""
    path = Path(path) if str(path) else None
    hint = "pass e.g. OUT/checkpoints/last/pretrained_model from rx200-train / lerobot-train"
    if path is None or not (path / "config.json").is_file():
        raise ConfigError(f"{flag}={str(path or '')!r}: not a LeRobot pretrained policy folder (no config.json); "
                          f"{hint}")
    try:
        cfg = json.loads((path / "config.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{flag}={path}: {path / 'config.json'} is not readable JSON ({exc}); the checkpoint is "
                          f"damaged: copy it again or {hint}") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("type"), str):
        raise ConfigError(f"{flag}={path}: {path / 'config.json'} names no policy type (a partial config); the "
                          f"checkpoint is damaged: copy it again or {hint}")
    if not (path / WEIGHTS_FILE).is_file():
        raise ConfigError(f"{flag}={path}: no {WEIGHTS_FILE} (the policy's weights) beside config.json; the "
                          f"checkpoint is incomplete: copy it again or {hint}")
    return cfg


class LeRobotPolicy:
    """Policy protocol over a pretrained LeRobot policy directory (config.json + model.safetensors +
    processor files). ``device`` as torch names it ("cpu", "cuda"). ``task`` is the language instruction given
    to language-conditioned policies when the observation carries none. ``n_action_steps`` overrides how many
    actions of each predicted chunk are executed before the next prediction (ACT, Diffusion; None: as its config
    says; more than 1 turns off the temporal ensembling a config names).
    ``temporal_ensemble_coeff`` (ACT) predicts a chunk every step and executes the exponentially weighted mean of
    the overlapping chunks' actions for this step (weights exp(-coeff * i), i = 0 for the oldest; ACT paper).
    ``max_blocks``: the env's block slots in environment_state (where the goal vector starts, for the tool features;
    default: the envs' default); ``goal_size``: the length of the task's goal vector (for the grasp-pose features;
    None: a checkpoint that expects them is refused)."""

    def __init__(self, path: str | Path, device: str = "cpu", task: str = "", n_action_steps: int | None = None,
                 temporal_ensemble_coeff: float | None = None, max_blocks: int | None = None,
                 env_state: str | None = None, goal_size: int | None = None):
        path = Path(path)
        checkpoint_config(path)
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        from rx200_learn.envs import tool_action  # noqa: F401  (a tool-space checkpoint's postprocessor step)

        if max_blocks is None:
            from rx200_learn.envs.rx200_env import MAX_BLOCKS as max_blocks
        self.path, self.device, self.task, self.max_blocks = path, device, task, int(max_blocks)
        self.env_state = env_state  # the env's kind of environment_state (for the error message), None: unknown
        self.goal_size = None if goal_size is None else int(goal_size)  # the task's goal vector (grasp features)
        cfg = PreTrainedConfig.from_pretrained(str(path))
        cfg.device = device
        if n_action_steps is not None:
            if not hasattr(cfg, "n_action_steps"):
                raise ConfigError(f"{path}: a {cfg.type} policy has no n_action_steps to override")
            cfg.n_action_steps = int(n_action_steps)
            if cfg.n_action_steps > 1 and getattr(cfg, "temporal_ensemble_coeff", None) is not None:
                cfg.temporal_ensemble_coeff = None  # executing chunks was asked for: no ensembling of its config
        if temporal_ensemble_coeff is not None:
            if not hasattr(cfg, "temporal_ensemble_coeff"):
                raise ConfigError(f"{path}: a {cfg.type} policy has no temporal ensembling (ACT has)")
            cfg.temporal_ensemble_coeff, cfg.n_action_steps = float(temporal_ensemble_coeff), 1
        self.policy = get_policy_class(cfg.type).from_pretrained(str(path), config=cfg).eval()
        self.policy.to(device)
        overrides = {"device_processor": {"device": device}}
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(path),
                                                       preprocessor_overrides=overrides)
        self.input_keys = set(self.policy.config.input_features)
        env_feature = self.policy.config.input_features.get("observation.environment_state")
        self.env_state_size = int(env_feature.shape[0]) if env_feature is not None else None
        self._checked_size: int | None = None  # an env-state length the feature layout was checked for
        self._layout_found = (False, False, False)  # the groups appended to it: tool, near field, grasp poses
        self._torch = torch
        self.done = False

    def reset(self, seed: int | None = None) -> None:
        """Clear the policy's action queue; seed torch's RNG (diffusion sampling) for repeatable episodes."""
        if seed is not None:
            self._torch.manual_seed(int(seed))
        self.policy.reset()
        self.pre.reset()
        self.post.reset()

    def _layout(self, n: int) -> tuple[bool, bool, bool]:
        """(tool, near, grasp): which feature groups to append to an env's environment_state of ``n`` values so
        that it is as long as the checkpoint's; ConfigError when no combination fits."""
        from rx200_learn.envs.grasp_state import grasp_state_size
        from rx200_learn.envs.tool_state import BLOCK_STRIDE, tool_state_size

        goal = n - BLOCK_STRIDE * self.max_blocks  # the env gives the block slots and the goal (no tool features)
        grasp = None if self.goal_size is None else grasp_state_size(self.max_blocks, self.goal_size)
        layouts = {}
        if grasp is not None:
            layouts[n + grasp] = (False, False, True)
        if goal >= 0 and goal % 2 == 0:
            for near in (False, True):
                tool = n + tool_state_size(self.max_blocks, goal, near)
                layouts.setdefault(tool, (True, near, False))
                if grasp is not None and self.goal_size == goal:
                    layouts.setdefault(tool + grasp, (True, near, True))
        if self.env_state_size not in layouts:
            raise ConfigError(f"{self.path}: the policy expects environment_state of {self.env_state_size} "
                              f"values; the env gives {n}, and with the tool features (max_blocks="
                              f"{self.max_blocks}; with or without their near-field group) or the grasp-pose "
                              f"features that is not {self.env_state_size} either: trained on a different task or "
                              f"max_blocks?")
        return layouts[self.env_state_size]

    def _perceived_near_layout(self, n: int) -> tuple | None:
        """(tool, near, grasp) = (False, True, False), only the near-field group to append, when ``n`` is the
        perceived layout's length (block slots, goal, status flags, tool features) and the checkpoint expects that
        group after it (``rx200-train --inputs=state,environment_state,tool,near`` on a perceived recording); else
        None."""
        from rx200_learn.envs.state_layout import environment_state_size
        from rx200_learn.envs.tool_state import tool_state_size

        if self.goal_size is None or self.env_state_size is None:
            return None
        perceived = environment_state_size(self.max_blocks, self.goal_size, "perceived", True)
        near = tool_state_size(self.max_blocks, self.goal_size, True) - tool_state_size(self.max_blocks,
                                                                                         self.goal_size)
        return (False, True, False) if n == perceived and self.env_state_size == n + near else None

    def with_appended_features(self, obs: dict[str, Any]) -> dict[str, Any]:
        """``obs`` with the tool features and / or the grasp-pose features appended to environment_state when the
        checkpoint expects them there."""
        from rx200_learn.envs.grasp_state import grasp_state
        from rx200_learn.envs.tool_state import BLOCK_STRIDE, tool_state, tool_state_size

        state = obs.get("environment_state")
        if self.env_state_size is None or state is None or np.shape(state)[-1] == self.env_state_size:
            return obs
        n = np.shape(state)[-1]
        if n != self._checked_size:  # the layout check once per env-state length, not every step
            try:
                layout = self._perceived_near_layout(n) or self._layout(n)
            except ConfigError:
                if self.env_state != "perceived":
                    raise
                layout = None
            if layout is None or (self.env_state == "perceived" and layout[0]):
                raise ConfigError(f"{self.path}: the policy expects environment_state of {self.env_state_size} "
                                  f"values; the env gives the perceived object state of {n}. The checkpoint was "
                                  f"trained on another layout: on the simulator's truth (evaluate it as that "
                                  f"ablation with --env_state=truth; lerobot-eval: --env.env_state=truth), or on "
                                  f"another task or max_blocks")
            self._checked_size, self._layout_found = n, layout
        tool, near, grasp = self._layout_found
        parts = [state]
        if tool:
            parts.append(tool_state(obs["agent_pos"], state, self.max_blocks, near))
        elif near:  # the perceived layout ends with the tool features: their near-field group after them
            plain = BLOCK_STRIDE * self.max_blocks + self.goal_size
            wide = tool_state(obs["agent_pos"], np.asarray(state)[..., :plain], self.max_blocks, True)
            parts.append(wide[..., tool_state_size(self.max_blocks, self.goal_size):])
        if grasp:
            plain = BLOCK_STRIDE * self.max_blocks + self.goal_size
            parts.append(grasp_state(np.asarray(state)[..., :plain], self.max_blocks))
        return {**obs, "environment_state": np.concatenate(parts, axis=-1).astype(np.float32)}

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        from lerobot.envs.utils import preprocess_observation

        obs = self.with_appended_features(obs)
        converted = preprocess_observation(obs)
        batch = {k: v for k, v in converted.items() if k in self.input_keys}
        if "observation.state" in converted and "observation.state" not in batch:
            # LeRobot 0.7.1's ACT without its VAE reads the joint state's device even when it is not an input
            # (modeling_act.py, the latent): pass it along, unread otherwise (trained with --inputs=environment_state)
            batch["observation.state"] = converted["observation.state"]
        missing = self.input_keys - set(batch)
        if missing:
            raise ConfigError(f"{self.path}: the policy expects {sorted(missing)}, which the observation lacks "
                              f"(record with include_depth / the same camera names as its training data)")
        batch["task"] = [obs.get("task", self.task) or self.task]
        with self._torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return np.asarray(action.detach().cpu().numpy(), np.float32).reshape(-1)[:6]

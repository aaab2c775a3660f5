"""A LeRobot checkpoint (e.g. ``lerobot-train`` output ``.../checkpoints/last/pretrained_model``) as a Policy.

Loaded offline with LeRobot 0.6.1's inference recipe: config + policy class + the saved pre/post-processors.
Observations are the env's (``pixels/overhead`` HWC uint8, ``agent_pos``, optional ``environment_state``),
converted with ``lerobot.envs.utils.preprocess_observation``; only the features the checkpoint was trained on
are passed. Actions come back as (6,) float32 in the env's units (rad, gripper 0..1).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rx200_learn.errors import ConfigError


class LeRobotPolicy:
    """Policy protocol over a pretrained LeRobot policy directory (config.json + model.safetensors +
    processor files). ``device`` as torch names it ("cpu", "cuda"). ``task`` is the language instruction given
    to language-conditioned policies when the observation carries none. ``n_action_steps`` overrides how many
    actions of each predicted chunk are executed before the next prediction (ACT, Diffusion; None: as trained)."""

    def __init__(self, path: str | Path, device: str = "cpu", task: str = "", n_action_steps: int | None = None):
        path = Path(path)
        if not (path / "config.json").is_file():
            raise ConfigError(f"{path}: not a LeRobot pretrained policy directory (no config.json); pass e.g. "
                              f"OUT/checkpoints/last/pretrained_model from lerobot-train")
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import get_policy_class, make_pre_post_processors

        self.path, self.device, self.task = path, device, task
        cfg = PreTrainedConfig.from_pretrained(str(path))
        cfg.device = device
        if n_action_steps is not None:
            if not hasattr(cfg, "n_action_steps"):
                raise ConfigError(f"{path}: a {cfg.type} policy has no n_action_steps to override")
            cfg.n_action_steps = int(n_action_steps)
        self.policy = get_policy_class(cfg.type).from_pretrained(str(path), config=cfg).eval()
        self.policy.to(device)
        overrides = {"device_processor": {"device": device}}
        self.pre, self.post = make_pre_post_processors(self.policy.config, pretrained_path=str(path),
                                                       preprocessor_overrides=overrides)
        self.input_keys = set(self.policy.config.input_features)
        self._torch = torch
        self.done = False

    def reset(self, seed: int | None = None) -> None:
        """Clear the policy's action queue; seed torch's RNG (diffusion sampling) for repeatable episodes."""
        if seed is not None:
            self._torch.manual_seed(int(seed))
        self.policy.reset()
        self.pre.reset()
        self.post.reset()

    def select_action(self, obs: dict[str, Any]) -> np.ndarray:
        from lerobot.envs.utils import preprocess_observation

        batch = {k: v for k, v in preprocess_observation(obs).items() if k in self.input_keys}
        missing = self.input_keys - set(batch)
        if missing:
            raise ConfigError(f"{self.path}: the policy expects {sorted(missing)}, which the observation lacks "
                              f"(record with include_depth / the same camera names as its training data)")
        batch["task"] = [obs.get("task", self.task) or self.task]
        with self._torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        return np.asarray(action.detach().cpu().numpy(), np.float32).reshape(-1)[:6]

"""What every recording source builds on: ``SourceConfig`` (the ``--source.type`` choice registry, as LeRobot's
configs), ``Source`` (the object a config builds, which the recorder drives) and ``require_sim``."""

from __future__ import annotations

from dataclasses import dataclass

import draccus

from rx200_learn.envs.backend import is_sim
from rx200_learn.envs.rollout import SETTLE_STEPS
from rx200_learn.errors import ConfigError


@dataclass
class SourceConfig(draccus.ChoiceRegistry):
    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)

    def build(self):
        raise NotImplementedError

    def check(self, backend_type: str) -> None:
        """Raise ConfigError for a source that cannot drive this backend (before any work)."""

    def check_env_state(self, env_state: str) -> None:
        """Raise ConfigError for a source that cannot act on this kind of environment_state (before any work)."""


class Source:
    """Base: one policy per episode, seeds as given. ``task`` / ``level`` are set by the recorder."""

    name = "source"
    task, level = "", 1
    settle_steps = SETTLE_STEPS  # steps after the policy is done, for the blocks to come to rest

    def seed_for(self, index: int, seed: int) -> int:
        return seed

    def policy(self, backend, seed: int, index: int):
        """The Policy for recording episode ``index`` (seeded ``seed``), called after ``backend.reset``."""
        raise NotImplementedError

    def wrap(self, backend):
        """The backend the recorder drives (this one unchanged)."""
        return backend

    def episode_info(self) -> dict:
        """Fields added to the record of the episode just recorded."""
        return {}

    def close(self) -> None:
        pass


def require_sim(name: str, backend) -> None:
    if not is_sim(backend):
        raise ConfigError(f"--source.type={name} drives the simulated arm only (use --backend=sim)")

"""The base class of every recording source (``rx200_learn.data.sources`` builds them from ``--source.type``;
the keyboard and click sources live in their own modules and build on this one)."""

from __future__ import annotations

from rx200_learn.data.backend import is_sim
from rx200_learn.envs.rollout import SETTLE_STEPS
from rx200_learn.errors import ConfigError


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

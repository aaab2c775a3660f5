"""BlockTask: the Task base of the course tasks (level rules, resampling until not solved at the start, an
empty goal vector by default)."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from rx200_learn.tasks.base import Episode, Task, TaskError
from rx200_learn.tasks.judging import layout_state
from rx200_learn.tasks.sampling import LevelRules, level_rules

_DRAWS = 50  # episodes drawn before giving up on one that is not solved at the start


class BlockTask(Task):
    """A course task: subclasses implement ``draw`` (one candidate episode from the rng), ``instruction`` and
    ``judge``; ``sample_episode`` redraws (from the same rng) while the start already meets the goal."""

    @property
    def rules(self) -> LevelRules:
        return level_rules(self.level)

    @abstractmethod
    def draw(self, rng: np.random.Generator) -> Episode:
        """One candidate episode (validated layout, goal) for this level."""

    def sample_episode(self, rng: np.random.Generator) -> Episode:
        for _ in range(_DRAWS):
            ep = self.draw(rng)
            if not self.judge(ep, layout_state(ep.layout, self.catalog)).success:
                return ep
        raise TaskError(f"{self.name} level {self.level}: every sampled episode was solved at the start")

    def goal_vector(self, episode: Episode) -> np.ndarray:
        """The goal as a fixed-length float32 vector of xy points (mm: x0, y0, x1, y1, ...) for the observation; empty
        unless a task has one. The tool features (rx200_learn.envs.tool_state) read it as points."""
        return np.zeros(0, np.float32)

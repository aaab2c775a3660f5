"""Test-only tasks for the env tests (the real tasks live in rx200_learn.tasks). Importable as
``rx200_testtasks:ReachTask`` with tests/envs on sys.path (pytest puts it there)."""

from __future__ import annotations

import math

import numpy as np

from rx200_learn.sim.layout import BlockSpec, Layout, PlacedBlock
from rx200_learn.sim.params import COLOURS
from rx200_learn.tasks.base import Episode, Task, TaskResult, WorldState

LIFT_MM = 50.0


class ReachTask(Task):
    """One large cube at a random pose; success when its bottom is LIFT_MM above the board (score: height)."""

    name = "test_reach"
    env_name = "TestReach"
    max_episode_seconds = 1.0

    def sample_episode(self, rng: np.random.Generator) -> Episode:
        colour = str(rng.choice(COLOURS))
        block = PlacedBlock(BlockSpec("cube", "large", colour), float(rng.uniform(-150, 150)),
                            float(rng.uniform(150, 300)), 0.0, float(rng.uniform(-math.pi / 4, math.pi / 4)))
        return Episode(Layout.of([block]).validate(self.board, self.catalog), {"colour": colour, "lift_mm": LIFT_MM})

    def instruction(self, episode: Episode) -> str:
        return f"lift the {episode.goal['colour']} block"

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        h = state.blocks[0].bottom(self.catalog)
        lift = episode.goal["lift_mm"]
        ok = h >= lift
        return TaskResult(ok, float(np.clip(h / lift, 0.0, 1.0)), "" if ok else "block not lifted")

    def goal_vector(self, episode: Episode) -> np.ndarray:
        return np.array([episode.goal["lift_mm"]], np.float32)


class InstantTask(ReachTask):
    """Succeeds as soon as the common rules hold (blocks at rest, gripper open); no goal vector."""

    name = "test_instant"
    env_name = "TestInstant"
    goal_vector = None

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        return TaskResult(True, 1.0)

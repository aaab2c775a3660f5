"""Task specs: a seeded episode sampler (layout + goal), levels, and success / score computed from the world
state. Tasks read ground truth (block poses) to judge an episode, never to act: experts and policies only see
camera frames and joint state.

Units: mm and rad. Levels, as the course escalates: 1 = large blocks only, upright, apart; 2 = mixed sizes;
3 = random yaw and initial stacks two high; 4 = distractor shapes, stacks three high, colours repeated.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from rx200_learn.errors import RX200Error
from rx200_learn.sim.layout import Layout
from rx200_learn.sim.params import BlockCatalog, default_block_catalog
from rx200_learn.vision.board import BoardSpec, load_board

LEVELS = (1, 2, 3, 4)
AT_REST_MM_S = 5.0  # mm/s: a block slower than this is at rest
RELEASED_GAP_MM = 45.0  # success needs the jaws open wider than this (mm): the gripper let go of everything


class TaskError(RX200Error, ValueError):
    """Unknown task or level, or a task that cannot be sampled."""


@dataclass(frozen=True)
class BlockObservation:
    """Ground truth of one block for judging: the layout index, kind / size / colour, centre (mm), yaw (rad),
    tilt from upright (rad), speed (mm/s), and whether it is still on the board."""

    index: int
    kind: str
    size: str
    colour: str
    position: np.ndarray
    yaw: float
    tilt: float
    speed: float
    on_board: bool

    @property
    def is_cube(self) -> bool:
        return self.kind == "cube"

    def bottom(self, catalog: BlockCatalog | None = None) -> float:
        """Height (mm) of the block's bottom face (its centre minus half its height)."""
        from rx200_learn.sim.layout import BlockSpec

        cat = catalog or default_block_catalog()
        spec = BlockSpec(self.kind, self.size or "large", self.colour)
        return float(self.position[2] - spec.dimensions(cat)[2] / 2)


@dataclass(frozen=True)
class WorldState:
    """What a task needs to judge an episode: block ground truth, the jaw gap (mm) and the tool point (mm)."""

    blocks: tuple[BlockObservation, ...]
    gripper_gap: float
    tool_position: np.ndarray


@dataclass(frozen=True)
class Episode:
    """One sampled episode: the initial layout and the task's goal (task-specific, JSON-serialisable values)."""

    layout: Layout
    goal: dict = field(default_factory=dict)
    seed: int | None = None


@dataclass(frozen=True)
class TaskResult:
    """success: the task's rule is met (and the common rules: blocks at rest, gripper released, nothing off the
    board); score in [0, 1]: partial credit; reason: why it failed, '' on success."""

    success: bool
    score: float
    reason: str = ""
    details: dict = field(default_factory=dict)


class Task(ABC):
    """A task at one level. Subclasses set ``name`` (snake_case, e.g. "pick_and_sort"), ``env_name``
    (CamelCase, e.g. "PickAndSort"), ``max_episode_seconds`` and implement the three methods."""

    name: ClassVar[str]
    env_name: ClassVar[str]
    max_episode_seconds: ClassVar[float] = 180.0

    def __init__(self, level: int = 1, board: BoardSpec | None = None, catalog: BlockCatalog | None = None):
        if isinstance(level, bool) or not isinstance(level, int | np.integer) or level not in LEVELS:
            raise TaskError(f"{self.name}: level must be one of {list(LEVELS)}, got {level!r}")
        self.level = level
        self.board = board or load_board()
        self.catalog = catalog or default_block_catalog()

    @abstractmethod
    def sample_episode(self, rng: np.random.Generator) -> Episode:
        """A valid (``Layout.validate``-d) initial layout and goal for this level, from ``rng`` only."""

    @abstractmethod
    def instruction(self, episode: Episode) -> str:
        """One-line language instruction for the episode (the LeRobot frame task)."""

    @abstractmethod
    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        """Task-specific success and score; ``evaluate`` adds the common rules."""

    def evaluate(self, episode: Episode, state: WorldState) -> TaskResult:
        """Success and score of the episode in this world state (common rules first)."""
        r = self.judge(episode, state)
        off = [b.index for b in state.blocks if not b.on_board]
        moving = [b.index for b in state.blocks if b.speed > AT_REST_MM_S]
        if off:
            return TaskResult(False, r.score, f"blocks {off} knocked off the board", r.details)
        if moving:
            return TaskResult(False, r.score, f"blocks {moving} not at rest", r.details)
        if state.gripper_gap < RELEASED_GAP_MM and r.success:
            return TaskResult(False, r.score, "gripper not released", r.details)
        return r


def yaw_mod_90(a: float) -> float:
    """Angle folded into [-pi/4, pi/4) (a cube's 90-degree symmetry)."""
    return (a + math.pi / 4) % (math.pi / 2) - math.pi / 4


def observe_world(world) -> WorldState:
    """The ground-truth WorldState of a SimWorld (for judging only)."""
    board = world.board
    blocks = []
    for s in world.block_states():
        spec = s.block.spec
        on = bool(board.contains(np.array(s.position[0]), np.array(s.position[1])) and s.position[2] > -5.0)
        blocks.append(BlockObservation(s.index, spec.kind, spec.size if spec.is_cube else "", spec.colour,
                                       s.position, s.yaw, s.tilt, float(np.linalg.norm(s.velocity)), on))
    return WorldState(tuple(blocks), world.gripper_gap(), world.tool_pose()[:3, 3])

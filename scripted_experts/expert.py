"""The scripted expert: perception -> planning -> sequencing, as a Policy (``reset``, ``select_action``).

The paper's pipeline, end to end on the camera: calibrate -> detect -> plan waypoints (above, descend, grasp,
lift; place likewise) -> analytic IK -> motion profile -> gripper, written as one generator that yields an action
per control step. Beyond the paper: grasp verification from the measured finger opening, a fresh look at the
board after every place, retries of misses, placement heights measured from depth (so a missed block never breaks
a stack), carries above the tallest stack on the board, vertical approaches and retreats.

A task strategy decides what to move where (``Strategy.next_move``); the expert does the rest. Because it
re-perceives before every move it can take over from any state.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from rx200_learn.errors import UnreachableError
from rx200_learn.robot import default_model, inverse, plan_fast, top_down_roll
from rx200_learn.vision.detection import Block

GRASP_FRACTION = 0.3  # fingertips this fraction of the cube's height above its bottom when grasping


@dataclass(frozen=True)
class ExpertConfig:
    control_hz: float = 30.0
    hover_mm: float = 60.0  # above a grasp or place point before the vertical approach
    clearance_mm: float = 70.0  # carries pass this far above the tallest thing on the board
    approach_scale: float = 0.3  # velocity / acceleration scale of the last approach and the lift
    grip_seconds: float = 0.5
    release_seconds: float = 0.4
    max_failures: int = 4  # failed grasps before the expert gives up


class PickPlace(NamedTuple):
    """Move ``block`` to (x, y) mm; ``yaw`` (rad) of the placed block, None to keep it."""

    block: Block
    place_xy: tuple[float, float]
    yaw: float | None = None


class Strategy(Protocol):
    """A task's plan: the next move given what the camera sees now, or None when the task is done."""

    def next_move(self, blocks: list[Block], expert: ScriptedExpert) -> PickPlace | None: ...


class ScriptedExpert:
    """Policy: ``reset(seed)`` then ``select_action(obs)`` with obs["agent_pos"] = 5 joints (rad) + the measured
    normalised gripper opening; returns the env action (6,) float32: 5 joint targets + the gripper command."""

    def __init__(self, strategy: Strategy, perception, config: ExpertConfig | None = None, robot=None):
        self.strategy, self.perception = strategy, perception
        self.config = config or ExpertConfig()
        self.robot = robot or default_model()
        self.edges = {"large": 38.0, "small": 25.0}
        self.done = False
        self.failures = 0
        self.moves = 0
        self.log: list[str] = []
        self._gen: Iterator[np.ndarray] | None = None
        self._obs = None
        self._cmd = None
        self._grip = 1.0
        self.last_depth = None
        self.last_blocks: list[Block] = []

    # ---------------------------------------------------------------------------------------------- policy
    def reset(self, seed: int | None = None) -> None:
        del seed  # deterministic: every choice comes from what it sees
        self.done, self.failures, self.moves, self.log = False, 0, 0, []
        self._gen, self._obs, self._cmd, self._grip = None, None, None, 1.0

    def select_action(self, obs) -> np.ndarray:
        self._obs = obs
        if self._cmd is None:
            self._cmd = np.asarray(obs["agent_pos"], float)[:5].copy()
            self._gen = self._program()
        return next(self._gen)

    # ------------------------------------------------------------------------------------------- helpers
    def _action(self) -> np.ndarray:
        return np.concatenate([self._cmd, [self._grip]]).astype(np.float32)

    def _measured_gap(self) -> float:
        g = self.robot.gripper
        return float(g.gap_from_command(float(np.asarray(self._obs["agent_pos"])[5])))

    def _move(self, q_goal, scale: float = 1.0) -> Iterator[np.ndarray]:
        traj = plan_fast([self._cmd, np.asarray(q_goal, float)], self.robot, velocity_scale=scale,
                         acceleration_scale=scale)
        _, qs = traj.sample(self.config.control_hz)
        for q in qs[1:]:
            self._cmd = q
            yield self._action()

    def _wait(self, seconds: float) -> Iterator[np.ndarray]:
        for _ in range(max(1, int(round(seconds * self.config.control_hz)))):
            yield self._action()

    def _ik(self, x, y, z, roll) -> np.ndarray:
        """Straight down if it reaches, else the steepest tilt that does (high stacks far from the base)."""
        try:
            return inverse([x, y, z], -math.pi / 2, roll, q_ref=self._cmd, model=self.robot)[0]
        except UnreachableError:
            return inverse([x, y, z], None, roll, q_ref=self._cmd, model=self.robot)[0]

    def _ik_high(self, x, y, z_want, z_min, roll) -> np.ndarray:
        """A waypoint above (x, y) as high as possible in [z_min, z_want] mm: straight down if it reaches, else
        tilted (the wrist pitch searched toward horizontal)."""
        z = z_want
        while True:
            for pitch in (-math.pi / 2, None):
                try:
                    return inverse([x, y, z], pitch, roll, q_ref=self._cmd, model=self.robot)[0]
                except UnreachableError:
                    pass
            if z <= z_min:
                raise UnreachableError(f"no carry waypoint above ({x:.0f}, {y:.0f}) between {z_min:.0f} and "
                                       f"{z_want:.0f} mm")
            z = max(z_min, z - 10.0)

    def tallest(self) -> float:
        return max([0.0] + [b.height for b in self.last_blocks])

    def reachable(self, x: float, y: float, z: float) -> bool:
        """True if a straight-down grasp reaches (x, y) with the hover above z (mm)."""
        try:
            inverse([x, y, z + self.config.hover_mm], -math.pi / 2, 0.0, model=self.robot)
            inverse([x, y, max(z - 10.0, 3.0)], -math.pi / 2, 0.0, model=self.robot)
            return True
        except UnreachableError:
            return False

    # ------------------------------------------------------------------------------------------- program
    def _program(self) -> Iterator[np.ndarray]:
        survey = self.robot.sleep_pose
        yield from self._move(survey)
        while True:
            blocks, depth = self.perception.look()
            self.last_blocks, self.last_depth = blocks, depth
            move = None if self.failures >= self.config.max_failures else self.strategy.next_move(blocks, self)
            if move is None:
                self.done = True
                while True:
                    yield self._action()
            try:
                held = yield from self._pick(move.block)
                if held:
                    yield from self._place(move)
                    self.moves += 1
                else:
                    self.failures += 1
                    self.log.append(f"missed {move.block.colour} {move.block.size} at "
                                    f"({move.block.position[0]:.0f}, {move.block.position[1]:.0f})")
            except UnreachableError as exc:
                self.failures += 1
                self.log.append(f"unreachable: {exc}")
                self._grip = 1.0
            yield from self._move(survey)

    def _carry_z(self, extra: float) -> float:
        return self.tallest() + self.config.clearance_mm + extra

    def _pick(self, b: Block) -> Iterator[np.ndarray]:
        c = self.config
        edge = self.edges[b.size]
        x, y, top = b.position
        z_grip = top - edge + GRASP_FRACTION * edge
        roll = top_down_roll((x, y), b.yaw)
        q_carry = self._ik_high(x, y, max(self._carry_z(0.0), top + c.hover_mm), top + c.hover_mm, roll)
        q_above = self._ik(x, y, top + c.hover_mm * 0.5, roll)
        q_grip = self._ik(x, y, z_grip, roll)
        self._grip = 1.0
        yield from self._move(q_carry)
        yield from self._move(q_above)
        yield from self._move(q_grip, c.approach_scale)
        self._grip = 0.0
        yield from self._wait(c.grip_seconds)
        held = self._measured_gap() > edge - 6.0
        if not held:
            self._grip = 1.0
            yield from self._wait(c.release_seconds)
        yield from self._move(q_above, c.approach_scale * 1.5)
        if held:
            held = self._measured_gap() > edge - 6.0  # still there after the lift
        yield from self._move(self._ik_high(x, y, max(self._carry_z(edge), top + c.hover_mm), top + c.hover_mm, roll))
        return held

    def _place(self, m: PickPlace) -> Iterator[np.ndarray]:
        c = self.config
        b = m.block
        edge = self.edges[b.size]
        px, py = m.place_xy
        yaw = b.yaw if m.yaw is None else m.yaw
        surface = self.perception.surface_height(self.last_depth, px, py)
        z_tip = surface + GRASP_FRACTION * edge + 1.5
        roll = top_down_roll((px, py), yaw)
        q_carry = self._ik_high(px, py, max(self._carry_z(edge), surface + edge + c.hover_mm),
                                surface + edge + c.hover_mm, roll)
        q_above = self._ik(px, py, surface + edge + c.hover_mm * 0.5, roll)
        q_place = self._ik(px, py, z_tip, roll)
        yield from self._move(q_carry)
        yield from self._move(q_above)
        yield from self._move(q_place, c.approach_scale)
        self._grip = 1.0
        yield from self._wait(c.release_seconds)
        yield from self._move(q_above, c.approach_scale * 1.5)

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
from rx200_learn.kinematics import default_model, forward_batch, inverse, plan_fast, top_down_roll
from rx200_learn.kinematics.fk import tool_roll
from rx200_learn.kinematics.pick_place import (
    GRASP_FRACTION,
    grasp_height,
    release_height,
    solve_high,
    vertical_approach,
)
from rx200_learn.vision.detection import Block
from rx200_learn.vision.reconstruction import HeightMap

ARM_AT_SURVEY = ((-55.0, 55.0), (-105.0, 148.0))  # x, y box (mm) the arm itself fills in the frame at the survey pose
PLACE_DROP_MM = 4.0  # release this far above the measured surface: never press a stack down (depth noise ~2 mm)
OCCUPIED_MM = 8.0  # a height-map cell this high holds something (depth noise stays below)


@dataclass(frozen=True)
class ExpertConfig:
    control_hz: float = 30.0
    hover_mm: float = 60.0  # above a grasp or place point before the vertical approach
    approach_scale: float = 0.3  # velocity / acceleration scale of the last approach and the lift
    grip_seconds: float = 0.5
    release_seconds: float = 0.4
    max_failures: int = 4  # failed grasps before the expert gives up
    pregrasp_mm: float = 14.0  # jaw gap this much wider than the cube when approaching and releasing
    sweep_margin_mm: float = 25.0  # transits keep the fingers (and a held cube) this far above anything seen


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
        self._placed: list[tuple[float, float, float, float]] = []  # (x, y, top z, edge) mm placed since the look
        self.heightmap: HeightMap | None = None  # what stands where at the last look (distractors included)
        self._dilated: dict[float, HeightMap] = {}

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

    def _ik_high(self, x, y, z_want, z_min, roll) -> np.ndarray:
        """A waypoint above (x, y) as high as reaches in [z_min, z_want] mm (the planner's solve_high from the
        current command)."""
        return solve_high(x, y, z_want, z_min, roll, self._cmd, self.robot)

    def _obstacles(self) -> np.ndarray:
        """(K, 4) columns to keep clear of: x, y, top z, footprint radius (mm), from the last look + places."""
        cols = [(b.position[0], b.position[1], b.height, self.edges[b.size] * 0.75) for b in self.last_blocks]
        cols += [(x, y, z, e * 0.75) for x, y, z, e in self._placed]
        return np.array(cols, float).reshape(-1, 4)

    def _sweep_points(self, qs: np.ndarray, held_edge: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Points (N, P, 3) mm of the gripper along a joint path (N, 5) and their radii (P,) mm: both fingertips,
        the gripper body and, holding a cube of ``held_edge`` mm, the cube's bottom (a ball of its half diagonal)."""
        T = forward_batch(qs, self.robot)
        tip, jaw, approach = T[:, :3, 3], T[:, :3, 0], T[:, :3, 1]
        half = self.robot.gripper.jaw_gap[1] / 2 + 8.0 if held_edge is None else held_edge / 2 + 8.0
        pts = [tip + half * jaw, tip - half * jaw, tip - 45.0 * approach]
        radii = [10.0, 10.0, 30.0]
        if held_edge is not None:
            pts.append(tip + GRASP_FRACTION * held_edge * approach)
            radii.append(held_edge * 0.71)
        return np.stack(pts, 1), np.array(radii)

    def path_clearance(self, q0, q1, held_edge: float | None = None) -> float:
        """Smallest height (mm) of the gripper (and a held cube) above whatever it passes over along the joint
        path q0 -> q1 (the fast profile moves along the straight joint line): the board, everything in the last
        look's height map (each point as a ball of its radius) and the cubes placed since."""
        s = np.linspace(0.0, 1.0, 25)[:, None]
        qs = (1 - s) * np.asarray(q0, float) + s * np.asarray(q1, float)
        pts, radii = self._sweep_points(qs, held_edge)
        gap = pts[:, :, 2].copy()  # above the board
        if self.heightmap is not None:
            for k, r in enumerate(radii):
                hm = self._dilated.get(float(r))
                if hm is None:
                    hm = self._dilated[float(r)] = self.heightmap.dilated(r)
                gap[:, k] -= hm.at(pts[:, k, :2])
        cols = np.array([(x, y, z, e * 0.75) for x, y, z, e in self._placed], float).reshape(-1, 4)
        if len(cols):
            d = np.hypot(pts[:, :, None, 0] - cols[None, None, :, 0], pts[:, :, None, 1] - cols[None, None, :, 1])
            over = d < cols[None, None, :, 3] + radii[None, :, None]
            above = pts[:, :, None, 2] - cols[None, None, :, 2]
            gap = np.minimum(gap, np.min(np.where(over, above, np.inf), axis=2))
        return float(gap.min())

    def _open_for(self, edge: float) -> float:
        """Gripper command for a jaw gap ``pregrasp_mm`` wider than a cube of ``edge`` mm (fingers stay clear of
        its neighbours)."""
        return float(self.robot.gripper.command_from_gap(edge + self.config.pregrasp_mm))

    def free_radius(self, x: float, y: float, radius: float, exclude=None) -> float:
        """Distance (mm, at most ``radius``) from (x, y) to the nearest thing standing on the board in the
        last look's height map; ``exclude`` = (x, y, r) ignores the cube being handled."""
        if self.heightmap is None:
            return radius
        return self.heightmap.nearest(x, y, radius, OCCUPIED_MM, exclude)

    def _jaw_roll(self, x: float, y: float, yaw: float, edge: float) -> float:
        """Wrist roll (rad) for a straight-down grasp or place of a cube (``yaw`` rad, ``edge`` mm) at (x, y):
        of the two jaw directions that fit the cube's faces, the one whose open fingers are farther from
        whatever else stands on the board (the one with less wrist rotation unless the other is clearly freer)."""
        base = top_down_roll((x, y), yaw)
        cols = self._obstacles()
        cols = cols[np.hypot(cols[:, 0] - x, cols[:, 1] - y) > 15.0]
        waist = math.atan2(-x, y)
        half = (edge + self.config.pregrasp_mm) / 2 + 10.0
        best, best_gap = base, -math.inf
        for r in (base, base - math.copysign(math.pi / 2, base or 1.0)):
            phi = waist - r
            fingers = np.array([[x + k * half * math.cos(phi), y + k * half * math.sin(phi)] for k in (-1, 1)])
            gap = min(self.free_radius(fx, fy, 40.0, (x, y, 0.72 * edge + 3.0)) - 8.0 for fx, fy in fingers)
            if len(cols):
                d = np.hypot(fingers[:, None, 0] - cols[None, :, 0], fingers[:, None, 1] - cols[None, :, 1])
                gap = min(gap, float(np.min(d - cols[None, :, 3] - 5.0)))
            if gap > best_gap + (10.0 if best_gap > 0 else 0.0):
                best, best_gap = r, gap
        return best

    def _transit(self, q_goal, held_edge: float | None = None) -> Iterator[np.ndarray]:
        """A carry move that never sweeps through a stack: straight if the path clears the height map and the
        cubes placed since by sweep_margin_mm, else up over everything, across, and down."""
        q_goal = np.asarray(q_goal, float)
        m = self.config.sweep_margin_mm
        if self.path_clearance(self._cmd, q_goal, held_edge) >= m:
            yield from self._move(q_goal)
            return
        z_safe = self.tallest() + m + 45.0 + (held_edge or 0.0)
        vias = []
        for q in (self._cmd, q_goal):
            T = forward_batch(q[None], self.robot)[0]
            x, y, z = T[:3, 3]
            try:
                vias.append(self._ik_high(x, y, max(z, z_safe), z, float(tool_roll(T))))
            except UnreachableError:
                pass
        for q in (*vias, q_goal):
            yield from self._move(q)

    def tallest(self) -> float:
        return max([0.0] + [b.height for b in self.last_blocks] + [z for _, _, z, _ in self._placed])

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
            self.last_blocks, self.last_depth, self._placed = blocks, depth, []
            board = self.perception.board
            self.heightmap = HeightMap.from_depth(depth, self.perception.camera, board.x_range,
                                                  board.y_range).cleared(*ARM_AT_SURVEY)
            self._dilated = {}
            move = None if self.failures >= self.config.max_failures else self.strategy.next_move(blocks, self)
            if move is None:
                self.done, self._grip = True, 1.0
                while True:
                    yield self._action()
            try:
                if (yield from self._carry_out(move)):
                    self.moves += 1
                else:
                    self.failures += 1
                    self.log.append(f"missed {move.block.colour} {move.block.size} at "
                                    f"({move.block.position[0]:.0f}, {move.block.position[1]:.0f})")
            except UnreachableError as exc:
                self.failures += 1
                self.log.append(f"unreachable: {exc}")
                self._grip = 1.0
            yield from self._transit(survey)

    def _carry_out(self, move: PickPlace) -> Iterator[np.ndarray]:
        """Pick ``move``'s cube and place it; returns True once it was carried, False after a missed grasp."""
        held = yield from self._pick(move.block)
        if held:
            yield from self._place(move)
        return held

    def _pick(self, b: Block) -> Iterator[np.ndarray]:
        c = self.config
        edge = self.edges[b.size]
        x, y, top = b.position
        roll = self._jaw_roll(x, y, b.yaw, edge)
        q_carry, q_above, q_grip = vertical_approach(x, y, grasp_height(top, edge), top + c.hover_mm * 0.5, roll,
                                                     self._cmd, self.robot, z_over=top + c.hover_mm)
        self._grip = self._open_for(edge)
        yield from self._transit(q_carry)
        yield from self._move(q_above)
        yield from self._move(q_grip, c.approach_scale)
        self._grip = 0.0
        yield from self._wait(c.grip_seconds)
        held = self._measured_gap() > edge - 6.0
        if not held:
            self._grip = self._open_for(edge)
            yield from self._wait(c.release_seconds)
        yield from self._move(q_above, c.approach_scale * 1.5)
        if held:
            held = self._measured_gap() > edge - 6.0  # still there after the lift
        yield from self._move(self._ik_high(x, y, top + edge + c.hover_mm, top + c.hover_mm * 0.5, roll))
        return held

    def _place(self, m: PickPlace) -> Iterator[np.ndarray]:
        c = self.config
        b = m.block
        edge = self.edges[b.size]
        px, py = m.place_xy
        yaw = b.yaw if m.yaw is None else m.yaw
        below = [b.height for b in self.last_blocks if math.hypot(b.position[0] - px, b.position[1] - py) < 15.0]
        surface = self.perception.surface_height(self.last_depth, px, py, guess=max(below, default=0.0))
        roll = self._jaw_roll(px, py, yaw, edge)
        q_carry, q_above, q_place = vertical_approach(px, py, release_height(surface, edge, PLACE_DROP_MM),
                                                      surface + edge + c.hover_mm * 0.5, roll, self._cmd,
                                                      self.robot, z_over=surface + edge + c.hover_mm)
        yield from self._transit(q_carry, edge)
        yield from self._move(q_above)
        yield from self._move(q_place, c.approach_scale)
        self._grip = self._open_for(edge)
        yield from self._wait(c.release_seconds)
        self._placed.append((px, py, surface + edge, edge))
        yield from self._move(q_above, c.approach_scale * 1.5)
        yield from self._move(q_carry)  # straight up before any sideways move
        self._grip = 1.0

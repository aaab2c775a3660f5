"""teach_and_repeat: swap two blocks via an intermediate spot (the course's teach-and-repeat event; recording
and replaying the waypoints is not part of the task spec).

Level 1: the course's points, large cubes at A = (-100, 225) and B = (100, 225) mm, intermediate C = (250, 75).
Levels >= 2: A, B and C drawn anywhere reachable top-down, at least 100 mm apart; 2: the two cubes of random
sizes; 3: random yaw and 1..2 bystander cubes (stacks two high); 4: distractors, bystander stacks three high,
colours repeated. Bystanders keep 60 mm clear of A, B and C.
Goal: {"blocks": [i, j], "starts": [A, B], "via": C}. Success: each of the two blocks within 15 mm (xy) of the
other's start, upright on the board, and no block centre within 40 mm of C. Score: fraction of the two placed.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from rx200_learn.sim.layout import BlockSpec, PlacedBlock
from rx200_learn.tasks.base import Episode, TaskError, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import XY_TOL_MM, describe, on_board, xy_dist
from rx200_learn.tasks.sampling import (
    FULL,
    clutter,
    colours,
    finish,
    radius,
    sample_spot,
    tag_keep_out,
    top_down_reachable,
)

COURSE = ((-100.0, 225.0), (100.0, 225.0), (250.0, 75.0))  # A, B, C mm
MIN_APART_MM = 100.0
VIA_CLEAR_MM = 40.0  # C is empty when no block centre is this close
BYSTANDER_CLEAR_MM = 60.0


class TeachAndRepeat(BlockTask):
    """Swap the two blocks at A and B, using C as the intermediate spot."""

    name: ClassVar[str] = "teach_and_repeat"
    env_name: ClassVar[str] = "TeachAndRepeat"
    max_episode_seconds: ClassVar[float] = 120.0

    def draw(self, rng: np.random.Generator) -> Episode:
        r, cat, board = self.rules, self.catalog, self.board
        sizes = [str(s) for s in rng.choice(["large", "small"], 2)] if r.mixed_sizes else ["large", "large"]
        specs = [BlockSpec("cube", s, c) for s, c in zip(sizes, colours(rng, 2, r.repeat_colours), strict=True)]
        spots = list(COURSE) if self.level == 1 else self._spots(rng)
        yaw = rng.uniform(-math.pi / 4, math.pi / 4, 2) if r.random_yaw else np.zeros(2)
        blocks = [PlacedBlock(s, *p, 0.0, float(y)) for s, p, y in zip(specs, spots[:2], yaw, strict=True)]
        if self.level >= 3:
            n = int(rng.integers(1, 3)) if self.level == 3 else 3
            others = [BlockSpec("cube", str(s), c) for s, c in
                      zip(rng.choice(["large", "small"], n), colours(rng, n, r.repeat_colours), strict=True)]
            keep = [(x, y, BYSTANDER_CLEAR_MM) for x, y in spots]
            blocks += clutter(rng, others, r, FULL, board, cat, keep)
        goal = {"blocks": [0, 1], "starts": [[float(v) for v in p] for p in spots[:2]],
                "via": [float(v) for v in spots[2]]}
        return Episode(finish(blocks, board, cat), goal)

    def _spots(self, rng: np.random.Generator) -> list[tuple[float, float]]:
        """A, B, C: free, reachable (checked for a large cube, the harder one) and MIN_APART_MM apart."""
        big = BlockSpec("cube", "large")
        r, z = radius(big, self.catalog), self.catalog.cube_edge["large"] / 2
        for _ in range(20):
            spots, taken = [], tag_keep_out(self.board)
            for _k in range(3):
                def ok(x, y, spots=spots):
                    return (all(math.hypot(x - sx, y - sy) >= MIN_APART_MM for sx, sy in spots)
                            and top_down_reachable(x, y, z))

                xy = sample_spot(rng, r, FULL, taken, self.board, ok)
                if xy is None:
                    break
                spots.append(xy)
                taken.append((*xy, r))
            else:
                return spots
        raise TaskError(f"{self.name}: found no three free spots")

    def instruction(self, episode: Episode) -> str:
        a, b = (episode.layout.blocks[i].spec for i in episode.goal["blocks"])
        cx, cy = episode.goal["via"]
        return (f"swap the {a.size} {a.colour} block and the {b.size} {b.colour} block, using the spot at "
                f"({cx:.0f}, {cy:.0f}) mm as the intermediate location")

    def goal_vector(self, episode: Episode) -> np.ndarray:
        """[ax, ay, bx, by, cx, cy] mm: the two starts and the intermediate spot."""
        g = episode.goal
        return np.array([*g["starts"][0], *g["starts"][1], *g["via"]], np.float32)

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        g = episode.goal
        (i, j), (a, b) = g["blocks"], g["starts"]
        problems = []
        for k, target in ((i, b), (j, a)):
            o = state.blocks[k]
            d = xy_dist(o, target)
            if d > XY_TOL_MM:
                problems.append(f"{describe(o)} is {d:.0f} mm from the other block's start (max {XY_TOL_MM:.0f})")
            elif not on_board(o, self.catalog):
                problems.append(f"{describe(o)} is not standing upright on the board")
        score = 1.0 - len(problems) / 2
        busy = [o for o in state.blocks if xy_dist(o, g["via"]) < VIA_CLEAR_MM]
        if busy:
            problems.append(f"the intermediate spot is not empty: {describe(busy[0])} is on it")
        return TaskResult(not problems, score, "; ".join(problems))

"""pick_and_stack: all small cubes in one stack on AprilTag 1 at (-250, -25) mm, all large cubes in one stack on
tag 2 at (250, -25) mm (the paper's choice: first tag small, second large). Tags 3 and 4 at (+-250, 275) lie
372 mm from the base, beyond top-down reach (360 mm), so they are not targets.

A stack: its bottom cube rests on the board, each next one on the one below (faces within 5 mm), every cube
upright with its centre within 15 mm (xy) of the tag. Final stacks stay reachable top-down: at most 4 large
(top centre at 133 mm) and 6 small (137.5 mm). Cubes start "within the four tags" (|x| <= 250, 50 <= y <= 275).
Cubes per level (large, small): 1: 2..4, 0; 2: 2..4, 2..4; 3: 3..4, 3..5; 4: 3..4, 3..6 (colours repeat).
Score: fraction of cubes in their stack.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from rx200_learn.tasks.base import Episode, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import XY_TOL_MM, cubes_of, describe, stacks, xy_dist
from rx200_learn.tasks.sampling import Region, clutter, cubes, finish

TAGS = {"small": 1, "large": 2}  # size -> AprilTag id
START = Region(x=(-250.0, 250.0), y=(50.0, 275.0))
COUNTS = {1: ((2, 4), (0, 0)), 2: ((2, 4), (2, 4)), 3: ((3, 4), (3, 5)), 4: ((3, 4), (3, 6))}


class PickAndStack(BlockTask):
    """Stack the small cubes on tag 1 and the large cubes on tag 2."""

    name: ClassVar[str] = "pick_and_stack"
    env_name: ClassVar[str] = "PickAndStack"
    max_episode_seconds: ClassVar[float] = 180.0

    def tag_xy(self, size: str) -> tuple[float, float]:
        x, y, _ = self.board.tags.centre(TAGS[size])
        return float(x), float(y)

    def draw(self, rng: np.random.Generator) -> Episode:
        r = self.rules
        (l0, l1), (s0, s1) = COUNTS[self.level]
        specs = (cubes(rng, "large", int(rng.integers(l0, l1 + 1)), r.repeat_colours)
                 + cubes(rng, "small", int(rng.integers(s0, s1 + 1)), r.repeat_colours))
        layout = finish(clutter(rng, specs, r, START, self.board, self.catalog), self.board, self.catalog)
        goal = {f"{s}_tag": TAGS[s] for s in TAGS} | {f"{s}_xy": list(self.tag_xy(s)) for s in TAGS}
        return Episode(layout, goal)

    def instruction(self, episode: Episode) -> str:
        if self.level == 1:
            return "stack the large blocks on the right AprilTag"
        return "stack the small blocks on the left AprilTag and the large blocks on the right one"

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        done, total, reasons, details = 0, 0, [], {}
        for size in TAGS:
            cs = cubes_of(state, size)
            if not cs:
                continue
            tag = self.tag_xy(size)
            found = stacks(cs, self.catalog, centre=tag)
            chain = found[0] if found else []
            done, total = done + len(chain), total + len(cs)
            details[f"{size}_stack"] = [b.index for b in chain]
            if len(chain) < len(cs):
                miss = next(b for b in cs if b.index not in details[f"{size}_stack"])
                reasons.append(f"the {size} stack on tag {TAGS[size]} holds {len(chain)} of {len(cs)} {size} "
                               f"cubes ({describe(miss)} is {xy_dist(miss, tag):.0f} mm from the tag, "
                               f"max {XY_TOL_MM:.0f}, or not resting on the stack)")
        score = done / total if total else 1.0
        return TaskResult(not reasons, score, "; ".join(reasons), details)

"""pick_and_sort: small cubes to the left, large cubes to the right, in the -y half (the course's sort'n stack
rule). The zones bound the cube centres (mm) and are reachable top-down everywhere (170..360 mm from the base):

    small zone: x in [-320, -170], y in [-150, 0]   (left of the base; tag 1 at (-250, -25) lies inside)
    large zone: x in [170, 320],   y in [-150, 0]   (right of the base; tag 2 at (250, -25) lies inside)

They keep clear of the arm base (|x| >= 170) and of the board edge (y >= -150 leaves a 38 mm cube 6 mm inside).
Cubes start in the +y half (y >= 50 mm), as in the course. Success: every cube upright with its centre in its
zone (stacked inside the zone counts); distractors may be left anywhere. Score: fraction of cubes sorted.
Cubes per level (large, small): 1: 3..6, 0; 2: 2..4, 2..4; 3: 3..5, 3..5; 4: 3..6, 3..6 (colours repeat).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from rx200_learn.tasks.base import Episode, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import describe, upright, xy
from rx200_learn.tasks.sampling import FRONT, clutter, cubes, finish

ZONES = {"small": ((-320.0, -170.0), (-150.0, 0.0)), "large": ((170.0, 320.0), (-150.0, 0.0))}  # (x, y) mm
COUNTS = {1: ((3, 6), (0, 0)), 2: ((2, 4), (2, 4)), 3: ((3, 5), (3, 5)), 4: ((3, 6), (3, 6))}


def in_zone(p, zone) -> bool:
    (x0, x1), (y0, y1) = zone
    return bool(x0 <= p[0] <= x1 and y0 <= p[1] <= y1)


class PickAndSort(BlockTask):
    """Sort the cubes by size into the two -y zones."""

    name: ClassVar[str] = "pick_and_sort"
    env_name: ClassVar[str] = "PickAndSort"
    max_episode_seconds: ClassVar[float] = 180.0

    def draw(self, rng: np.random.Generator) -> Episode:
        r = self.rules
        (l0, l1), (s0, s1) = COUNTS[self.level]
        specs = (cubes(rng, "large", int(rng.integers(l0, l1 + 1)), r.repeat_colours)
                 + cubes(rng, "small", int(rng.integers(s0, s1 + 1)), r.repeat_colours))
        layout = finish(clutter(rng, specs, r, FRONT, self.board, self.catalog), self.board, self.catalog)
        return Episode(layout, {"zones": {k: [list(v) for v in z] for k, z in ZONES.items()}})

    def instruction(self, episode: Episode) -> str:
        return "sort the blocks: small ones to the left, large ones to the right"

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        cs = [b for b in state.blocks if b.is_cube]
        wrong = [b for b in cs if not (in_zone(xy(b), ZONES[b.size]) and upright(b))]
        score = 1.0 - len(wrong) / len(cs) if cs else 1.0
        if not wrong:
            return TaskResult(True, score)
        b = wrong[0]
        if not upright(b):
            why = f"tilted {math.degrees(b.tilt):.0f} deg"
        else:
            other = [k for k, z in ZONES.items() if in_zone(xy(b), z)]
            where = f"in the {other[0]} zone" if other else f"at ({b.position[0]:.0f}, {b.position[1]:.0f}) mm"
            why = f"{where}, not in the {b.size} zone"
        return TaskResult(False, score, f"{len(wrong)} of {len(cs)} cubes not sorted: {describe(b)} is {why}",
                          {"unsorted": [b.index for b in wrong]})

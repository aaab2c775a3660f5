"""to_the_sky: every large cube in one stack, as high as possible. A stack: its bottom cube rests on the board,
each next one on the one below (faces within 5 mm), every cube upright within 15 mm (xy) of the bottom one.

Large cubes per level: 1: 4; 2: 5 (+ 2..3 small ones, which do not count); 3: 5 (random yaw, two-high stacks);
4: 6 (+ distractors, three-high stacks). Five large cubes (top at 190 mm) are the most a straight-down grasp can
stack (130..205 mm from the base); the sixth needs a tilted approach. Score: the tallest large-cube stack's top
height / (number of large cubes x 38 mm), 1.0 on success.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from rx200_learn.tasks.base import Episode, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import cubes_of, stacks, top
from rx200_learn.tasks.sampling import FIELD, clutter, cubes, finish

N_LARGE = {1: 4, 2: 5, 3: 5, 4: 6}
N_SMALL = (2, 3)  # at levels >= 2


class ToTheSky(BlockTask):
    """One tower of all the large cubes."""

    name: ClassVar[str] = "to_the_sky"
    env_name: ClassVar[str] = "ToTheSky"
    max_episode_seconds: ClassVar[float] = 600.0

    def draw(self, rng: np.random.Generator) -> Episode:
        r = self.rules
        specs = cubes(rng, "large", N_LARGE[self.level], r.repeat_colours)
        if r.mixed_sizes:
            specs += cubes(rng, "small", int(rng.integers(N_SMALL[0], N_SMALL[1] + 1)), r.repeat_colours)
        layout = finish(clutter(rng, specs, r, FIELD, self.board, self.catalog), self.board, self.catalog)
        return Episode(layout, {"n_large": N_LARGE[self.level]})

    def instruction(self, episode: Episode) -> str:
        return "stack all the large blocks into one tower, as high as possible"

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        cs = cubes_of(state, "large")
        found = stacks(cs, self.catalog)
        best = found[0] if found else []
        height = top(best[-1], self.catalog) if best else 0.0
        full = len(cs) * self.catalog.cube_edge["large"]
        details = {"stack": [b.index for b in best], "height_mm": height}
        if len(best) == len(cs):
            return TaskResult(True, 1.0, "", details)
        return TaskResult(False, min(1.0, height / full) if full else 0.0,
                          f"the tallest stack holds {len(best)} of {len(cs)} large cubes ({height:.0f} of "
                          f"{full:.0f} mm)", details)

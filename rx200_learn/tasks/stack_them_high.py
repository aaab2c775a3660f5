"""stack_them_high: the cubes of each size in one stack, in rainbow order from the bottom (red orange yellow
green blue violet; a colour subset keeps that order). A stack: its bottom cube rests on the board, each next one
on the one below (faces within 5 mm), every cube upright with its centre within 15 mm (xy) of the bottom one's.

Level 1: large cubes only (one stack); levels >= 2: large and small (two stacks). Counts: 3..5 large (five
large reach 209 mm, the highest top-down place at 130..205 mm from the base) and 3..6 small; each colour at most
once per size at every level (level 4's "colours repeated" does not apply to rainbow tasks). Cubes start in the
front field (|x| <= 200, y >= 50), leaving the sides and the -y strip free. Score: per size, the cubes of the
best stack up to the first one out of rainbow order; summed over cubes.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from rx200_learn.tasks.base import Episode, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import cubes_of, rainbow_prefix, stacks
from rx200_learn.tasks.sampling import FIELD, clutter, cubes, finish

COUNTS = {"large": (3, 5), "small": (3, 6)}


class StackThemHigh(BlockTask):
    """Stack each size in rainbow order, red at the bottom."""

    name: ClassVar[str] = "stack_them_high"
    env_name: ClassVar[str] = "StackThemHigh"
    max_episode_seconds: ClassVar[float] = 600.0

    @property
    def sizes(self) -> tuple[str, ...]:
        return ("large", "small") if self.rules.mixed_sizes else ("large",)

    def draw(self, rng: np.random.Generator) -> Episode:
        specs = []
        for size in self.sizes:
            lo, hi = COUNTS[size]
            specs += cubes(rng, size, int(rng.integers(lo, hi + 1)))
        layout = finish(clutter(rng, specs, self.rules, FIELD, self.board, self.catalog), self.board, self.catalog)
        return Episode(layout, {"sizes": list(self.sizes)})

    def instruction(self, episode: Episode) -> str:
        if len(self.sizes) == 1:
            return "stack the large blocks in rainbow order, red at the bottom"
        return "stack the large blocks and the small blocks in two stacks, each in rainbow order, red at the bottom"

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        got, n, problems, details = 0, 0, [], {}
        for size in self.sizes:
            cs = cubes_of(state, size)
            found = stacks(cs, self.catalog)
            best = max(found, key=rainbow_prefix, default=[])
            k = rainbow_prefix(best)
            got, n = got + k, n + len(cs)
            details[f"{size}_stack"] = [b.index for b in best]
            if k == len(cs):
                continue
            if len(best) == len(cs):
                problems.append(f"the {size} stack is not in rainbow order from the bottom: "
                                + " ".join(b.colour for b in best))
            else:
                problems.append(f"the best {size} stack holds {k} of {len(cs)} {size} cubes in rainbow order")
        score = got / n if n else 1.0
        return TaskResult(not problems, score, "; ".join(problems), details)

"""line_them_up: the cubes of each size in one line, in rainbow order (red orange yellow green blue violet),
the course's "line 'em up" rule made precise (mm):

- the line of a size is the least-squares (orthogonal) fit through the centres of its cubes;
- every cube of that size stands upright on the board with its centre within 30 mm of the line;
- ordered by their coordinate along the line, the colours follow the rainbow order (read either way);
- the line's extent, first to last centre plus one cube edge, is under 300 mm (six 38 mm cubes fit).

Level 1: the six large cubes (one line); levels >= 2: six large and six small (two lines). Each colour appears
once per size at every level (level 4's "colours repeated" does not apply to rainbow tasks). Cubes start in the
front field (|x| <= 200, y >= 50), leaving the side corridors (|x| >= 230) and the -y strip free to build in.
Score: per line, the longest run of cubes on the line in rainbow order, scaled down by 300 / extent if the
line is too long; summed over cubes.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from rx200_learn.sim.params import COLOURS
from rx200_learn.tasks.base import Episode, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import cubes_of, describe, longest_rainbow_run, on_board, xy
from rx200_learn.tasks.sampling import FIELD, clutter, cubes, finish

MAX_OFF_LINE_MM = 30.0
MAX_LENGTH_MM = 300.0


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthogonal least-squares line through (n, 2) points mm: (centroid, unit direction, its larger component
    positive)."""
    c = points.mean(axis=0)
    if len(points) < 2:
        return c, np.array([1.0, 0.0])
    d = np.linalg.svd(points - c)[2][0]
    return c, d if d[np.argmax(np.abs(d))] > 0 else -d


class LineThemUp(BlockTask):
    """Line up each size in rainbow order."""

    name: ClassVar[str] = "line_them_up"
    env_name: ClassVar[str] = "LineThemUp"
    max_episode_seconds: ClassVar[float] = 600.0

    @property
    def sizes(self) -> tuple[str, ...]:
        return ("large", "small") if self.rules.mixed_sizes else ("large",)

    def draw(self, rng: np.random.Generator) -> Episode:
        specs = [s for size in self.sizes for s in cubes(rng, size, len(COLOURS))]
        layout = finish(clutter(rng, specs, self.rules, FIELD, self.board, self.catalog), self.board, self.catalog)
        return Episode(layout, {"sizes": list(self.sizes)})

    def instruction(self, episode: Episode) -> str:
        if len(self.sizes) == 1:
            return "line up the large blocks in rainbow order"
        return "line up the large blocks and the small blocks in two lines, each in rainbow order"

    def judge_line(self, size: str, state: WorldState) -> tuple[float, list[str]]:
        """(rainbow-ordered cubes on the line, scaled by the length rule; problems) of one size."""
        cs = cubes_of(state, size)
        standing = [b for b in cs if on_board(b, self.catalog)]
        ids = {b.index for b in standing}
        problems = [f"{describe(b)} is not standing upright on the board" for b in cs if b.index not in ids]
        if not standing:
            return 0.0, problems
        p = np.array([xy(b) for b in standing])
        c, d = fit_line(p)
        t = (p - c) @ d
        off = np.abs((p - c) @ np.array([-d[1], d[0]]))
        problems += [f"{describe(b)} is {o:.0f} mm from the {size} line (max {MAX_OFF_LINE_MM:.0f})"
                     for b, o in zip(standing, off, strict=True) if o > MAX_OFF_LINE_MM]
        order = np.argsort(t)
        on_line = [standing[i] for i in order if off[i] <= MAX_OFF_LINE_MM]
        run = longest_rainbow_run([b.colour for b in on_line])
        if run < len(on_line):
            problems.append(f"the {size} line is not in rainbow order: {' '.join(b.colour for b in on_line)}")
        length = float(t.max() - t.min()) + self.catalog.cube_edge[size]
        if length >= MAX_LENGTH_MM:
            problems.append(f"the {size} line is {length:.0f} mm long (max {MAX_LENGTH_MM:.0f})")
        return run * min(1.0, MAX_LENGTH_MM / length), problems

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        got, n, problems = 0.0, 0, []
        for size in self.sizes:
            g, p = self.judge_line(size, state)
            got, n, problems = got + g, n + len(cubes_of(state, size)), problems + p
        score = got / n if n else 1.0
        return TaskResult(not problems, score, "; ".join(problems), {"problems": problems})

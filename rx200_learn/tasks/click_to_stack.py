"""click_to_stack: click_to_grab with the drop point on a stack: pick the cube under pixel p1 and put it on the cube
under pixel p2 (the top of a stack of one to four cubes).

The data a goal-conditioned pick-and-place skill needs to stack (``--policy.type=skill`` on pick_and_stack,
stack_them_high, to_the_sky): the goal vector is click_to_grab's (``[pick x, y, place x, y]`` mm, located from the
clicked pixels), so both tasks' recordings train one policy.
Goal: {"pick_index", "support_index" (the stack's top cube), "place_xy": [x, y] mm (the support's centre), "p1",
"p2": [u, v]} with p1 / p2 pixels of the 1280x720 colour camera of the pick cube's and the support's top-face
centres. The pick cube is at least 80 mm from the stack, and the place on top of it reachable top-down.
Success: the cube upright, its centre within 15 mm (xy) of place_xy, its bottom face within 5 mm of the support's
top face; no other block moved more than 10 mm. Score: 1.0 on success, else the fraction of the initial distance
covered toward place_xy.
Levels: 1: large cubes: the pick cube and a stack of 1..4 large cubes; 2: mixed sizes (a small support takes a
small cube), 1..2 other cubes; 3: random yaw, the other cubes may stand two high; 4: distractors, colours repeated.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from rx200_learn.sim.layout import BlockSpec
from rx200_learn.tasks.base import Episode, WorldState
from rx200_learn.tasks.click_to_grab import MIN_PLACE_MM, ClickToGrab
from rx200_learn.tasks.judging import Z_TOL_MM, describe, top
from rx200_learn.tasks.sampling import (
    FULL,
    colours,
    distractors,
    finish,
    group_stacks,
    n_distractors,
    place_groups,
    top_down_reachable,
)

SUPPORT_HEIGHTS = (1, 4)  # cubes in the stack the cube goes on (a fifth large cube tops out at 190 mm)
N_OTHER = (1, 2)  # other cubes at levels >= 2 (at most six cubes in all: six colours)


class ClickToStack(ClickToGrab):
    """Put the cube under pixel p1 on the stack under pixel p2."""

    name: ClassVar[str] = "click_to_stack"
    env_name: ClassVar[str] = "ClickToStack"
    max_episode_seconds: ClassVar[float] = 60.0

    def _try_draw(self, rng: np.random.Generator) -> Episode | None:
        r, cat = self.rules, self.catalog
        k = int(rng.integers(SUPPORT_HEIGHTS[0], SUPPORT_HEIGHTS[1] + 1))
        sizes = sorted(str(s) for s in rng.choice(["large", "small"], k + 1)) if r.mixed_sizes \
            else ["large"] * (k + 1)  # sorted: large before small, so the larger cubes are below
        n_other = int(rng.integers(N_OTHER[0], min(N_OTHER[1], 5 - k) + 1)) if r.mixed_sizes else 0  # <= 6 cubes
        other_sizes = [str(s) for s in rng.choice(["large", "small"], n_other)]
        names = colours(rng, k + 1 + n_other, r.repeat_colours)
        support = [BlockSpec("cube", s, c) for s, c in zip(sizes[:k], names[:k], strict=True)]
        pick = BlockSpec("cube", sizes[k], names[k])  # no larger than the support's top cube
        others = [BlockSpec("cube", s, c) for s, c in zip(other_sizes, names[k + 1:], strict=True)]
        groups = [support, [pick], *group_stacks(rng, others, min(r.max_stack, 2), cat)]
        groups += [[s] for s in distractors(rng, n_distractors(rng, r))]
        placed = place_groups(rng, groups, FULL, self.board, cat, r.random_yaw)
        blocks = [b for g in placed for b in g]
        top_cube, cube = placed[0][-1], placed[1][0]
        if math.hypot(cube.x - top_cube.x, cube.y - top_cube.y) < MIN_PLACE_MM:
            return None
        if not top_down_reachable(top_cube.x, top_cube.y, top_cube.top(cat) + cat.cube_edge[pick.size] / 2):
            return None
        p1, p2 = self.camera.project(np.array([[cube.x, cube.y, cube.top(cat)],
                                               [top_cube.x, top_cube.y, top_cube.top(cat)]]))[0]
        goal = {"pick_index": k, "support_index": k - 1, "place_xy": [float(top_cube.x), float(top_cube.y)],
                "p1": [float(v) for v in p1], "p2": [float(v) for v in p2]}
        return Episode(finish(blocks, self.board, cat), goal)

    def instruction(self, episode: Episode) -> str:
        blocks = episode.layout.blocks
        s, t = blocks[episode.goal["pick_index"]].spec, blocks[episode.goal["support_index"]].spec
        return f"pick up the {s.size} {s.colour} block and put it on the {t.size} {t.colour} block"

    def support_problem(self, episode: Episode, state: WorldState, block) -> str | None:
        """None if ``block`` rests on the support (its bottom face within Z_TOL_MM of the support's top)."""
        below = state.blocks[episode.goal["support_index"]]
        gap = block.bottom(self.catalog) - top(below, self.catalog)
        if abs(gap) > Z_TOL_MM:
            return (f"{describe(block)} is not resting on {describe(below)} (its bottom face {gap:+.0f} mm from that "
                    f"cube's top, max {Z_TOL_MM:.0f})")
        return None

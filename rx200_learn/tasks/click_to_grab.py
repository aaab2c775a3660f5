"""click_to_grab: pick the block under pixel p1 and place it at pixel p2 (the paper's click-to-grab/drop event).

Goal: {"pick_index", "place_xy": [x, y] mm, "p1": [u, v], "p2": [u, v]}, where p1 / p2 are pixels of the
1280x720 colour camera (``load_camera().project``) of the pick block's top-face centre and of the place point at
z = 0. The pick block is a cube with nothing on it; the place point is a free spot (clear of every block and
tag), at least 80 mm from the pick block, reachable top-down. Success: the block's centre within 15 mm (xy) of
place_xy, upright (tilt < 10 deg), resting (on the board or on whatever is there); no other block moved more than
10 mm. Score: 1.0 on success, else the fraction of the initial distance covered toward place_xy.
Level 1: one large cube; 2: one of 3..5 mixed cubes; 3: random yaw, stacks two high may be present; 4: with
distractors, stacks three high, colours repeated.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from rx200_learn.sim.layout import BlockSpec
from rx200_learn.tasks.base import Episode, TaskError, TaskResult, WorldState
from rx200_learn.tasks.common import BlockTask
from rx200_learn.tasks.judging import UPRIGHT_RAD, XY_TOL_MM, describe, upright, xy_dist
from rx200_learn.tasks.sampling import (
    FULL,
    colours,
    distractors,
    finish,
    group_stacks,
    n_distractors,
    place_groups,
    radius,
    sample_spot,
    tag_keep_out,
    top_down_reachable,
)
from rx200_learn.vision.camera import CameraModel, load_camera

MOVED_MM = 10.0  # other blocks may move this much
MIN_PLACE_MM = 80.0  # least distance from the pick block to the place point
N_CUBES = (3, 5)  # levels >= 2


class ClickToGrab(BlockTask):
    """Move the block under pixel p1 to the board point under pixel p2."""

    name: ClassVar[str] = "click_to_grab"
    env_name: ClassVar[str] = "ClickToGrab"
    max_episode_seconds: ClassVar[float] = 60.0

    def __init__(self, level: int = 1, board=None, catalog=None, camera: CameraModel | None = None):
        super().__init__(level, board, catalog)
        self.camera = camera or load_camera()

    def draw(self, rng: np.random.Generator) -> Episode:
        for _ in range(20):
            ep = self._try_draw(rng)
            if ep is not None:
                return ep
        raise TaskError(f"{self.name}: found no free place point; use fewer blocks")

    def _try_draw(self, rng: np.random.Generator) -> Episode | None:
        r, cat = self.rules, self.catalog
        n = int(rng.integers(N_CUBES[0], N_CUBES[1] + 1)) if r.mixed_sizes else 1
        sizes = [str(s) for s in rng.choice(["large", "small"], n)] if r.mixed_sizes else ["large"]
        specs = [BlockSpec("cube", s, c) for s, c in zip(sizes, colours(rng, n, r.repeat_colours), strict=True)]
        groups = group_stacks(rng, specs, r.max_stack, cat)
        shapes = [[s] for s in distractors(rng, n_distractors(rng, r))]
        placed = place_groups(rng, groups + shapes, FULL, self.board, cat, r.random_yaw)
        blocks = [b for g in placed for b in g]
        tops = np.cumsum([len(g) for g in placed[:len(groups)]]) - 1  # cube stacks come first
        pick = int(tops[rng.integers(len(tops))])
        b = blocks[pick]
        taken = [(p.x, p.y, radius(p.spec, cat)) for p in blocks] + tag_keep_out(self.board)
        e = cat.cube_edge[b.spec.size]

        def ok(x, y):
            return math.hypot(x - b.x, y - b.y) >= MIN_PLACE_MM and top_down_reachable(x, y, e / 2)

        spot = sample_spot(rng, radius(b.spec, cat), FULL, taken, self.board, ok)
        if spot is None:
            return None
        p1, p2 = self.camera.project(np.array([[b.x, b.y, b.top(cat)], [*spot, 0.0]]))[0]
        goal = {"pick_index": pick, "place_xy": [float(v) for v in spot], "p1": [float(v) for v in p1],
                "p2": [float(v) for v in p2]}
        return Episode(finish(blocks, self.board, cat), goal)

    def instruction(self, episode: Episode) -> str:
        s = episode.layout.blocks[episode.goal["pick_index"]].spec
        return f"pick up the {s.size} {s.colour} block and place it at the clicked point"

    def goal_vector(self, episode: Episode) -> np.ndarray:
        """[pick_x, pick_y, place_x, place_y] mm."""
        b = episode.layout.blocks[episode.goal["pick_index"]]
        return np.array([b.x, b.y, *episode.goal["place_xy"]], np.float32)

    def observed_goal_vector(self, episode: Episode, locate) -> np.ndarray:
        """[pick_x, pick_y, place_x, place_y] mm as the camera locates the clicked pixels p1 and p2 (``locate(uv) ->
        (x, y, z)`` mm, e.g. ``ObjectStatePerception.locate``): what the real arm knows of the goal."""
        pick, place = locate(episode.goal["p1"]), locate(episode.goal["p2"])
        return np.array([pick[0], pick[1], place[0], place[1]], np.float32)

    def judge(self, episode: Episode, state: WorldState) -> TaskResult:
        g, blocks = episode.goal, episode.layout.blocks
        b = state.blocks[g["pick_index"]]
        start = blocks[g["pick_index"]]
        d, d0 = xy_dist(b, g["place_xy"]), math.hypot(start.x - g["place_xy"][0], start.y - g["place_xy"][1])
        moved = [o for o in state.blocks if o.index != b.index
                 and float(np.linalg.norm(o.position - blocks[o.index].centre(self.catalog))) > MOVED_MM]
        score = float(np.clip(1.0 - d / d0, 0.0, 1.0)) if d0 > 0 else 0.0
        if d > XY_TOL_MM:
            return TaskResult(False, score, f"{describe(b)} is {d:.0f} mm from the place point (max {XY_TOL_MM:.0f})")
        if not upright(b):
            return TaskResult(False, score, f"{describe(b)} is tilted {math.degrees(b.tilt):.0f} deg "
                                            f"(max {math.degrees(UPRIGHT_RAD):.0f})")
        problem = self.support_problem(episode, state, b)
        if problem:
            return TaskResult(False, score, problem)
        if moved:
            return TaskResult(False, score, f"{describe(moved[0])} was moved more than {MOVED_MM:.0f} mm",
                              {"moved": [o.index for o in moved]})
        return TaskResult(True, 1.0)

    def support_problem(self, episode: Episode, state: WorldState, block) -> str | None:
        """Why the placed ``block`` does not rest on what it should (None: it does); here anything it rests on."""
        return None

"""Task strategies for the scripted expert: what to move where, decided from what the camera sees now.

Each strategy knows the task's rules (zones, tags, rainbow order), as a student knows the course rules, and
nothing else: no simulator state. ``strategy_for(task, episode)`` builds the right one.
"""

from __future__ import annotations

import math

import numpy as np

from rx200_learn.sim.params import COLOURS
from rx200_learn.tasks.real_board import CLICK_TASKS
from rx200_learn.vision.detection import Block
from scripted_experts.expert import PickPlace, ScriptedExpert

RAINBOW = {c: i for i, c in enumerate(COLOURS)}
EDGE = {"large": 38.0, "small": 25.0}
NEAR_MM = 15.0


def _dist(b: Block, xy) -> float:
    return math.hypot(b.position[0] - xy[0], b.position[1] - xy[1])


def _free(xy, blocks: list[Block], expert: ScriptedExpert, clearance: float, edge: float = EDGE["large"]) -> bool:
    """No detected cube within ``clearance`` mm (centre to centre) and nothing at all (distractors too) standing
    on the footprint of a cube of ``edge`` mm placed there (a disc of 0.6 edge + 3 mm in the height map)."""
    if any(_dist(b, xy) < clearance for b in blocks):
        return False
    r = 0.6 * edge + 3.0
    return expert.free_radius(*xy, r) >= r


def _park_spot(blocks, expert, avoid) -> tuple[float, float] | None:
    """A free, reachable board spot to set a block aside (mm), away from the points in ``avoid``."""
    for r in (220.0, 260.0, 300.0, 180.0):
        for ang in np.linspace(-1.2, 1.2, 13):
            xy = (-r * math.sin(ang), r * math.cos(ang))
            if all(math.hypot(xy[0] - a[0], xy[1] - a[1]) > 70 for a in avoid) and _free(xy, blocks, expert, 55.0) \
                    and expert.reachable(*xy, 40.0):
                return xy
    return None


class ClickToGrab:
    """Pick the cube under pixel p1 and place it at the board point under pixel p2 (the paper's clicks)."""

    def __init__(self, goal: dict):
        self.p1, self.p2 = np.asarray(goal["p1"], float), np.asarray(goal["p2"], float)
        self.target: tuple[float, float] | None = None
        self.moved = False

    def next_move(self, blocks, expert):
        if self.target is None:
            p = expert.perception.pixel_to_board(self.p2, expert.last_depth)
            self.target = (float(p[0]), float(p[1]))
        if self.moved or not blocks:
            return None
        best = min(blocks, key=lambda b: float(np.hypot(*(np.asarray(b.pixel) - self.p1))))
        if _dist(best, self.target) < NEAR_MM:
            self.moved = True
            return None
        return PickPlace(best, self.target)


class ZoneSort:
    """pick_and_sort: every cube into the zone of its size, on free slots of a grid inside the zone."""

    def __init__(self, zones: dict):
        self.zones = zones

    def slots(self, size):
        (x0, x1), (y0, y1) = self.zones[size]
        step = EDGE[size] + 14.0
        xs = np.arange(x0 + EDGE[size] / 2 + 2, x1 - EDGE[size] / 2 - 2 + 1e-9, step)
        ys = np.arange(y0 + EDGE[size] / 2 + 2, y1 - EDGE[size] / 2 - 2 + 1e-9, step)
        return [(float(x), float(y)) for y in ys for x in xs]

    def inside(self, b: Block) -> bool:
        (x0, x1), (y0, y1) = self.zones[b.size]
        return x0 <= b.position[0] <= x1 and y0 <= b.position[1] <= y1

    def next_move(self, blocks, expert):
        todo = sorted((b for b in blocks if not self.inside(b)), key=lambda b: -b.height)
        for b in todo:
            for xy in self.slots(b.size):
                if _free(xy, blocks, expert, EDGE[b.size] + 6, EDGE[b.size]) and expert.reachable(*xy, EDGE[b.size]):
                    return PickPlace(b, xy, yaw=0.0)
        return None


class StackOnTags:
    """pick_and_stack: cubes of each size stacked on their tag (heights measured from depth)."""

    def __init__(self, targets: dict):
        self.targets = targets  # size -> (x, y)

    def next_move(self, blocks, expert):
        todo = sorted((b for b in blocks if _dist(b, self.targets[b.size]) > NEAR_MM), key=lambda b: -b.height)
        return PickPlace(todo[0], self.targets[todo[0].size], yaw=0.0) if todo else None


class RainbowStacks:
    """stack_them_high / to_the_sky: one stack per size at a fixed base, built bottom to top in rainbow order
    (to_the_sky: any order). Blocks covering a needed one are first set aside."""

    def __init__(self, bases: dict, sizes: tuple[str, ...], ordered: bool = True):
        self.bases, self.sizes, self.ordered = bases, sizes, ordered
        self.placed: dict[str, list[str]] = {s: [] for s in sizes}

    def next_move(self, blocks, expert):
        at_base = {size: [b for b in blocks if _dist(b, self.bases[size]) <= NEAR_MM] for size in self.sizes}
        # first take every other stack apart, so that no block the stacks need stays hidden
        covering = sorted((b for b in blocks if b.level > 1 and all(_dist(b, xy) > NEAR_MM
                                                                     for xy in self.bases.values())),
                          key=lambda b: -b.height)
        if covering:
            b = covering[0]
            if b.size in self.sizes and not self.ordered:
                return PickPlace(b, self.bases[b.size], yaw=0.0)
            spot = _park_spot(blocks, expert, list(self.bases.values()))
            if spot is not None:
                return PickPlace(b, spot)
        for size in self.sizes:
            loose = [b for b in blocks if b.size == size and _dist(b, self.bases[size]) > NEAR_MM]
            if not loose:
                continue
            if self.ordered:
                top = max(at_base[size], key=lambda b: b.height, default=None)
                floor = RAINBOW[top.colour] if top is not None else -1
                if any(RAINBOW[b.colour] < floor for b in loose):
                    # a lower colour turned up after a higher one was stacked: take the stack's top off again
                    spot = _park_spot(blocks, expert, list(self.bases.values()))
                    if spot is not None:
                        return PickPlace(top, spot)
                wanted = sorted((b for b in loose if RAINBOW[b.colour] > floor), key=lambda b: RAINBOW[b.colour])
                if not wanted:
                    continue
                pick = wanted[0]
            else:
                pick = max(loose, key=lambda b: b.height)
            return PickPlace(pick, self.bases[size], yaw=0.0)
        return None


class RainbowLines:
    """line_them_up: per size a straight line along +x in rainbow order, on fixed slots."""

    def __init__(self, lines: dict):
        self.lines = lines  # size -> list of 6 slot (x, y) in rainbow order

    def next_move(self, blocks, expert):
        slots_all = [xy for slots in self.lines.values() for xy in slots]
        # take stacks apart first: blocks on others go to their slot (line blocks) or aside
        for b in sorted((b for b in blocks if b.level > 1), key=lambda b: -b.height):
            if b.size in self.lines:
                xy = self.lines[b.size][COLOURS.index(b.colour)]
                if not any(_dist(o, xy) < NEAR_MM for o in blocks):
                    return PickPlace(b, xy, yaw=0.0)
            spot = _park_spot(blocks, expert, slots_all)
            if spot is not None:
                return PickPlace(b, spot)
        for size, slots in self.lines.items():
            for colour, xy in zip(COLOURS, slots, strict=True):
                cands = [b for b in blocks if b.size == size and b.colour == colour]
                if not cands or any(_dist(b, xy) < NEAR_MM for b in cands):
                    continue
                b = max(cands, key=lambda b: b.height)
                return PickPlace(b, xy, yaw=0.0)
        return None


class Swap:
    """teach_and_repeat: swap the blocks at A and B through the intermediate spot C: A->C, B->A, C->B."""

    def __init__(self, goal: dict):
        a, b = goal["starts"]
        c = goal["via"]
        self.plan = [(a, c), (b, a), (c, b)]
        self.step = 0

    def next_move(self, blocks, expert):
        while self.step < len(self.plan):
            src, dst = self.plan[self.step]
            near = [b for b in blocks if _dist(b, src) < 25.0]
            if not near:  # moved already (or never there): go on with the next leg
                self.step += 1
                continue
            self.step += 1
            return PickPlace(max(near, key=lambda b: b.height), tuple(dst))
        return None


def strategy_for(task, episode):
    """The strategy of a task instance (rx200_learn.tasks) for one episode."""
    name = task.name
    if name in CLICK_TASKS:
        return ClickToGrab(episode.goal)
    if name == "pick_and_sort":
        from rx200_learn.tasks.pick_and_sort import ZONES

        return ZoneSort({size: ZONES[size] for size in ("small", "large")})
    if name == "pick_and_stack":
        return StackOnTags({s: task.tag_xy(s) for s in ("small", "large")})
    if name == "stack_them_high":
        return RainbowStacks({"large": (170.0, -60.0), "small": (-170.0, -60.0)}, tuple(task.sizes))
    if name == "to_the_sky":
        return RainbowStacks({"large": (150.0, -90.0)}, ("large",), ordered=False)  # clear of the start area
    if name == "line_them_up":
        lines = {"large": [(85.0 + 45.0 * i, -110.0) for i in range(6)],
                 "small": [(-310.0 + 36.0 * i, -110.0) for i in range(6)]}
        return RainbowLines({s: lines[s] for s in task.sizes})
    if name == "teach_and_repeat":
        return Swap(episode.goal)
    raise ValueError(f"no expert strategy for task {name!r}")

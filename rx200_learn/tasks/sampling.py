"""Seeded layout sampling shared by the tasks: level rules, reachable spots, colours, stacks, distractors.

Units mm and rad. Everything is drawn from the ``numpy.random.Generator`` passed in (same seed, same layout).
A block that a task needs to move starts where a straight-down grasp reaches it: 170..360 mm from the base
axis, |x| <= 330 mm, and ``rx200_learn.kinematics.inverse`` solvable at the block centre + 70 mm with pitch -pi/2.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rx200_learn.errors import UnreachableError
from rx200_learn.kinematics import inverse
from rx200_learn.sim.layout import BlockSpec, Layout, LayoutError, PlacedBlock
from rx200_learn.sim.params import COLOURS, DISTRACTORS, BlockCatalog
from rx200_learn.sim.world import SimConfig
from rx200_learn.tasks.base import LEVELS, TaskError
from rx200_learn.vision.board import BoardSpec

REACH_R = (170.0, 360.0)  # mm from the base axis where a top-down grasp works
REACH_X = 330.0  # mm, |x| limit of a top-down grasp
APPROACH_MM = 70.0  # mm: the reach check puts the tool point this far above the block centre
GAP_MM = 12.0  # mm: least clearance between the bounding circles of two starting blocks / stacks
EDGE_MM = 5.0  # mm: starting footprints stay this far inside the board edge
_TRIES = 400  # spot draws per item before restarting a layout
_RESTARTS = 40  # layout restarts before giving up


@dataclass(frozen=True)
class LevelRules:
    """What a level allows: mixed cube sizes, random yaw, initial stack height (1 = apart), distractor shapes,
    repeated colours (sorting / stacking tasks; rainbow tasks keep each colour once per size)."""

    level: int
    mixed_sizes: bool
    random_yaw: bool
    max_stack: int
    distractors: bool
    repeat_colours: bool


def level_rules(level: int) -> LevelRules:
    """The course's escalation: 1 large only, upright, apart; 2 mixed sizes; 3 random yaw and some two-high
    stacks; 4 distractors, three-high stacks, repeated colours."""
    if level not in LEVELS:
        raise TaskError(f"level must be one of {list(LEVELS)}, got {level!r}")
    return LevelRules(level, level >= 2, level >= 3, (1, 1, 2, 3)[level - 1], level >= 4, level >= 4)


@dataclass(frozen=True)
class Region:
    """Where starting blocks may lie: an x / y box (mm) intersected with the top-down reach annulus."""

    x: tuple[float, float] = (-REACH_X, REACH_X)
    y: tuple[float, float] = (-175.0, 475.0)

    def contains(self, x: float, y: float) -> bool:
        r = math.hypot(x, y)
        return (self.x[0] <= x <= self.x[1] and self.y[0] <= y <= self.y[1] and abs(x) <= REACH_X
                and REACH_R[0] <= r <= REACH_R[1])


FULL = Region()
FRONT = Region(y=(50.0, 475.0))  # the +y half, clear of the -y work area (sorting zones, tags 1 and 2)
FIELD = Region(x=(-200.0, 200.0), y=(50.0, 475.0))  # front centre: leaves the side corridors and -y free


def top_down_reachable(x: float, y: float, centre_z: float) -> bool:
    """True if a straight-down grasp reaches a block centred at (x, y, centre_z) mm (see the module doc)."""
    if abs(x) > REACH_X or not REACH_R[0] <= math.hypot(x, y) <= REACH_R[1]:
        return False
    try:
        inverse((x, y, centre_z + APPROACH_MM), pitch=-math.pi / 2)
    except UnreachableError:
        return False
    return True


def block_reachable(block: PlacedBlock, catalog: BlockCatalog | None = None) -> bool:
    return top_down_reachable(block.x, block.y, block.centre(catalog)[2])


def radius(spec: BlockSpec, catalog: BlockCatalog | None = None) -> float:
    """Bounding-circle radius of a block's footprint at any yaw, mm."""
    length, width, _ = spec.dimensions(catalog)
    return 0.5 * math.hypot(length, width)


def edge(size: str, catalog: BlockCatalog) -> float:
    return float(catalog.cube_edge[size])


def colours(rng: np.random.Generator, n: int, repeat: bool) -> list[str]:
    """n colour names: distinct (n <= 6) unless ``repeat``."""
    if repeat:
        return [COLOURS[i] for i in rng.integers(0, len(COLOURS), n)]
    if n > len(COLOURS):
        raise TaskError(f"{n} distinct colours asked for; there are {len(COLOURS)}")
    return [COLOURS[i] for i in rng.permutation(len(COLOURS))[:n]]


def cubes(rng: np.random.Generator, size: str, n: int, repeat: bool = False) -> list[BlockSpec]:
    return [BlockSpec("cube", size, c) for c in colours(rng, n, repeat)]


def distractors(rng: np.random.Generator, n: int, each: int = SimConfig.pool_each_distractor) -> list[BlockSpec]:
    """n distractor shapes of random kinds (at most ``each`` of a kind) and colours."""
    kinds = [k for k in DISTRACTORS for _ in range(each)]
    if n > len(kinds):
        raise TaskError(f"{n} distractors asked for; the pool holds {len(kinds)}")
    picked = [kinds[i] for i in rng.permutation(len(kinds))[:n]]
    return [BlockSpec(k, "large", c) for k, c in zip(picked, colours(rng, n, True), strict=True)]


def group_stacks(rng: np.random.Generator, specs: Sequence[BlockSpec], max_stack: int,
                 catalog: BlockCatalog) -> list[list[BlockSpec]]:
    """Split cubes into initial stacks (bottom to top, larger below): all apart for max_stack 1; otherwise
    one stack of max_stack (if there are enough cubes) and a random number of two-high ones."""
    order = [specs[i] for i in rng.permutation(len(specs))]
    groups: list[list[BlockSpec]] = []
    if max_stack >= 2 and len(order) >= 2:
        if max_stack >= 3 and len(order) >= 3:
            groups.append(order[:3])
            order = order[3:]
        for _ in range(int(rng.integers(0 if groups else 1, len(order) // 2 + 1))):
            groups.append(order[:2])
            order = order[2:]
    groups += [[s] for s in order]
    return [sorted(g, key=lambda s: -s.dimensions(catalog)[2]) for g in groups]


Spot = tuple[float, float, float]  # (x, y, radius) mm


def sample_spot(rng: np.random.Generator, r: float, region: Region, taken: Sequence[Spot], board: BoardSpec,
                ok: Callable[[float, float], bool] | None = None, gap: float = GAP_MM) -> tuple[float, float] | None:
    """A uniform spot (x, y) mm in ``region`` for a circle of radius r, clear of ``taken`` by ``gap`` and of
    the board edge, passing ``ok``; None after _TRIES draws."""
    x0, x1 = max(region.x[0], board.x_range[0]), min(region.x[1], board.x_range[1])
    y0, y1 = max(region.y[0], board.y_range[0]), min(region.y[1], board.y_range[1])
    for _ in range(_TRIES):
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        if not region.contains(x, y) or not board.contains(np.array(x), np.array(y), r + EDGE_MM):
            continue
        if any(math.hypot(x - tx, y - ty) < r + tr + gap for tx, ty, tr in taken):
            continue
        if ok is None or ok(x, y):
            return x, y
    return None


def tag_keep_out(board: BoardSpec) -> list[Spot]:
    """Circles (x, y, r) mm around every AprilTag, which starting blocks must not cover."""
    r = board.tags.size / math.sqrt(2)
    return [(float(x), float(y), r) for x, y in board.tags.positions]


def place_groups(rng: np.random.Generator, groups: Sequence[Sequence[BlockSpec]], region: Region,
                 board: BoardSpec, catalog: BlockCatalog, random_yaw: bool, taken: Sequence[Spot] = (),
                 reach: Sequence[bool] | None = None) -> list[list[PlacedBlock]]:
    """Place each group (a stack, bottom to top) at its own spot, clear of ``taken`` and the tags; groups
    flagged in ``reach`` (default: the cube groups) must be reachable top-down block by block. Raises TaskError
    if no layout is found."""
    reach = [all(s.is_cube for s in g) for g in groups] if reach is None else list(reach)
    for _ in range(_RESTARTS):
        spots, out = [*taken, *tag_keep_out(board)], []
        for g, need in zip(groups, reach, strict=True):
            r = max(radius(s, catalog) for s in g)
            yaw = _yaw(rng, g, random_yaw)

            def ok(x, y, g=g, yaw=yaw, need=need):
                return not need or all(block_reachable(b, catalog) for b in Layout.stack(g, x, y, yaw, catalog=catalog))

            xy = sample_spot(rng, r, region, spots, board, ok)
            if xy is None:
                break
            spots.append((*xy, r))
            out.append(Layout.stack(g, *xy, yaw, catalog=catalog))
        else:
            return out
    raise TaskError(f"could not place {len(groups)} block groups in region {region}; use fewer blocks")


def _yaw(rng: np.random.Generator, group: Sequence[BlockSpec], random_yaw: bool) -> float:
    if not random_yaw:
        return 0.0
    half = math.pi / 4 if all(s.is_cube for s in group) else math.pi  # cubes: 90-degree symmetry
    return float(rng.uniform(-half, half))


def n_distractors(rng: np.random.Generator, rules: LevelRules, low: int = 1, high: int = 3) -> int:
    return int(rng.integers(low, high + 1)) if rules.distractors else 0


def check_pool(layout: Layout, config: SimConfig | None = None) -> None:
    """Raise TaskError if the layout needs more bodies of a kind than the simulator's pool holds."""
    c = config or SimConfig()
    need = Counter(b.spec.size if b.spec.is_cube else b.spec.kind for b in layout.blocks)
    have = {"large": c.pool_large, "small": c.pool_small, **{k: c.pool_each_distractor for k in DISTRACTORS}}
    over = {k: (n, have[k]) for k, n in need.items() if n > have[k]}
    if over:
        raise TaskError(f"layout needs more blocks than the pool holds (needed, pool): {over}")


def finish(blocks: Sequence[PlacedBlock], board: BoardSpec, catalog: BlockCatalog) -> Layout:
    """The validated layout of ``blocks``, checked against the default pool."""
    layout = Layout.of(blocks)
    try:
        layout.validate(board, catalog)
    except LayoutError as e:  # a sampler bug, not a user error
        raise TaskError(f"sampled layout is invalid: {e}") from e
    check_pool(layout)
    return layout


def flatten(groups: Sequence[Sequence[PlacedBlock]]) -> list[PlacedBlock]:
    return [b for g in groups for b in g]


def tops(groups: Sequence[Sequence[PlacedBlock]]) -> list[int]:
    """Layout indices (after ``flatten``) of the top block of each group."""
    out, k = [], 0
    for g in groups:
        k += len(g)
        out.append(k - 1)
    return out


def clutter(rng: np.random.Generator, cube_specs: Sequence[BlockSpec], rules: LevelRules, region: Region,
            board: BoardSpec, catalog: BlockCatalog, taken: Sequence[Spot] = (), n_shapes: int | None = None
            ) -> list[PlacedBlock]:
    """The usual scene: cubes grouped into the level's initial stacks, then distractors, placed in ``region``
    (cubes reachable). Order: cube groups first, distractors last."""
    groups = group_stacks(rng, cube_specs, rules.max_stack, catalog)
    n = n_distractors(rng, rules) if n_shapes is None else n_shapes
    groups += [[s] for s in distractors(rng, n)]
    return flatten(place_groups(rng, groups, region, board, catalog, rules.random_yaw, taken))

"""Judging rules shared by the tasks (mm, rad): upright, resting on the board, stacks, rainbow order, and the
ideal WorldState of a layout (for samplers that must not start solved, and for tests)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rx200_learn.kinematics import default_model
from rx200_learn.sim.layout import Layout
from rx200_learn.sim.params import COLOURS, BlockCatalog
from rx200_learn.tasks.base import BlockObservation, WorldState

UPRIGHT_RAD = math.radians(10.0)  # tilt below this is upright
XY_TOL_MM = 15.0  # placement tolerance in xy
Z_TOL_MM = 5.0  # a block rests on a surface whose height is within this of its bottom face

RAINBOW = {c: i for i, c in enumerate(COLOURS)}  # red orange yellow green blue violet


def xy(b: BlockObservation) -> np.ndarray:
    return np.asarray(b.position[:2], float)


def xy_dist(b: BlockObservation, p) -> float:
    return float(np.linalg.norm(xy(b) - np.asarray(p, float)))


def upright(b: BlockObservation) -> bool:
    return b.tilt < UPRIGHT_RAD


def cubes_of(state: WorldState, size: str) -> list[BlockObservation]:
    return [b for b in state.blocks if b.is_cube and b.size == size]


def top(b: BlockObservation, catalog: BlockCatalog) -> float:
    """Height of a cube's top face, mm."""
    return float(b.position[2] + catalog.cube_edge[b.size] / 2)


def on_board(b: BlockObservation, catalog: BlockCatalog) -> bool:
    """Resting directly on the board (not on another block), upright."""
    return upright(b) and abs(b.bottom(catalog)) <= Z_TOL_MM


def stack_from(base: BlockObservation, blocks: Sequence[BlockObservation], catalog: BlockCatalog,
               centre=None, xy_tol: float = XY_TOL_MM) -> list[BlockObservation]:
    """``base`` and the cubes of ``blocks`` resting one on another above it, bottom to top: each upright, its
    bottom within Z_TOL_MM of the top below and its xy within ``xy_tol`` of ``centre`` (default: the base's)."""
    c = xy(base) if centre is None else np.asarray(centre, float)
    chain = [base]
    while True:
        t, used = top(chain[-1], catalog), {b.index for b in chain}
        nxt = [b for b in blocks if b.index not in used and upright(b) and abs(b.bottom(catalog) - t) <= Z_TOL_MM
               and float(np.linalg.norm(xy(b) - c)) <= xy_tol]
        if not nxt:
            return chain
        chain.append(nxt[0])


def stacks(blocks: Sequence[BlockObservation], catalog: BlockCatalog, centre=None, xy_tol: float = XY_TOL_MM
           ) -> list[list[BlockObservation]]:
    """Every stack of ``blocks`` standing on the board (with its base within ``xy_tol`` of ``centre`` if
    given), tallest first."""
    bases = [b for b in blocks if on_board(b, catalog)
             and (centre is None or xy_dist(b, centre) <= xy_tol)]
    out = [stack_from(b, blocks, catalog, centre, xy_tol) for b in bases]
    return sorted(out, key=len, reverse=True)


def rainbow_prefix(chain: Sequence[BlockObservation]) -> int:
    """Length of the longest prefix of ``chain`` whose colours follow the rainbow order strictly."""
    n = min(1, len(chain))
    while n < len(chain) and RAINBOW[chain[n].colour] > RAINBOW[chain[n - 1].colour]:
        n += 1
    return n


def longest_rainbow_run(colours: Sequence[str]) -> int:
    """Length of the longest subsequence in strict rainbow order, read either way."""
    idx = [RAINBOW[c] for c in colours]
    best = 0
    for seq in (idx, idx[::-1]):
        lis: list[int] = []  # patience sorting
        for v in seq:
            k = int(np.searchsorted(lis, v, side="left"))
            lis[k:k + 1] = [v]
        best = max(best, len(lis))
    return best


def describe(b: BlockObservation) -> str:
    name = f"{b.size} {b.colour} cube" if b.is_cube else f"{b.colour} {b.kind}"
    return f"block {b.index} ({name})"


def layout_state(layout: Layout, catalog: BlockCatalog | None = None) -> WorldState:
    """The ideal WorldState of a layout: every block at its start pose, at rest, gripper open."""
    obs = []
    for i, b in enumerate(layout.blocks):
        s = b.spec
        obs.append(BlockObservation(i, s.kind, s.size if s.is_cube else "", s.colour, np.array(b.centre(catalog)),
                                    b.yaw, 0.0, 0.0, True))
    return WorldState(tuple(obs), float(default_model().gripper.jaw_gap[1]), np.zeros(3))

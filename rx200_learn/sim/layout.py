"""Block layouts as data: what blocks there are and where they start (mm, rad), validated before use."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rx200_learn.errors import RX200Error
from rx200_learn.sim.params import COLOURS, DISTRACTORS, SIZES, BlockCatalog, default_block_catalog
from rx200_learn.vision.board import BoardSpec, load_board

KINDS = ("cube", *DISTRACTORS)
_CONTACT_TOL = 0.5  # mm: faces closer than this are touching, not interpenetrating


class LayoutError(RX200Error, ValueError):
    """A layout is invalid (off the board, interpenetrating, floating, or an unknown block)."""


@dataclass(frozen=True)
class BlockSpec:
    """What a block is: ``kind`` cube / arch / semicircle / cylinder, ``size`` large / small (cubes only) and
    ``colour`` (one of the six course colours)."""

    kind: str = "cube"
    size: str = "large"
    colour: str = "red"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise LayoutError(f"unknown block kind {self.kind!r}; expected one of {list(KINDS)}")
        if self.kind == "cube" and self.size not in SIZES:
            raise LayoutError(f"unknown cube size {self.size!r}; expected one of {list(SIZES)}")
        if self.colour not in COLOURS:
            raise LayoutError(f"unknown colour {self.colour!r}; expected one of {list(COLOURS)}")

    @property
    def is_cube(self) -> bool:
        return self.kind == "cube"

    def dimensions(self, catalog: BlockCatalog | None = None) -> tuple[float, float, float]:
        """Bounding box (length along the block's x, width along its y, height) in mm."""
        cat = catalog or default_block_catalog()
        if self.kind == "cube":
            e = cat.cube_edge[self.size]
            return e, e, e
        d = cat.distractors[self.kind]
        if self.kind == "arch":
            return d["length"], d["width"], d["height"]
        if self.kind == "semicircle":
            return 2 * d["radius"], d["width"], d["radius"]
        return 2 * d["radius"], 2 * d["radius"], d["height"]


@dataclass(frozen=True)
class PlacedBlock:
    """A block and its start pose: centre of its footprint (x, y) mm, bottom face height z mm above the
    board, and yaw rad about +z."""

    spec: BlockSpec
    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0

    def footprint(self, catalog: BlockCatalog | None = None) -> np.ndarray:
        """(4, 2) corners of the footprint, mm."""
        length, width, _ = self.spec.dimensions(catalog)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
        return local @ np.array([[c, s], [-s, c]]) + [self.x, self.y]

    def top(self, catalog: BlockCatalog | None = None) -> float:
        return self.z + self.spec.dimensions(catalog)[2]

    def centre(self, catalog: BlockCatalog | None = None) -> tuple[float, float, float]:
        """Centre of the bounding box, mm."""
        return self.x, self.y, self.z + self.spec.dimensions(catalog)[2] / 2


def _overlap_2d(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Separating-axis test of two convex quads; True if they overlap by more than tol (mm)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            n = np.array([-edge[1], edge[0]]) / np.hypot(*edge)
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() + tol or pb.max() <= pa.min() + tol:
                return False
    return True


def _inside(poly: np.ndarray, point: Sequence[float]) -> bool:
    for i in range(4):
        e = poly[(i + 1) % 4] - poly[i]
        if e[0] * (point[1] - poly[i][1]) - e[1] * (point[0] - poly[i][0]) < -1e-9:
            return False
    return True


@dataclass(frozen=True)
class Layout:
    """The blocks of one episode. Build with the constructor or ``Layout.of(...)``; ``validate`` checks it."""

    blocks: tuple[PlacedBlock, ...] = field(default_factory=tuple)

    @staticmethod
    def of(blocks: Iterable[PlacedBlock]) -> Layout:
        return Layout(tuple(blocks))

    @staticmethod
    def stack(specs: Sequence[BlockSpec], x: float, y: float, yaw: float = 0.0, z: float = 0.0,
              catalog: BlockCatalog | None = None) -> list[PlacedBlock]:
        """Blocks stacked bottom to top, centred on (x, y) mm, each resting on the one below."""
        out = []
        for spec in specs:
            out.append(PlacedBlock(spec, x, y, z, yaw))
            z += spec.dimensions(catalog)[2]
        return out

    def validate(self, board: BoardSpec | None = None, catalog: BlockCatalog | None = None,
                 edge_margin: float = 0.0) -> Layout:
        """Raise LayoutError unless every block lies on the board, none interpenetrate and every raised block
        rests on one below it. Returns self."""
        board = board or load_board()
        fps = [b.footprint(catalog) for b in self.blocks]
        for i, (b, fp) in enumerate(zip(self.blocks, fps, strict=True)):
            if not all(np.isfinite([b.x, b.y, b.z, b.yaw])):
                raise LayoutError(f"block {i} ({b.spec.colour} {b.spec.kind}): pose must be finite")
            if b.z < -_CONTACT_TOL:
                raise LayoutError(f"block {i}: bottom z={b.z:.1f} mm is below the board surface")
            if not np.all(board.contains(fp[:, 0], fp[:, 1], edge_margin)):
                raise LayoutError(
                    f"block {i} ({b.spec.colour} {b.spec.kind}) at ({b.x:.1f}, {b.y:.1f}) mm is not fully on the "
                    f"board x {board.x_range}, y {board.y_range}")
        for i in range(len(self.blocks)):
            for j in range(i + 1, len(self.blocks)):
                a, b = self.blocks[i], self.blocks[j]
                z_overlap = min(a.top(catalog), b.top(catalog)) - max(a.z, b.z)
                if z_overlap > _CONTACT_TOL and _overlap_2d(fps[i], fps[j], _CONTACT_TOL):
                    raise LayoutError(
                        f"blocks {i} and {j} interpenetrate (at ({a.x:.1f}, {a.y:.1f}) and ({b.x:.1f}, {b.y:.1f}) mm)")
        for i, b in enumerate(self.blocks):
            if b.z <= _CONTACT_TOL:
                continue
            supported = any(
                abs(o.top(catalog) - b.z) <= _CONTACT_TOL and _inside(fps[k], (b.x, b.y))
                for k, o in enumerate(self.blocks) if k != i)
            if not supported:
                raise LayoutError(f"block {i} at z={b.z:.1f} mm does not rest on another block's top face")
        return self

"""The workspace board and its AprilTags, read from ``rx200_learn/configs/scene/board.yaml`` (mm)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping

TAG_FAMILIES = ("tagStandard41h12", "tag36h11")


@dataclass(frozen=True)
class TagLayout:
    """AprilTags lying on the board: family, detection-border edge (mm), ids and centres (x, y) in mm."""

    family: str
    size: float
    ids: tuple[int, ...]
    positions: tuple[tuple[float, float], ...]

    def centre(self, tag_id: int) -> tuple[float, float, float]:
        """World centre (x, y, 0) of a tag, mm."""
        return (*self.positions[self.ids.index(tag_id)], 0.0)

    def corners(self, tag_id: int) -> np.ndarray:
        """(4, 3) world corners of the detection border, mm, in the order bottom-left, bottom-right,
        top-right, top-left as seen from above with +y up (the order pupil-apriltags reports for an
        upright tag)."""
        x, y, _ = self.centre(tag_id)
        h = self.size / 2
        return np.array([[x - h, y - h, 0], [x + h, y - h, 0], [x + h, y + h, 0], [x - h, y + h, 0]], float)


@dataclass(frozen=True)
class BoardSpec:
    """The board: extents (mm), thickness below z = 0, grid, colours (RGB in [0, 1]) and its tags."""

    x_range: tuple[float, float]
    y_range: tuple[float, float]
    thickness: float
    grid_spacing: float
    grid_line_width: float
    colour: tuple[float, float, float]
    grid_colour: tuple[float, float, float]
    tags: TagLayout

    @property
    def size(self) -> tuple[float, float]:
        return self.x_range[1] - self.x_range[0], self.y_range[1] - self.y_range[0]

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x_range[0] + self.x_range[1]) / 2, (self.y_range[0] + self.y_range[1]) / 2

    def contains(self, x, y, margin: float = 0.0):
        """True where (x, y) mm lies on the board at least ``margin`` mm inside its edge."""
        return ((x >= self.x_range[0] + margin) & (x <= self.x_range[1] - margin)
                & (y >= self.y_range[0] + margin) & (y <= self.y_range[1] - margin))


def parse_board(data: dict, path: str | Path = "<memory>", family: str | None = None) -> BoardSpec:
    r = ConfigReader(path, data)
    r.keys_exactly(("board", "tags"))
    b = r.section("board")
    b.keys_exactly(("x_range", "y_range", "thickness", "grid_spacing", "grid_line_width", "colour", "grid_colour"))

    def rng(key):
        a = b.array(key, (2,))
        if not a[0] < a[1]:
            raise b.error(key, "[min, max] with min < max", a.tolist())
        return float(a[0]), float(a[1])

    def rgb(key):
        a = b.array(key, (3,))
        if np.any(a < 0) or np.any(a > 1):
            raise b.error(key, "an RGB triple in [0, 1]", a.tolist())
        return tuple(float(v) for v in a)

    t = r.section("tags")
    t.keys_exactly(("family", "size", "ids", "positions"))
    fam = family or t.string("family")
    if fam not in TAG_FAMILIES:
        raise t.error("family", f"one of {list(TAG_FAMILIES)}", fam)
    ids_raw = t.raw("ids")
    if not isinstance(ids_raw, list) or not ids_raw or not all(isinstance(i, int) and i >= 0 for i in ids_raw):
        raise t.error("ids", "a non-empty list of non-negative integers", ids_raw)
    if len(set(ids_raw)) != len(ids_raw):
        raise t.error("ids", "distinct ids", ids_raw)
    pos = t.array("positions", (len(ids_raw), 2))
    board = BoardSpec(
        x_range=rng("x_range"), y_range=rng("y_range"), thickness=b.number("thickness", positive=True),
        grid_spacing=b.number("grid_spacing", positive=True),
        grid_line_width=b.number("grid_line_width", positive=True), colour=rgb("colour"),
        grid_colour=rgb("grid_colour"),
        tags=TagLayout(fam, t.number("size", positive=True), tuple(ids_raw), tuple(map(tuple, pos.tolist()))),
    )
    h = board.tags.size / 2
    for tid, (x, y) in zip(board.tags.ids, board.tags.positions, strict=True):
        if not board.contains(np.array(x), np.array(y), margin=h):
            raise t.error("positions", f"tag {tid} fully on the board", [x, y])
    return board


def load_board(path: str | Path | None = None, family: str | None = None) -> BoardSpec:
    """Load a board file (default rx200_learn/configs/scene/board.yaml); ``family`` overrides the tag family."""
    if path is None:
        return _default_board(family)
    return parse_board(load_yaml_mapping(path), path, family)


@lru_cache(maxsize=4)
def _default_board(family: str | None) -> BoardSpec:
    path = config_path("scene/board.yaml")
    return parse_board(load_yaml_mapping(path), path, family)

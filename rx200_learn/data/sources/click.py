"""Click source: pick/place targets given as pixels of the dataset camera image (the paper's click-to-grab).

Each click pair (u1, v1, u2, v2) means "the block under (u1, v1) goes to the board point under (u2, v2)". Pixels
are mapped to the 1280x720 colour stream through the image intrinsics, then to the world by the expert's
calibrated camera and depth (``CameraPerception.pixel_to_board``); the scripted expert's grasp and place
motions do the rest, so the actions have the expert's format. Modes: ``prompt`` (type the pixels of each move;
the current frame is saved to a PNG to read them from), ``goal`` (the click_to_grab task's own clicks), ``list``
(the same moves every episode).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rx200_learn.data.sources.base import Source, SourceConfig, require_sim
from rx200_learn.errors import ConfigError

MODES = ("prompt", "goal", "list")
NEAR_MM = 15.0  # a block this close to the place point is there
RETRY_MM = 20.0  # a block still this close to where it was picked from was missed: try again


def to_colour_pixel(uv, image, colour) -> np.ndarray:
    """A pixel (u, v) of an image with intrinsics ``image`` -> the same ray's pixel in the colour stream."""
    u, v = float(uv[0]), float(uv[1])
    return np.array([(u - image.cx) * colour.fx / image.fx + colour.cx,
                     (v - image.cy) * colour.fy / image.fy + colour.cy])


class ClickMoves:
    """Expert strategy over click pairs in colour-stream pixels: one pick/place per pair, retried while the block
    is still where it was picked from. ``next_pair(expert)`` gives the next pair or None (episode done)."""

    def __init__(self, next_pair: Callable):
        self.next_pair = next_pair
        self.pair = None
        self.target: tuple[float, float] | None = None
        self.picked_xy: tuple[float, float] | None = None

    def next_move(self, blocks, expert):
        from scripted_experts.expert import PickPlace

        while True:
            if self.pair is None:
                self.pair = self.next_pair(expert)
                if self.pair is None:
                    return None
                p = expert.perception.pixel_to_board(self.pair[1], expert.last_depth)
                self.target, self.picked_xy = (float(p[0]), float(p[1])), None
            if not blocks:
                return None
            if self.picked_xy is not None:  # a move was made for this pair: done unless the block is still there
                there = [b for b in blocks if math.dist(b.position[:2], self.target) < NEAR_MM]
                left = [b for b in blocks if math.dist(b.position[:2], self.picked_xy) < RETRY_MM]
                if there or not left:
                    self.pair = None
                    continue
                best = min(left, key=lambda b: math.dist(b.position[:2], self.picked_xy))
            else:
                best = min(blocks, key=lambda b: float(np.hypot(*(np.asarray(b.pixel) - self.pair[0]))))
            self.picked_xy = (float(best.position[0]), float(best.position[1]))
            return PickPlace(best, self.target)


class ClickSource(Source):
    """Clicks in the dataset camera image's pixels (``prompt``, ``list``) or the task's own (``goal``)."""

    def __init__(self, mode: str, clicks: list[list[float]], frame_path: str = "outputs/click_frame.png",
                 read_line: Callable[[], str] | None = None, out=None):
        if mode not in MODES:
            raise ConfigError(f"click mode must be one of {list(MODES)}, got {mode!r}")
        for c in clicks:
            if len(c) != 4:
                raise ConfigError(f"each click must be [u1, v1, u2, v2] (pixels), got {c!r}")
        self.mode, self.clicks, self.frame_path = mode, clicks, Path(frame_path)
        self.read_line = read_line or sys.stdin.readline
        self.out = out or sys.stderr
        self.name = f"click_{mode}"

    def policy(self, backend, seed, index):
        from scripted_experts.expert import ExpertConfig, ScriptedExpert
        from scripted_experts.perception import CameraPerception, SimCamera

        require_sim("click", backend)
        u = backend.unwrapped
        world = u.world
        image, colour = world.observation_intrinsics(), world.camera.intrinsics
        if self.mode == "goal":
            g = u.episode.goal
            if "p1" not in g or "p2" not in g:
                raise ConfigError(f"--source.mode=goal needs a task with clicks (click_to_grab), not {u.task.name}")
            pairs = iter([(np.asarray(g["p1"], float), np.asarray(g["p2"], float))])
            next_pair = lambda expert: next(pairs, None)  # noqa: E731
        elif self.mode == "list":
            pairs = iter([(to_colour_pixel(c[:2], image, colour), to_colour_pixel(c[2:], image, colour))
                          for c in self.clicks])
            next_pair = lambda expert: next(pairs, None)  # noqa: E731
        else:
            next_pair = lambda expert: self._prompt(world.render_observation(), image, colour)  # noqa: E731
        perception = CameraPerception(SimCamera(world), world.board)
        cfg = ExpertConfig(control_hz=float(u.control_hz))
        return ScriptedExpert(ClickMoves(next_pair), perception, cfg, world.robot)

    def _prompt(self, frame: np.ndarray, image, colour):
        import cv2

        self.frame_path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(self.frame_path), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        print(f"\nframe {image.width}x{image.height} in {self.frame_path}: type 'u1 v1 u2 v2' (pick pixel, place "
              f"pixel), or an empty line to end the episode", file=self.out, flush=True)
        while True:
            line = self.read_line().strip()
            if not line:
                return None
            try:
                u1, v1, u2, v2 = (float(x) for x in line.replace(",", " ").split())
                return to_colour_pixel((u1, v1), image, colour), to_colour_pixel((u2, v2), image, colour)
            except ValueError:
                print("four numbers please: u1 v1 u2 v2", file=self.out, flush=True)


@SourceConfig.register_subclass("click")
@dataclass
class ClickSourceConfig(SourceConfig):
    mode: str = "prompt"  # prompt: type "u1 v1 u2 v2" per move; goal: the task's own clicks (click_to_grab); list
    clicks: list[list[float]] = field(default_factory=list)  # list mode: [[u1, v1, u2, v2], ...] per move
    frame_path: str = "outputs/click_frame.png"  # prompt mode: the current camera frame, to read pixels from

    def check(self, backend_type: str) -> None:
        if backend_type != "sim":
            raise ConfigError("--source.type=click uses the expert's motions in the simulator; use --backend=sim")
        if self.mode not in MODES:
            raise ConfigError(f"--source.mode must be one of {list(MODES)}, got {self.mode!r}")
        if self.mode == "list" and not self.clicks:
            raise ConfigError("--source.mode=list needs --source.clicks='[[u1,v1,u2,v2],...]' (pixels)")

    def build(self):
        return ClickSource(self.mode, [list(map(float, c)) for c in self.clicks], self.frame_path)

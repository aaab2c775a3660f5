"""What the expert sees: camera frames turned into Block records, through the calibration and the detector.

``CameraPerception`` is the real path (calibrate once from the AprilTags, then detect on every look).
``OraclePerception`` reads the simulator's true poses and exists only for ablations.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.calibration import Calibration, calibrate
from rx200_learn.vision.camera import CameraModel, Intrinsics
from rx200_learn.vision.detection import Block, detect_blocks
from rx200_learn.vision.reconstruction import pixel_to_world


class Camera(Protocol):
    """An RGB-D camera: colour (H, W, 3) uint8 and aligned depth (H, W) uint16 mm, at its intrinsics' size;
    ``distortion``: the colour lens's (k1, k2, p1, p2, k3), or None for a rectified stream."""

    intrinsics: Intrinsics
    distortion: np.ndarray | None

    def colour(self) -> np.ndarray: ...

    def depth(self) -> np.ndarray: ...


class SimCamera:
    """The simulator's overhead colour + depth stream as a Camera (what a RealSense would give)."""

    def __init__(self, world):
        self._world = world
        self.intrinsics, self.distortion = world.camera.intrinsics, None
        if world.config.realism:  # a distorted lens: K and distortion from a checkerboard, as the env's perception
            from rx200_learn.envs.rx200_env import checkerboard_intrinsics

            self.intrinsics, self.distortion = checkerboard_intrinsics(world.realism)

    def colour(self) -> np.ndarray:
        return self._world.render_rgb()

    def depth(self) -> np.ndarray:
        return self._world.render_depth()


class CameraPerception:
    """Calibrate from the tags on the first look, then detect blocks in each RGB-D frame."""

    oracle = False

    def __init__(self, camera: Camera, board: BoardSpec):
        self.camera_source, self.board = camera, board
        self.calibration: Calibration | None = None

    @property
    def camera(self) -> CameraModel:
        if self.calibration is None:
            source = self.camera_source
            self.calibration = calibrate(source.colour(), self.board, source.intrinsics,
                                         getattr(source, "distortion", None))
        return self.calibration.camera

    def look(self) -> tuple[list[Block], np.ndarray]:
        """(blocks, depth frame) of one look at the board."""
        cam = self.camera
        rgb, depth = self.camera_source.colour(), self.camera_source.depth()
        return detect_blocks(rgb, depth, cam, self.board).blocks, depth

    def surface_height(self, depth: np.ndarray, x: float, y: float, guess: float = 0.0) -> float:
        """Height (mm) of whatever is at (x, y) on the board, from the depth image (the paper's trick for stacks)."""
        cam = self.camera
        z = guess
        for _ in range(8):  # a tall stack seen obliquely: the ray through (x, y, z) meets its side first
            uv, _ = cam.project(np.array([[x, y, z]]))
            p = pixel_to_world(uv, depth, cam, window=7)[0]
            if not np.all(np.isfinite(p)):
                return guess
            done = abs(float(p[2]) - z) < 0.5
            z = float(p[2])
            if done:
                break
        return max(z, 0.0)

    def pixel_to_board(self, uv, depth: np.ndarray) -> np.ndarray:
        """World point (3,) mm under an image pixel of the colour stream."""
        return pixel_to_world(np.atleast_2d(uv), depth, self.camera, window=7)[0]


class OraclePerception:
    """Ground-truth perception (ablations only): true block poses from the simulator."""

    oracle = True

    def __init__(self, world, board: BoardSpec):
        self._world, self.board = world, board

    @property
    def camera(self) -> CameraModel:
        return self._world.camera_model()

    def look(self) -> tuple[list[Block], np.ndarray]:
        out = []
        for s in self._world.block_states():
            spec = s.block.spec
            if not spec.is_cube or s.tilt > math.radians(20):
                continue
            edge = self._world.catalog.cube_edge[spec.size]
            top = (float(s.position[0]), float(s.position[1]), float(s.position[2] + edge / 2))
            uv, _ = self.camera.project(np.array([top]))
            yaw = (s.yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
            out.append(Block(spec.colour, spec.size, top, yaw, top[2], max(1, round(top[2] / edge)), edge,
                             (float(uv[0, 0]), float(uv[0, 1])), 1.0))
        return out, self._world.render_depth(noise=False)

    def surface_height(self, depth: np.ndarray, x: float, y: float, guess: float = 0.0) -> float:
        tops = [0.0]
        for s in self._world.block_states():
            if math.hypot(s.position[0] - x, s.position[1] - y) < 20:
                h = s.block.spec.dimensions(self._world.catalog)[2]
                tops.append(float(s.position[2] + h / 2))
        return max(tops)

    def pixel_to_board(self, uv, depth: np.ndarray) -> np.ndarray:
        return pixel_to_world(np.atleast_2d(uv), depth, self.camera, window=1)[0]

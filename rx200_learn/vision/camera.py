"""Pinhole camera model (OpenCV conventions: +z optical axis, +x right, +y down the image), mm and pixels."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping


@dataclass(frozen=True)
class Intrinsics:
    """K of a width x height image (pixels). Distortion is not modelled here (the L515 colour stream is
    rectified)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera rendered at another resolution of the same aspect ratio (pixel centres kept:
        c' = (c + 0.5) * s - 0.5)."""
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 1e-3 * max(sx, sy):
            raise ValueError(
                f"{width}x{height} does not keep the camera's {self.width}x{self.height} aspect ratio; "
                f"use e.g. {width}x{round(self.height * sx)}")
        return Intrinsics(width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                          (self.cy + 0.5) * sy - 0.5)

    def centre_cropped(self, width: int, height: int) -> tuple[Intrinsics, int, int, int, int]:
        """The camera rendered at the smallest size of its own aspect with at least ``height`` rows (``height``
        itself where the aspect allows, e.g. 427x240 for 320x240 from 16:9) and centre-cropped to width x height.
        Returns (intrinsics of the crop, render width, render height, first column, first row kept); cx and cy
        move by the columns and rows cut."""
        for render_h in range(height, height + self.height):
            render_w = round(self.width * render_h / self.height)
            try:
                full = self.scaled(render_w, render_h)
                break
            except ValueError:
                continue
        if width > render_w:
            raise ValueError(f"{width}x{height}: a centre crop needs width <= {render_w} (the camera's "
                             f"{self.width}x{self.height} aspect at {height} rows)")
        x0, y0 = (render_w - width) // 2, (render_h - height) // 2
        crop = replace(full, width=width, height=height, cx=full.cx - x0, cy=full.cy - y0)
        return crop, render_w, render_h, x0, y0


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics plus the world -> camera transform (4, 4), mm."""

    intrinsics: Intrinsics
    world_to_camera: np.ndarray

    @cached_property
    def camera_to_world(self) -> np.ndarray:
        """Inverse of world_to_camera (computed once: it sits on the reconstruction path)."""
        return np.linalg.inv(self.world_to_camera)

    @property
    def position(self) -> np.ndarray:
        """Optical centre in the world, mm."""
        return self.camera_to_world[:3, 3]

    def at_resolution(self, width: int, height: int) -> CameraModel:
        return replace(self, intrinsics=self.intrinsics.scaled(width, height))

    def project(self, points_world) -> tuple[np.ndarray, np.ndarray]:
        """World points (..., 3) mm -> (pixels (..., 2), depth along the optical axis (...,) mm)."""
        p = np.asarray(points_world, float)
        pc = p @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]
        z = pc[..., 2]
        k = self.intrinsics
        uv = np.stack([k.fx * pc[..., 0] / z + k.cx, k.fy * pc[..., 1] / z + k.cy], -1)
        return uv, z

    def backproject(self, uv, depth) -> np.ndarray:
        """Pixels (..., 2) with depth along the optical axis (...,) mm -> world points (..., 3) mm."""
        uv = np.asarray(uv, float)
        z = np.asarray(depth, float)
        k = self.intrinsics
        pc = np.stack([(uv[..., 0] - k.cx) / k.fx * z, (uv[..., 1] - k.cy) / k.fy * z, z], -1)
        T = self.camera_to_world
        return pc @ T[:3, :3].T + T[:3, 3]


def orthonormalise(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (SVD)."""
    u, _, vt = np.linalg.svd(R)
    out = u @ vt
    if np.linalg.det(out) < 0:
        u[:, -1] *= -1
        out = u @ vt
    return out


def parse_camera(data: dict, path: str | Path = "<memory>") -> CameraModel:
    r = ConfigReader(path, data)
    c = r.section("colour")
    c.keys_exactly(("width", "height", "fx", "fy", "cx", "cy"))
    w, h = int(c.number("width", positive=True)), int(c.number("height", positive=True))
    intr = Intrinsics(w, h, c.number("fx", positive=True), c.number("fy", positive=True), c.number("cx"),
                      c.number("cy"))
    H = r.array("world_to_camera", (4, 4))
    if not np.allclose(H[3], [0, 0, 0, 1]):
        raise r.error("world_to_camera", "a homogeneous transform (last row 0 0 0 1)", H[3].tolist())
    R = H[:3, :3]
    if np.max(np.abs(R @ R.T - np.eye(3))) > 5e-3 or np.linalg.det(R) < 0:
        raise r.error("world_to_camera", "a rotation (orthonormal to 5e-3, det +1) in the top-left 3x3")
    H = H.copy()
    H[:3, :3] = orthonormalise(R)
    H.setflags(write=False)
    return CameraModel(intr, H)


def load_camera(path: str | Path | None = None) -> CameraModel:
    """The overhead colour camera from rx200_learn/configs/scene/camera.yaml (or another file)."""
    if path is None:
        return _default_camera()
    return parse_camera(load_yaml_mapping(path), path)


@lru_cache(maxsize=1)
def _default_camera() -> CameraModel:
    path = config_path("scene/camera.yaml")
    return parse_camera(load_yaml_mapping(path), path)

"""Pinhole camera model (OpenCV conventions: +z optical axis, +x right, +y down the image), mm and pixels."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property, lru_cache
from pathlib import Path

import numpy as np

from rx200_learn.configio import ConfigReader, config_path, load_yaml_mapping


@dataclass(frozen=True)
class Intrinsics:
    """K of a width x height image (pixels). The lens distortion, when there is one, is ``CameraModel``'s."""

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


NO_DISTORTION = (0.0, 0.0, 0.0, 0.0, 0.0)


def apply_distortion(xy: np.ndarray, distortion) -> np.ndarray:
    """Normalised pinhole coordinates (..., 2) -> distorted normalised coordinates (OpenCV's k1, k2, p1, p2, k3)."""
    k1, k2, p1, p2, k3 = (float(v) for v in distortion)
    xy = np.asarray(xy, float)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], -1)


def undistort_normalised(xy_d, distortion, iterations: int = 20) -> np.ndarray:
    """Inverse of ``apply_distortion`` by fixed-point iteration (as OpenCV's undistortPoints)."""
    xy_d = np.asarray(xy_d, float)
    k1, k2, p1, p2, k3 = (float(v) for v in distortion)
    x, y = xy_d[..., 0].copy(), xy_d[..., 1].copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xy_d[..., 0] - dx) / radial
        y = (xy_d[..., 1] - dy) / radial
    return np.stack([x, y], -1)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics plus the world -> camera transform (4, 4), mm, and the lens distortion (OpenCV's k1, k2, p1, p2,
    k3 on normalised coordinates, so the same at every resolution; zeros: a pinhole / rectified stream)."""

    intrinsics: Intrinsics
    world_to_camera: np.ndarray
    distortion: tuple[float, ...] = NO_DISTORTION

    def __post_init__(self):
        d = tuple(float(v) for v in np.asarray(self.distortion, float).ravel())
        if len(d) != 5 or not all(np.isfinite(d)):
            raise ValueError(f"distortion must be 5 finite coefficients (k1, k2, p1, p2, k3), got "
                             f"{self.distortion!r}")
        object.__setattr__(self, "distortion", d)

    @property
    def has_distortion(self) -> bool:
        return any(v != 0.0 for v in self.distortion)

    def normalised(self, uv) -> np.ndarray:
        """Image pixels (..., 2) -> undistorted normalised coordinates (x / z, y / z) in the camera frame."""
        uv = np.asarray(uv, float)
        k = self.intrinsics
        xy = np.stack([(uv[..., 0] - k.cx) / k.fx, (uv[..., 1] - k.cy) / k.fy], -1)
        return undistort_normalised(xy, self.distortion) if self.has_distortion else xy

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
        if not self.has_distortion:
            uv = np.stack([k.fx * pc[..., 0] / z + k.cx, k.fy * pc[..., 1] / z + k.cy], -1)
            return uv, z
        xy = apply_distortion(np.stack([pc[..., 0] / z, pc[..., 1] / z], -1), self.distortion)
        return np.stack([k.fx * xy[..., 0] + k.cx, k.fy * xy[..., 1] + k.cy], -1), z

    def backproject(self, uv, depth) -> np.ndarray:
        """Pixels (..., 2) with depth along the optical axis (...,) mm -> world points (..., 3) mm (pixels
        undistorted first where the camera has a distortion)."""
        uv = np.asarray(uv, float)
        z = np.asarray(depth, float)
        k = self.intrinsics
        if self.has_distortion:
            xy = self.normalised(uv)
            pc = np.stack([xy[..., 0] * z, xy[..., 1] * z, z], -1)
        else:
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

"""Workspace reconstruction: pixel + depth -> world and world -> pixel (the paper's Section II-A2), mm."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rx200_learn.vision.camera import CameraModel


def window_depth(depth: np.ndarray, uv, window: int = 5) -> np.ndarray:
    """Median of the valid (non-zero) depths (mm) in a window x window patch around each pixel (N, 2);
    NaN where the patch has no valid depth. Rounds pixel coordinates to the nearest pixel."""
    uv = np.atleast_2d(np.asarray(uv, float))
    h, w = depth.shape
    r = window // 2
    out = np.full(len(uv), np.nan)
    for i, (u, v) in enumerate(np.rint(uv).astype(int)):
        patch = depth[max(v - r, 0):min(v + r + 1, h), max(u - r, 0):min(u + r + 1, w)]
        vals = patch[patch > 0]
        if vals.size:
            out[i] = float(np.median(vals))
    return out


def pixel_to_world(uv, depth: np.ndarray, camera: CameraModel, window: int = 5) -> np.ndarray:
    """World points (N, 3) mm for pixels (N, 2) of an aligned depth image (uint16 mm); NaN rows where the
    depth is missing. ``window`` > 1 takes the median depth of the patch (robust to noise and dropouts)."""
    uv = np.atleast_2d(np.asarray(uv, float))
    if window > 1:
        z = window_depth(depth, uv, window)
    else:
        iu = np.clip(np.rint(uv).astype(int), 0, [depth.shape[1] - 1, depth.shape[0] - 1])
        z = depth[iu[:, 1], iu[:, 0]].astype(float)
        z[z <= 0] = np.nan
    return camera.backproject(uv, z)


def world_to_pixel(points, camera: CameraModel) -> np.ndarray:
    """Pixels (N, 2) of world points (N, 3) mm; NaN for points behind the camera."""
    uv, z = camera.project(np.atleast_2d(np.asarray(points, float)))
    uv[z <= 0] = np.nan
    return uv


@dataclass(frozen=True)
class HeightMap:
    """The highest surface (mm above the board) seen in each ``cell`` mm square of a grid over the board, from one
    depth frame: what stands where, distractors and unknown objects included. Cell (i, j) covers
    x in [x0 + j cell, x0 + (j+1) cell), y in [y0 + i cell, ...); 0 where only the board (or nothing) was seen."""

    heights: np.ndarray  # (ny, nx) mm
    x0: float
    y0: float
    cell: float

    @classmethod
    def from_depth(cls, depth: np.ndarray, camera: CameraModel, x_range, y_range, cell: float = 5.0,
                   stride: int = 2) -> HeightMap:
        """Back-project every ``stride``-th pixel of an aligned depth image (uint16 mm) and keep each cell's
        highest point."""
        h, w = depth.shape
        v, u = np.mgrid[0:h:stride, 0:w:stride]
        z = depth[v, u].astype(float)
        ok = z > 0
        p = camera.backproject(np.stack([u[ok], v[ok]], -1).astype(float), z[ok])
        nx = int(math.ceil((x_range[1] - x_range[0]) / cell))
        ny = int(math.ceil((y_range[1] - y_range[0]) / cell))
        j = np.floor((p[:, 0] - x_range[0]) / cell).astype(int)
        i = np.floor((p[:, 1] - y_range[0]) / cell).astype(int)
        keep = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        heights = np.zeros((ny, nx))
        np.maximum.at(heights, (i[keep], j[keep]), np.maximum(p[keep, 2], 0.0))
        return cls(heights, float(x_range[0]), float(y_range[0]), float(cell))

    def _centres(self) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self.heights.shape
        return (self.x0 + (np.arange(nx) + 0.5) * self.cell, self.y0 + (np.arange(ny) + 0.5) * self.cell)

    def cleared(self, x_range, y_range) -> HeightMap:
        """A copy with the cells of a box (mm) set to 0 (e.g. where the arm itself stands in the frame)."""
        xs, ys = self._centres()
        hz = self.heights.copy()
        hz[np.ix_((ys >= y_range[0]) & (ys <= y_range[1]), (xs >= x_range[0]) & (xs <= x_range[1]))] = 0.0
        return HeightMap(hz, self.x0, self.y0, self.cell)

    def nearest(self, x: float, y: float, radius: float, threshold: float = 6.0, exclude=None) -> float:
        """Distance (mm) from (x, y) to the nearest cell higher than ``threshold`` mm, at most ``radius``
        (returned when none is that close). ``exclude`` = (x, y, r): ignore cells within r mm of that point
        (the block being handled)."""
        xs, ys = self._centres()
        sel_x = np.abs(xs - x) <= radius + self.cell
        sel_y = np.abs(ys - y) <= radius + self.cell
        if not sel_x.any() or not sel_y.any():
            return float(radius)
        gx, gy = np.meshgrid(xs[sel_x], ys[sel_y])
        high = self.heights[np.ix_(sel_y, sel_x)] > threshold
        if exclude is not None:
            high &= np.hypot(gx - exclude[0], gy - exclude[1]) > exclude[2]
        if not high.any():
            return float(radius)
        return float(min(radius, np.min(np.hypot(gx[high] - x, gy[high] - y))))

    def max_in_disc(self, x: float, y: float, radius: float) -> float:
        """Highest surface (mm) within ``radius`` mm of (x, y); 0 outside the map."""
        xs, ys = self._centres()
        gx, gy = np.meshgrid(xs, ys)
        inside = np.hypot(gx - x, gy - y) <= radius
        return float(self.heights[inside].max()) if inside.any() else 0.0

    def dilated(self, radius: float) -> HeightMap:
        """Each cell raised to the highest cell within ``radius`` mm (what a ball of that radius would touch)."""
        import cv2

        k = max(0, int(math.ceil(radius / self.cell)))
        if k == 0:
            return self
        yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
        kernel = ((xx * xx + yy * yy) * self.cell ** 2 <= (radius + self.cell) ** 2).astype(np.uint8)
        return HeightMap(cv2.dilate(self.heights.astype(np.float32), kernel).astype(float), self.x0, self.y0,
                         self.cell)

    def at(self, xy) -> np.ndarray:
        """Heights (N,) mm of the cells under points (N, 2) mm; 0 outside the map."""
        xy = np.atleast_2d(np.asarray(xy, float))
        ny, nx = self.heights.shape
        j = np.floor((xy[:, 0] - self.x0) / self.cell).astype(int)
        i = np.floor((xy[:, 1] - self.y0) / self.cell).astype(int)
        ok = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        out = np.zeros(len(xy))
        out[ok] = self.heights[i[ok], j[ok]]
        return out

"""Workspace reconstruction: pixel + depth -> world and world -> pixel (the paper's Section II-A2), mm."""

from __future__ import annotations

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

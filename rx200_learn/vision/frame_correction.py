"""Per-frame corrections of an RGB-D frame against the board, the one thing of known shape and colour in view.

Depth: the empty parts of the board lie on the calibrated plane z = 0, so each frame's depth can be fitted to it.
``fit_board_depth`` samples pixels whose rays hit the board, keeps those whose measured depth is near the depth of
the plane (the board, not the cubes or the arm standing on it), and fits true = measured + offset + tilt_x * x +
tilt_y * y (x, y: the pixel's normalised camera coordinates) by least squares, rejecting outliers (flying pixels,
the grid lines' noisier returns) by their median absolute deviation. Two errors look like that plane on the board:
a time-of-flight sensor's range scale error and offset (over the board's range of depths a scale error is nearly a
plane: tests/vision/test_frame_correction.py puts a 0.3 % one back within 0.2 mm on the board and 0.3 mm on cube
tops), and a camera pose from the tags that is a little tilted (tags printed off scale or taped off their positions:
the board's depth of two planes differs, to first order, by a plane in x, y). Removing it makes heights above the
board right again; a cube's top, tens of mm nearer than the board, gets the board's correction, which is within a
few percent of its own. A correction that moves no depth on the board by ``DEPTH_DEADBAND_MM`` or more (an exact
camera, a depth already on the plane to within its 1 mm quantisation) is not applied: ``correct_depth`` then
returns the frame itself.

Colour: the board's colour is known (``BoardSpec.colour``), so the same board samples give the camera's white
balance. ``board_colour_gains`` takes the per-channel medians of the bright, unsaturated board samples on the plane
(not the grid lines, tags or cubes) and the channel gains that bring their ratios to the board's own, keeping the
mean brightness; ``normalise_colour`` applies them (a lookup table per channel). Gains all within
``COLOUR_DEADBAND`` of 1 (a camera whose white balance already matches) are not applied: the frame itself is
returned.

Nothing here knows about the simulator: the same call runs on RealSense frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rx200_learn.vision.board import BoardSpec
from rx200_learn.vision.camera import CameraModel

DEPTH_STRIDE = 8  # px between sampled pixels (1280x720: ~14 000 samples)
DEPTH_BOARD_MARGIN = 20.0  # mm inside the board's edge for a sample's ray-board intersection
DEPTH_NEAR_PLANE_MM = 10.0  # |measured - plane depth| for a colour sample of the board (a cube's top is >= 25 mm up)
DEPTH_FIRST_PASS_MM = 20.0  # ... for the depth fit's first pass (wider: a tilted pose moves the board's edges ~10 mm)
DEPTH_MIN_SAMPLES = 200  # fewer board samples than this (the board hidden): no correction
DEPTH_DEADBAND_MM = 1.0  # a correction under this everywhere on the board (the depth's 1 mm step) is not applied
COLOUR_MIN_VALUE = 100  # a board sample darker than this (grid lines, tags, shadows) is left out (8-bit max of RGB)
COLOUR_MAX_SATURATION = 0.25  # ... and one more saturated than this ((max - min) / max: a cube, not the board)
COLOUR_DEADBAND = 0.01  # gains all within this of 1 are not applied
MAX_COLOUR_GAIN = 0.3  # a gain further than this from 1 is no white-balance error: no correction
MAX_DEPTH_CHANGE_MM = 40.0  # a correction moving the board's depth further than this is no calibration residual


@dataclass(frozen=True)
class DepthCorrection:
    """corrected depth = measured + offset + tilt_x * x + tilt_y * y (mm; x, y the pixel's normalised camera
    coordinates), from ``n`` board samples (residual ``rms_mm``); ``max_change_mm``: the largest change it makes over
    the sampled board pixels."""

    offset: float
    tilt_x: float
    tilt_y: float
    n: int
    rms_mm: float
    max_change_mm: float

    def apply(self, depth: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The corrected depth (H, W) float32 mm of a frame whose pixels have normalised coordinates ``x``, ``y``
        (H, W); 0 (no return) stays 0."""
        d = np.asarray(depth, np.float32)
        plane = np.float32(self.offset) + np.float32(self.tilt_x) * x + np.float32(self.tilt_y) * y
        return np.where(d > 0, d + plane, np.float32(0.0))


_GRID_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def normalised_grid(camera: CameraModel, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) float32 (H, W): every pixel's normalised (undistorted) camera coordinates (cached per camera)."""
    key = (camera.intrinsics, camera.distortion, shape)
    hit = _GRID_CACHE.get(key)
    if hit is None:
        if len(_GRID_CACHE) > 4:  # a 1280x720 pair is 7 MB
            _GRID_CACHE.clear()
        v, u = np.mgrid[0:shape[0], 0:shape[1]]
        xy = camera.normalised(np.stack([u, v], -1).astype(np.float64)).astype(np.float32)
        hit = _GRID_CACHE[key] = (np.ascontiguousarray(xy[..., 0]), np.ascontiguousarray(xy[..., 1]))
    return hit


_SAMPLE_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _board_samples(camera: CameraModel, board: BoardSpec, shape: tuple[int, int]):
    """(rows, cols, plane depth, x, y) of the sampled pixels whose rays meet the board, x and y their normalised
    camera coordinates (cached per camera and board)."""
    key = (camera.intrinsics, camera.world_to_camera.tobytes(), camera.distortion, board, shape)
    hit = _SAMPLE_CACHE.get(key)
    if hit is not None:
        return hit
    if len(_SAMPLE_CACHE) > 8:
        _SAMPLE_CACHE.clear()
    h, w = shape
    v, u = np.mgrid[DEPTH_STRIDE // 2:h:DEPTH_STRIDE, DEPTH_STRIDE // 2:w:DEPTH_STRIDE]
    u, v = u.ravel(), v.ravel()
    xy = camera.normalised(np.stack([u, v], -1).astype(np.float64))
    T = camera.camera_to_world
    rays = np.stack([xy[:, 0], xy[:, 1], np.ones(len(u))], 1) @ T[:3, :3].T  # world = origin + depth * ray
    origin = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        d0 = -origin[2] / rays[:, 2]
    ok = np.isfinite(d0) & (d0 > 0)
    px = origin[0] + d0 * rays[:, 0]
    py = origin[1] + d0 * rays[:, 1]
    ok &= board.contains(px, py, DEPTH_BOARD_MARGIN)
    hit = (v[ok], u[ok], d0[ok], xy[ok, 0], xy[ok, 1])
    _SAMPLE_CACHE[key] = hit
    return hit


def fit_board_depth(depth: np.ndarray, camera: CameraModel, board: BoardSpec) -> DepthCorrection | None:
    """The depth correction that puts the frame's empty board on z = 0 (module docstring); None where too little
    of the board is seen or the correction is larger than a sensor's or a calibration's residual."""
    depth = np.asarray(depth)
    rows, cols, d0, x, y = _board_samples(camera, board, depth.shape)
    d = depth[rows, cols].astype(np.float64)
    keep = (d > 0) & (np.abs(d - d0) < DEPTH_FIRST_PASS_MM)
    design = np.stack([np.ones_like(d), x, y], 1)
    target = d0 - d
    coef = np.zeros(3)
    for _ in range(4):
        if keep.sum() < DEPTH_MIN_SAMPLES:
            return None
        coef, _, rank, _ = np.linalg.lstsq(design[keep], target[keep], rcond=None)
        if rank < 3:  # the samples on a line: no plane to fit
            return None
        r = design @ coef - target
        mad = float(np.median(np.abs(r[keep])))
        keep = (d > 0) & (np.abs(r) < max(3.0 * 1.4826 * mad, 1.0))
    if keep.sum() < DEPTH_MIN_SAMPLES:
        return None
    change = float(np.max(np.abs(design[keep] @ coef)))
    if change > MAX_DEPTH_CHANGE_MM:
        return None
    r = design[keep] @ coef - target[keep]
    return DepthCorrection(float(coef[0]), float(coef[1]), float(coef[2]), int(keep.sum()),
                           float(np.sqrt(np.mean(r ** 2))), change)


def correct_depth(depth: np.ndarray, camera: CameraModel, board: BoardSpec) -> np.ndarray:
    """The frame's depth fitted to the board's plane (float32 mm, 0 = no return), or ``depth`` itself where the
    correction would be under ``DEPTH_DEADBAND_MM`` or cannot be fitted."""
    corr = fit_board_depth(depth, camera, board)
    if corr is None or corr.max_change_mm < DEPTH_DEADBAND_MM:
        return depth
    return corr.apply(depth, *normalised_grid(camera, np.asarray(depth).shape))


def board_colour_gains(rgb: np.ndarray, depth: np.ndarray, camera: CameraModel, board: BoardSpec
                       ) -> np.ndarray | None:
    """(R, G, B) gains that give the board's samples the board's own colour ratios at their mean brightness
    (module docstring); None where too little of the board is seen or a gain is implausible."""
    rgb = np.asarray(rgb)
    rows, cols, d0, _, _ = _board_samples(camera, board, rgb.shape[:2])
    d = np.asarray(depth)[rows, cols].astype(np.float64)
    px = rgb[rows, cols].astype(np.float64)
    vmax, vmin = px.max(1), px.min(1)
    keep = (d > 0) & (np.abs(d - d0) < DEPTH_NEAR_PLANE_MM) & (vmax >= COLOUR_MIN_VALUE)
    keep &= (vmax - vmin) <= COLOUR_MAX_SATURATION * vmax
    if keep.sum() < DEPTH_MIN_SAMPLES:
        return None
    measured = np.median(px[keep], axis=0)
    ref = np.asarray(board.colour, np.float64)
    gains = ref / ref.mean() * measured.mean() / np.maximum(measured, 1.0)
    if np.any(np.abs(gains - 1.0) > MAX_COLOUR_GAIN):
        return None
    return gains


def normalise_colour(rgb: np.ndarray, gains) -> np.ndarray:
    """The (H, W, 3) uint8 frame with each channel multiplied by its gain (rounded, clipped to 0..255)."""
    lut = np.clip(np.rint(np.arange(256, dtype=np.float64)[:, None] * np.asarray(gains, np.float64)[None]), 0, 255)
    return cv2.LUT(np.ascontiguousarray(rgb), lut.astype(np.uint8).reshape(256, 1, 3))


def correct_colour(rgb: np.ndarray, depth: np.ndarray, camera: CameraModel, board: BoardSpec) -> np.ndarray:
    """The frame white-balanced on the board (``board_colour_gains``), or ``rgb`` itself where the gains are all
    within ``COLOUR_DEADBAND`` of 1 or cannot be estimated."""
    gains = board_colour_gains(rgb, depth, camera, board)
    if gains is None or np.all(np.abs(gains - 1.0) < COLOUR_DEADBAND):
        return rgb
    return normalise_colour(rgb, gains)
